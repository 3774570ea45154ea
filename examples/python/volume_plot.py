# %% [markdown]
# # Volume through a 150° bend: Poisson against linear
#
# A notebook as a script (cells marked `# %%`, which VS Code, PyCharm and Jupytext open as a
# notebook). A round bar and the same bar bent by 150° are interpolated with Poisson Shape
# Interpolation and with the vertex-wise linear blend; the enclosed volume of every in-between
# is plotted against the straight bar's. Run as a program, it saves the plot:
#
#     python examples/python/volume_plot.py volume.png
#
# (needs matplotlib: `pip install matplotlib`).

# %%
import sys

import matplotlib

if __name__ == "__main__" and len(sys.argv) > 1:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import psi

straight, faces = psi.shapes.bar(24, 60, 0.25, 4.0)
bent = psi.shapes.bend_bar(straight, faces, 4.0, np.radians(150))


def volume(vertices):
    """Enclosed volume of the closed bar (divergence theorem)."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    return np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0


# %%
ts = np.linspace(0.0, 1.0, 41)
curves = {}
for method in ("poisson", "linear"):
    frames = psi.Interpolator([straight, bent], faces, method=method).frames(ts)
    curves[method] = np.array([volume(f) for f in frames]) / volume(straight)
    print(f"{method}: volume at t = 0.5 is {curves[method][20]:.1%} of the straight bar's, "
          f"lowest {curves[method].min():.1%}")

# %%
fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
ax.plot(ts, curves["poisson"], label="Poisson (psi)")
ax.plot(ts, curves["linear"], label="linear blend", linestyle="--")
ax.set_xlabel("t")
ax.set_ylabel("volume / volume of the straight bar")
ax.set_ylim(0, 1.1)
ax.set_title("A bar bending by 150°")
ax.legend()
if __name__ == "__main__" and len(sys.argv) > 1:
    fig.savefig(sys.argv[1], dpi=120)
    print(f"saved {sys.argv[1]}")
else:
    plt.show()
