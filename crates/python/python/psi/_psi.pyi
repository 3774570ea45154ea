# Type stubs of the compiled module psi._psi (crates/python/src). The docstrings here are the
# ones of the compiled objects, so that editors show them.

import os
import pathlib
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
PathLike = Union[str, "os.PathLike[str]"]
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

class InputError(ValueError):
    """Bad input: an array of the wrong shape or with non-finite values, a face index out of
    range, models that do not share one connectivity, an invalid config, a mesh file psi
    cannot read. The message names the element and what is wrong, as the ``psi`` command line
    does."""

class SolverError(RuntimeError):
    """The Poisson solve failed (a non-positive pivot, conjugate gradient out of iterations) or
    produced a non-finite shape (an extreme stretch)."""

class Mesh:
    """A triangle mesh read from a file: its positions and faces as NumPy arrays, what else
    the file carried (UVs, colours, PLY properties, OBJ groups) and what the reader noted.

    Vertex order is the file's, exactly: vertex ``i`` of one model is vertex ``i`` of the
    others. Polygons are fan-triangulated (corners ``a b c d`` give ``a b c`` and ``a c d``).
    Pass a mesh to ``Interpolator`` as a model, or to ``write_mesh(..., like=mesh)`` to carry
    its UVs, colours, properties and groups to a new shape."""

    @property
    def vertices(self) -> FloatArray:
        """Vertex positions, ``(n, 3)`` float64, in file order."""
    @property
    def faces(self) -> IntArray:
        """Triangles, ``(m, 3)`` int64 vertex indices, counter-clockwise seen from outside."""
    @property
    def uvs(self) -> Optional[FloatArray]:
        """Per-vertex texture coordinates, ``(n, 2)`` float64, when the file stores them per
        vertex (PLY ``s t``, ``u v``, ``texture_u texture_v``); else ``None``. OBJ ``vt``
        coordinates belong to face corners: see ``corner_uvs``."""
    @property
    def corner_uvs(self) -> Optional[FloatArray]:
        """Texture coordinates of every triangle corner, ``(m, 3, 2)`` float64 (what Blender's
        UV layers and Houdini's vertex ``uv`` hold): OBJ ``vt`` entries, or per-vertex PLY UVs
        spread to the corners; NaN for corners the file gave none; ``None`` without UVs."""
    @property
    def colors(self) -> Optional[npt.NDArray[np.uint8]]:
        """Per-vertex colours, ``(n, 4)`` uint8 RGBA (PLY ``red green blue [alpha]``, OBJ
        ``v x y z r g b``), or ``None``."""
    @property
    def properties(self) -> Dict[str, npt.NDArray[Any]]:
        """The PLY vertex properties other than positions and normals (``quality``, colours,
        UVs, …), by name, each a one-dimensional array of the file's type."""
    @property
    def notes(self) -> List[str]:
        """What the reader noted: triangulated polygons, skipped elements, ignored values."""
    @property
    def format(self) -> str:
        """The format read: ``"ply-ascii"``, ``"ply-binary-le"``, ``"ply-binary-be"``,
        ``"obj"`` or ``"off"``."""
    @property
    def path(self) -> pathlib.Path:
        """The file the mesh was read from."""

def read_mesh(path: PathLike) -> Mesh:
    """Reads a PLY, OBJ or OFF mesh.

    The format comes from the extension (``.ply``, ``.obj``, ``.off``), or from the content
    when the extension is unknown. Raises ``InputError`` naming the file, the line or element
    and what is wrong when the file is malformed, and ``OSError`` when it cannot be read."""

def write_mesh(
    path: PathLike,
    vertices: ArrayLike,
    faces: ArrayLike,
    *,
    like: Optional[Mesh] = None,
    uvs: Optional[ArrayLike] = None,
    colors: Optional[ArrayLike] = None,
    ascii: bool = False,
    double: bool = False,
) -> None:
    """Writes a mesh in the format its extension names (``.ply``, ``.obj`` or ``.off``).

    ``vertices`` ``(n, 3)`` and ``faces`` ``(m, 3)`` give the shape. ``like`` is a mesh read
    with ``read_mesh`` whose UVs, colours, PLY properties, OBJ groups and normal layout the
    file carries (normals are recomputed from ``vertices``); it must have the same vertex and
    face counts. ``uvs`` ``(n, 2)`` and ``colors`` ``(n, 3)`` or ``(n, 4)`` (uint8, or floats in
    0…1) replace those of ``like``. PLY is binary little-endian with float positions unless
    ``ascii`` or ``double``. The file is written to a temporary name and renamed into place, so
    no reader ever sees half a file."""

