"""The prefactored SciPy approach to Poisson Shape Interpolation, as a peer for psi's benchmark.

Same pair as `cargo bench -p psi-morph --bench interpolate` (a torus and the same torus twisted
about the x axis), same mathematics: per-face polar decomposition once, then per frame
G = R(h w) ((1 - h) I + h S) J_source, the divergence, and a solve with a factorization made
once (CHOLMOD through scikit-sparse when installed, SuperLU otherwise), pinning vertex 0.
Everything per frame is vectorised NumPy. Usage: python3 scipy_prefactored.py 10 25 100
(thousands of vertices). Prints one line per size: set-up and per-frame seconds.
"""

import sys
import time

import numpy as np
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

try:
    from sksparse.cholmod import cholesky  # type: ignore

    SOLVER = "CHOLMOD"
except ImportError:  # SuperLU from SciPy itself
    from scipy.sparse.linalg import splu

    SOLVER = "SuperLU"


def torus(major, minor, nu, nv):
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    u, v = 2 * np.pi * i / nu, 2 * np.pi * j / nv
    r = major + minor * np.cos(v)
    p = np.stack([r * np.cos(u), r * np.sin(u), minor * np.sin(v)], -1).reshape(-1, 3)
    at = lambda a, b: (a % nu) * nv + b % nv
    a, b, c, d = at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return p, faces


def twist(p, length, angle):
    t = angle * p[:, 0] / length
    c, s = np.cos(t), np.sin(t)
    return np.stack([p[:, 0], c * p[:, 1] - s * p[:, 2], s * p[:, 1] + c * p[:, 2]], -1)


def frames_of(p, f):
    e1, e2 = p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]
    n = np.cross(e1, e2)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return np.stack([e1, e2, n], -1)


def gradients(p, f):
    pi, pj, pk = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
    cross = np.cross(pj - pi, pk - pi)
    dbl = np.linalg.norm(cross, axis=1)
    n = cross / dbl[:, None]
    g = np.stack([np.cross(n, pk - pj), np.cross(n, pi - pk), np.cross(n, pj - pi)], 1) / dbl[:, None, None]
    return 0.5 * dbl, g  # areas (m), gradients (m, 3 corners, 3)


def main():
    sizes = [int(a) for a in sys.argv[1:]] or [10, 25, 100]
    print(f"solver: {SOLVER}")
    for k in sizes:
        side = int(round((k * 1000) ** 0.5))
        p0, f = torus(2.0, 0.6, 2 * side, side // 2)
        p1 = twist(p0, 2.0, 2.0)
        n = len(p0)
        start = time.perf_counter()
        area, g = gradients(p0, f)
        # Cotangent Laplacian L_ij = sum A g_i . g_j, vertex 0 pinned.
        rows = np.repeat(f, 3, axis=1).ravel()
        cols = np.tile(f, (1, 3)).ravel()
        vals = (area[:, None, None] * np.einsum("mcd,med->mce", g, g)).ravel()
        lap = sp.csc_matrix((vals, (rows, cols)), shape=(n, n))[1:, 1:].tocsc()
        solve = cholesky(lap) if SOLVER == "CHOLMOD" else splu(lap).solve
        jac0 = np.einsum("mcx,mcy->mxy", p0[f], g)  # J = sum_c x_c (x) grad_c
        h_mat = frames_of(p1, f) @ np.linalg.inv(frames_of(p0, f))
        u, s, vt = np.linalg.svd(h_mat)
        rot = u @ vt
        stretch = np.transpose(rot, (0, 2, 1)) @ h_mat
        omega = Rotation.from_matrix(rot).as_rotvec()
        setup = time.perf_counter() - start

        def frame(h):
            r = Rotation.from_rotvec(h * omega).as_matrix()
            gfield = r @ ((1 - h) * np.eye(3) + h * stretch) @ jac0
            contrib = area[:, None, None] * np.einsum("mxy,mcy->mcx", gfield, g)
            b = np.zeros((n, 3))
            np.add.at(b, f.ravel(), contrib.reshape(-1, 3))
            x = np.zeros((n, 3))
            x[1:] = solve(b[1:])
            return x

        frame(0.3)
        times = []
        for h in np.linspace(0.1, 0.9, 5):
            t0 = time.perf_counter()
            frame(h)
            times.append(time.perf_counter() - t0)
        print(f"| {n} | {setup:.2f} | {1e3 * float(np.median(times)):.1f} |")


if __name__ == "__main__":
    main()
