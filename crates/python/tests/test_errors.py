"""Every error of the module: its type and the message a user acts on."""

import re
import subprocess

import numpy as np
import pytest

import psi


@pytest.fixture(scope="module")
def pair():
    v0, faces = psi.shapes.bar(8, 6, 0.3, 2.0)
    v1 = psi.shapes.bend_bar(v0, faces, 2.0, np.radians(90))
    return v0, v1, faces


def test_input_error_is_a_value_error():
    assert issubclass(psi.InputError, ValueError)
    assert issubclass(psi.SolverError, RuntimeError)


@pytest.mark.parametrize(
    "vertices, shape",
    [(np.zeros((5, 4)), "(5, 4)"), (np.zeros(6), "(6,)"), (np.zeros((2, 3, 3)), "(2, 3, 3)")],
)
def test_a_vertex_array_of_the_wrong_shape(pair, vertices, shape):
    v0, _, faces = pair
    message = f"model 1: expected an array of shape (n, 3), got shape {shape}"
    with pytest.raises(psi.InputError, match=re.escape(message)):
        psi.Interpolator([v0, vertices], faces)


def test_vertices_that_are_not_numbers(pair):
    v0, _, faces = pair
    with pytest.raises(psi.InputError, match="model 1: not an array of numbers"):
        psi.Interpolator([v0, [["a", "b", "c"]]], faces)


def test_a_different_vertex_count(pair):
    v0, v1, faces = pair
    with pytest.raises(psi.InputError) as e:
        psi.Interpolator([v0, v1[:-3]], faces)
    n = len(v0)
    assert str(e.value) == f"model 'model 1' does not correspond to 'model 0': vertex counts differ: {n} against {n - 3}"


def test_a_face_index_out_of_range(pair):
    v0, v1, faces = pair
    bad = faces.copy()
    bad[7, 2] = len(v0)
    with pytest.raises(psi.InputError, match=rf"^face 7 refers to vertex {len(v0)}, but there are only {len(v0)} vertices$"):
        psi.Interpolator([v0, v1], bad)
    bad[7, 2] = -1
    with pytest.raises(psi.InputError, match="^face 7 refers to vertex -1, but"):
        psi.Interpolator([v0, v1], bad)


def test_faces_that_are_not_integers_or_not_triangles(pair):
    v0, v1, faces = pair
    with pytest.raises(psi.InputError, match="faces: expected integer vertex indices, got dtype float64"):
        psi.Interpolator([v0, v1], faces.astype(float))
    with pytest.raises(psi.InputError, match=r"faces: expected an array of shape \(m, 3\), got shape \(3,\)"):
        psi.Interpolator([v0, v1], [0, 1, 2])
    with pytest.raises(psi.InputError, match="faces: needed when the first model is an array"):
        psi.Interpolator([v0, v1])


def test_a_face_that_repeats_a_vertex(pair):
    v0, v1, faces = pair
    bad = faces.copy()
    bad[3] = [4, 4, 5]
    with pytest.raises(psi.InputError, match="^model 0: face 3 uses vertex 4 more than once$"):
        psi.Interpolator([v0, v1], bad)


def test_a_nan_coordinate(pair):
    v0, v1, faces = pair
    bad = v1.copy()
    bad[11, 1] = np.nan
    with pytest.raises(psi.InputError, match=r"^model 1: vertex 11 has a non-finite coordinate \("):
        psi.Interpolator([v0, bad], faces)


def test_mismatched_connectivity_names_the_first_differing_face(pair, tmp_path, psi_bin):
    v0, v1, faces = pair
    other = faces.copy()
    other[9] = other[9][[1, 2, 0]]
    other[12] = other[12][[1, 2, 0]]
    a, b = tmp_path / "a.ply", tmp_path / "b.ply"
    psi.write_mesh(a, v0, faces)
    psi.write_mesh(b, v1, other)
    mismatch = f"face 9 differs: {faces[9].tolist()} against {other[9].tolist()}"
    with pytest.raises(psi.InputError) as e:
        psi.Interpolator([psi.read_mesh(a), psi.read_mesh(b)])
    assert str(e.value) == f"model '{b}' does not correspond to '{a}': {mismatch}"
    # The command line says the same, and so does psi.check.
    cli = subprocess.run([psi_bin, "check", a, b], capture_output=True, text=True)
    assert cli.returncode == 1
    line = next(l for l in cli.stdout.splitlines() if l.startswith("incompatible: "))
    assert line.endswith(mismatch)
    report = psi.check([a, b])
    assert report["mismatches"] == [line.removeprefix("incompatible: ")]
    assert report["correspond"] is False


