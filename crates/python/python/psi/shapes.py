"""Procedural meshes: corresponding models to try psi without files.

Every function is deterministic (the same arguments give the same vertex order and faces),
so two calls make corresponding models, and every shape is consistently oriented with
outward normals. These are the shapes of psi's own tests and benchmarks.
"""

from ._psi import bar, bend_bar, icosphere, torus, twisted_torus

__all__ = ["bar", "bend_bar", "icosphere", "torus", "twisted_torus"]
