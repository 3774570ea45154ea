"""Poisson Shape Interpolation of triangle meshes: morphs that keep their volume.

psi turns two or more meshes that share one connectivity (the same faces; vertex ``i`` of one
model is vertex ``i`` of the others) into in-between shapes with the method of Xu, Zhang,
Wang and Bao (2005): per face, the rotation between the models is interpolated in log space
and the stretch linearly, and a Poisson solve on the domain mesh turns the interpolated
gradients back into positions. Parts that turn keep their volume instead of collapsing as a
vertex-wise blend does.

- ``read_mesh`` / ``write_mesh``: PLY, OBJ and OFF, vertex order kept, UVs, colours and groups
  carried (``Mesh``).
- ``Interpolator``: built once from the models (the Laplacian is factored once), then
  ``frame(t)``, ``frame(t, h=...)`` (local interpolation), ``frames(ts)``, ``blend(weights)``,
  ``blend_many(W)``.
- ``run(config)`` and ``check(paths)``: what ``psi run`` and ``psi check`` do, returning
  dictionaries.
- ``shapes``: procedural meshes (bars, tori, spheres) to try psi without files.

Errors: ``InputError`` (a ``ValueError``) for bad input, with the messages of the ``psi`` command
line; ``SolverError`` (a ``RuntimeError``) when the solve fails; ``OSError`` when a file cannot
be read or written.
"""

from . import shapes
from ._psi import (
    InputError,
    Interpolator,
    Mesh,
    SolverError,
    __version__,
    check,
    read_mesh,
    run,
    write_mesh,
)

__all__ = [
    "InputError",
    "Interpolator",
    "Mesh",
    "SolverError",
    "__version__",
    "check",
    "read_mesh",
    "run",
    "shapes",
    "write_mesh",
]
