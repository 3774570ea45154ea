"""The examples of examples/python, run as their users run them."""

import os
import subprocess
import sys
from pathlib import Path

import pytest


def test_the_volume_notebook_plots_poisson_against_linear(repo, tmp_path):
    png = tmp_path / "volume.png"
    out = subprocess.run(
        [sys.executable, repo / "examples" / "python" / "volume_plot.py", png],
        check=True, capture_output=True, text=True,
    ).stdout
    assert png.read_bytes().startswith(b"\x89PNG")
    assert "poisson: volume at t = 0.5 is 100.0% of the straight bar's" in out
    linear = float(out.split("linear: volume at t = 0.5 is ")[1].split("%")[0])
    assert linear < 70, out


def test_the_blender_script_adds_shape_keys(repo, tmp_path):
    """Runs under the Python named by PSI_BPY_PYTHON (one with PyPI's bpy and psi installed)."""
    python = os.environ.get("PSI_BPY_PYTHON")
    if not python:
        pytest.skip("set PSI_BPY_PYTHON to a Python with bpy (PyPI, Python 3.11) and psi")
    heads = repo / "configs" / "meshes" / "ict-facekit"
    blend = tmp_path / "morph.blend"
    subprocess.run(
        [python, repo / "examples" / "python" / "blender_shape_keys.py",
         heads / "generic_neutral_mesh.obj", heads / "jawOpen.obj", "--frames", "5", "--out", blend],
        check=True,
    )
    check = (
        "import sys, bpy, numpy as np, psi\n"
        "bpy.ops.wm.open_mainfile(filepath=sys.argv[1])\n"
        "keys = bpy.data.objects['generic_neutral_mesh'].data.shape_keys.key_blocks\n"
        "assert [k.name for k in keys][1:] == ['psi 0.000', 'psi 0.250', 'psi 0.500', 'psi 0.750', 'psi 1.000']\n"
        "co = np.empty(3 * len(keys[0].data), np.float32)\n"
        "keys['psi 0.500'].data.foreach_get('co', co)\n"
        "h = sys.argv[2]\n"
        "it = psi.Interpolator([psi.read_mesh(h + '/generic_neutral_mesh.obj'), psi.read_mesh(h + '/jawOpen.obj')])\n"
        "assert np.abs(co.reshape(-1, 3) - it.frame(0.5)).max() < 1e-6\n"
    )
    subprocess.run([python, "-c", check, blend, heads], check=True)