class Interpolator:
    """Poisson Shape Interpolation of models that share one connectivity.

    ``models`` is a sequence of ``(n, 3)`` vertex arrays (any array-like) or ``psi.Mesh``
    objects; ``faces`` ``(m, 3)`` are the shared triangles (taken from the first model when it
    is a ``Mesh``; a ``Mesh`` model must have exactly these faces). Building checks that the
    models correspond, computes the per-face transforms between consecutive models and factors
    the Laplacian of the domain model once; frames are then cheap. The factorization is kept
    as long as the object lives.

    - ``domain``: index of the model whose metric the Poisson solve uses.
    - ``method``: ``"poisson"`` (the paper's method) or ``"linear"`` (the vertex-wise blend,
      for comparison).
    - ``rotation``: ``"shortest"`` (each face's rotation the shortest way round, the paper's
      choice) or ``"consistent"`` (branches continuous across neighbouring faces and from key
      to key, for parts that turn by about 180° or more).
    - ``translation``: ``"barycenter"`` (each connected component follows the barycenter of
      the linear blend) or an array of vertex ids held at their linearly blended positions.
    - ``solver``: ``"cholesky"`` or ``"cg"`` (conjugate gradient, for meshes whose factor would
      not fit in memory; ``tolerance`` is relative to the bounding-box diagonal).

    Bad input raises ``InputError`` with the message of the ``psi`` command line; a failed
    solve raises ``SolverError``. Frames are computed without the GIL, on ``threads`` worker
    threads (default: every core); results are the same for any number of threads. Warnings
    (degenerate faces left out of the energy, …) are issued as ``UserWarning`` and kept in
    ``warnings``."""

    def __init__(
        self,
        models: Sequence[Union[ArrayLike, Mesh]],
        faces: Optional[ArrayLike] = None,
        *,
        domain: int = 0,
        method: str = "poisson",
        rotation: str = "shortest",
        translation: Union[str, ArrayLike, None] = None,
        solver: str = "cholesky",
        tolerance: float = 1e-6,
        max_iterations: int = 20000,
    ) -> None: ...
    def frame(self, t: float, h: Optional[ArrayLike] = None) -> FloatArray:
        """The shape at time ``t``, an ``(n, 3)`` float64 array.

        Without ``h``: the key sequence through the models in order, keys evenly spaced, at
        time ``t`` (``t = 0`` is the first model, ``t = 1`` the last; with three models
        ``t = 0.5`` is the second; outside 0…1 the end segments extrapolate). This is frame
        ``t`` of ``psi morph``.

        With ``h`` (two models only): local interpolation. ``h`` holds one value per vertex, a
        map such as a painted weight in 0…1; vertex ``v`` moves from the first model towards
        the second with transition value ``t · h[v]`` (a face uses the mean of its corners).
        ``h = 1`` everywhere is ``frame(t)``; ``t = 1`` makes ``h`` the transition values
        themselves. To keep the part where ``h = 0`` exactly in place, build the interpolator
        with ``translation=numpy.flatnonzero(h == 0)``."""
    def frames(
        self,
        ts: ArrayLike,
        h: Optional[ArrayLike] = None,
        *,
        threads: Optional[int] = None,
    ) -> FloatArray:
        """``frame(t, h)`` for every ``t`` of ``ts``, a ``(k, n, 3)`` float64 array, solved
        as ``psi run`` solves a sequence: eight frames at a time side by side, the panels spread
        over ``threads`` worker threads (default: one per core) with the GIL released. Each
        frame is the same, bit for bit, as ``frame(t, h)`` with the Cholesky solver; conjugate
        gradient warm-starts each frame of a panel from the one before."""
    def blend(self, weights: ArrayLike) -> FloatArray:
        """The weighted blend of the models, an ``(n, 3)`` float64 array, one weight per
        model (``w ≥ 0``, summing to 1 for a shape between them): per face, relative to the
        first model, rotations are blended in log space and stretches linearly,
        ``exp(Σ w_k ω_k) · Σ w_k S_k``. A one-hot weight vector gives that model; with two
        models ``blend([1 - t, t])`` is ``frame(t)``."""
    def blend_many(
        self, weights: ArrayLike, *, threads: Optional[int] = None
    ) -> FloatArray:
        """``blend(w)`` for every row ``w`` of ``W`` (``k`` rows, one column per model), a
        ``(k, n, 3)`` float64 array, solved side by side on worker threads as ``frames``
        does."""
    def model(self, k: int) -> FloatArray:
        """The vertex positions of model ``k``, ``(n, 3)`` float64."""
    @property
    def model_count(self) -> int:
        """Number of models."""
    @property
    def vertex_count(self) -> int:
        """Number of vertices of every model."""
    @property
    def faces(self) -> IntArray:
        """The shared triangles, ``(m, 3)`` int64."""
    @property
    def names(self) -> List[str]:
        """The models' names: file names for ``psi.Mesh`` models, ``"model k"`` for arrays."""
    @property
    def method(self) -> str:
        """``"poisson"`` or ``"linear"``."""
    @property
    def warnings(self) -> List[str]:
        """What building found: degenerate faces left out of the energy, vertices on no usable
        face (they keep their linearly blended position), faces blended linearly."""
    @property
    def factor_nonzeros(self) -> int:
        """Non-zero entries of the Cholesky factor (0 for conjugate gradient and the linear
        method)."""

