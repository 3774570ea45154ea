"""Real meshes made by others (../shared/data): a face rig with 56 components."""

import numpy as np

import psi
from geometry import diagonal


def components(faces, n):
    """Connected-component label of every vertex (union-find over the faces, in NumPy)."""
    parent = np.arange(n)

    def find(v):
        while parent[v] != v:
            parent[v] = parent[parent[v]]
            v = parent[v]
        return v

    for a, b, c in faces:
        ra, rb, rc = find(a), find(b), find(c)
        parent[rb] = ra
        parent[find(rc)] = ra
    return np.array([find(v) for v in range(n)])


def test_a_multi_component_face_rig(data):
    folder = data / "ict-facekit"
    neutral = psi.read_mesh(folder / "generic_neutral_mesh.obj")
    jaw = psi.read_mesh(folder / "jawOpen.obj")
    assert any("fan-triangulated" in note for note in neutral.notes)
    it = psi.Interpolator([neutral, jaw])
    v0, v1 = neutral.vertices, jaw.vertices
    tol = 1e-9 * diagonal(v0)
    frames = it.frames([0.0, 0.5, 1.0], threads=2)
    assert np.abs(frames[0] - v0).max() < tol
    assert np.abs(frames[2] - v1).max() < tol
    # Every component (eyes, teeth, the head) keeps the barycenter of the linear blend.
    labels = components(it.faces, len(v0))
    used = np.zeros(len(v0), bool)
    used[it.faces.ravel()] = True
    groups = np.unique(labels[used])
    assert len(groups) == 56
    blend = 0.5 * (v0 + v1)
    for g in groups:
        part = (labels == g) & used
        assert np.abs(frames[1][part].mean(axis=0) - blend[part].mean(axis=0)).max() < tol, g
    report = psi.check([folder / "generic_neutral_mesh.obj", folder / "jawOpen.obj"])
    assert report["correspond"] and report["meshes"][0]["components"] == 56
