"""Houdini Python SOP: Poisson Shape Interpolation between the node's two inputs.

Paste this into the code of a Python SOP with two inputs wired to the two models (the same
triangles and point order, e.g. two File SOPs reading corresponding meshes) and add a float
parameter ``t`` (0 is the first input, 1 the second). psi must be importable by Houdini's
Python (see the README: the same abi3 wheel installs into ``hython``'s Python).

The interpolator (with its factorization) is kept in the node's cached user data and rebuilt
only when an input's points or triangles change, so scrubbing ``t`` costs one frame each.
"""

import hashlib

import hou
import numpy as np
import psi

node = hou.pwd()
geo = node.geometry()
first, second = (i.geometry() for i in node.inputs()[:2])


def points(g):
    return np.frombuffer(g.pointFloatAttribValuesAsString("P"), dtype=np.float32).reshape(-1, 3)


def triangles(g):
    tris = [[v.point().number() for v in prim.vertices()] for prim in g.prims()]
    if any(len(t) != 3 for t in tris):
        raise hou.NodeError("psi needs triangles: put a Divide SOP (Triangulate) before this node")
    return np.asarray(tris, dtype=np.int64)


v0, v1, faces = points(first), points(second), triangles(first)
if not np.array_equal(triangles(second), faces):
    raise hou.NodeError("the inputs do not share one connectivity (triangles and point order)")
key = hashlib.blake2b(v0.tobytes() + v1.tobytes() + faces.tobytes(), digest_size=16).hexdigest()
cached = node.cachedUserData("psi")
if cached is None or cached[0] != key:
    try:
        cached = (key, psi.Interpolator([v0, v1], faces))
    except psi.InputError as e:
        raise hou.NodeError(str(e))
    node.setCachedUserData("psi", cached)

positions = cached[1].frame(node.evalParm("t"))
geo.setPointFloatAttribValuesFromString("P", positions.astype(np.float32).tobytes())