def run(
    config: PathLike,
    frames: Union[range, Tuple[int, int], int, None] = None,
    *,
    shard: Optional[Tuple[int, int]] = None,
    threads: Optional[int] = None,
    out: Optional[PathLike] = None,
    quiet: bool = True,
) -> Dict[str, Any]:
    """Runs a config as ``psi run CONFIG`` does and returns its manifest as a dictionary.

    The config is validated first (every problem, with file, line and key, in one
    ``InputError``); every input is read and checked, the domain factored once, then the
    selected frames are written under the config's output folder (or ``out``). ``frames`` is
    a ``range`` (step 1), a ``(start, stop)`` pair or one frame number, like
    ``--frames A..B``; ``shard=(i, n)`` is ``--shard i/n``; ``threads`` caps the worker
    threads (default: one per core); the output is the same, byte for byte, for any number of
    threads. Unless ``quiet``, notes, warnings and progress go to ``sys.stderr``.

    Returns the contents of the manifest the run wrote (``manifest.json``, or
    ``manifest.frames-A-B.json`` for part of the frames): psi's version, the config's and
    every input's BLAKE3 hash, the frames and every written file with its size and hash.
    The GIL is released while the run works."""

def check(paths: Union[PathLike, Sequence[PathLike]]) -> Dict[str, Any]:
    """Checks meshes (or a config and its meshes) as ``psi check`` does and returns the
    report.

    ``paths`` is a list of mesh files (or one path); a single ``.toml`` path is a config,
    which is validated and whose inputs are checked. Returns a dictionary: ``config`` (its
    absolute path, or ``None``), ``meshes`` (per mesh: ``name``, ``path``, ``blake3``,
    ``vertices``, ``faces``, ``components``, ``boundary_loops``, ``non_manifold_edges``,
    ``degenerate_faces``, ``duplicate_faces``, ``unreferenced_vertices``, ``notes``),
    ``mismatches`` (one message per input that does not correspond to the first, naming the
    first differing face or both vertex counts) and ``correspond`` (whether every input
    corresponds to the first). A file that cannot be read, or an invalid config, raises
    ``InputError`` (``OSError`` when the system refused)."""

def bar(
    around: int, along: int, radius: float, length: float, capped: bool = True
) -> Tuple[FloatArray, IntArray]:
    """A round bar along +x from ``x = 0`` to ``x = length``: ``around`` vertices per ring,
    ``along + 1`` rings; ``capped`` closes both ends with a fan around a centre vertex (the
    last two vertices), making a closed surface with a volume. Returns ``(vertices, faces)``."""

def bend_bar(
    vertices: ArrayLike, faces: ArrayLike, length: float, angle: float
) -> FloatArray:
    """The vertices of a bar made by ``bar`` bent in the x-y plane so that its far end turns
    by ``angle`` radians, the bend spread evenly along its length; cross sections stay rigid,
    so the volume is kept."""

def torus(major: float, minor: float, nu: int, nv: int) -> Tuple[FloatArray, IntArray]:
    """A torus around the z axis, ``nu`` segments around the axis and ``nv`` around the tube:
    ``(vertices, faces)``."""

def twisted_torus(vertices: int) -> Tuple[FloatArray, FloatArray, IntArray]:
    """psi's benchmark pair ``(torus, twisted, faces)``: a torus of about ``vertices``
    vertices and the same torus twisted about the x axis (a non-rigid deformation with large
    rotations)."""

def icosphere(subdivisions: int) -> Tuple[FloatArray, IntArray]:
    """A unit icosphere with ``10 · 4^subdivisions + 2`` vertices: ``(vertices, faces)``."""