def test_bad_options(pair):
    v0, v1, faces = pair
    cases = [
        (dict(method="cubic"), 'method: "cubic" is not "poisson" or "linear"'),
        (dict(rotation="long"), 'rotation: "long" is not "shortest" or "consistent"'),
        (dict(solver="lu"), 'solver: "lu" is not "cholesky" or "cg"'),
        (dict(solver="cg", tolerance=0.0), 'solver "cg": tolerance must be positive'),
        (dict(translation="origin"), 'translation: "origin" is not "barycenter"'),
        (dict(translation=[0, -2]), "translation: -2 is not a vertex id"),
        (dict(translation=[0, 10_000]), "anchor vertex 10000 is out of range"),
        (dict(domain=2), "domain 2 names no model (there are 2)"),
    ]
    for kwargs, message in cases:
        with pytest.raises(psi.InputError, match=re.escape(message)):
            psi.Interpolator([v0, v1], faces, **kwargs)
    with pytest.raises(psi.InputError, match="no models given"):
        psi.Interpolator([], faces)


def test_bad_frame_arguments(pair):
    v0, v1, faces = pair
    it = psi.Interpolator([v0, v1], faces)
    n = len(v0)
    with pytest.raises(psi.InputError, match="transition value is not finite"):
        it.frame(np.nan)
    with pytest.raises(psi.InputError, match=rf"h: expected an array of shape \({n},\), got shape \(3,\)"):
        it.frame(0.5, h=[1, 2, 3])
    with pytest.raises(psi.InputError, match="transition value is not finite"):
        it.frame(0.5, h=np.full(n, np.inf))
    with pytest.raises(psi.InputError, match="blend weights: expected 2 values, got 3"):
        it.blend([0.2, 0.3, 0.5])
    with pytest.raises(psi.InputError, match="blend weight is not finite"):
        it.blend([np.nan, 1])
    with pytest.raises(psi.InputError, match=r"weights: expected an array of shape \(k, 2\), got shape \(4, 3\)"):
        it.blend_many(np.ones((4, 3)))
    with pytest.raises(psi.InputError, match="threads: must be at least 1"):
        it.frames([0.5], threads=0)
    three = psi.Interpolator([v0, v1, v1], faces)
    with pytest.raises(psi.InputError, match="h: local interpolation needs exactly two models, this interpolator has 3"):
        three.frame(0.5, h=np.ones(n))


def test_a_failed_solve_is_a_solver_error(pair):
    v0, v1, faces = pair
    it = psi.Interpolator([v0, v1], faces, solver="cg", max_iterations=1, tolerance=1e-12)
    with pytest.raises(psi.SolverError, match="conjugate gradient stopped after 1 iterations"):
        it.frame(0.5)
    with pytest.raises(psi.SolverError, match="conjugate gradient stopped after 1 iterations"):
        it.frames(np.linspace(0.1, 1, 20), threads=2)


def test_a_rust_panic_becomes_a_runtime_error():
    with pytest.raises(RuntimeError, match="internal error in psi \\(a Rust panic\\): the message") as e:
        psi._psi._panic_for_tests("the message")
    # Not pyo3's PanicException, which derives from BaseException only.
    assert isinstance(e.value, Exception)


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(OSError, match="missing.ply: cannot read"):
        psi.read_mesh(tmp_path / "missing.ply")
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 x\nf 1 2 3\n")
    with pytest.raises(psi.InputError, match="bad.obj: line 3"):
        psi.read_mesh(bad)
    with pytest.raises(psi.InputError, match="cannot tell the mesh format from the extension"):
        psi.write_mesh(tmp_path / "mesh.stl", np.zeros((3, 3)), [[0, 1, 2]])
    with pytest.raises(psi.InputError, match="refusing to write vertex 1 with a non-finite coordinate"):
        psi.write_mesh(tmp_path / "mesh.ply", [[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    assert not (tmp_path / "mesh.ply").exists()


def test_a_bad_config_names_the_file_line_and_key(tmp_path):
    config = tmp_path / "run.toml"
    config.write_text('[models]\na = "a.ply"\n[sequence]\nframs = 3\n')
    with pytest.raises(psi.InputError) as e:
        psi.run(config)
    message = str(e.value)
    assert f"{config}:4: sequence.frams: unknown key" in message, message
    with pytest.raises(psi.InputError, match="frames: expected a range with step 1"):
        psi.run(config, frames=range(0, 10, 2))
