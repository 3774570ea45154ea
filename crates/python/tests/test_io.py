"""read_mesh and write_mesh, read back by plyfile (an independent PLY reader)."""

import numpy as np
import plyfile
import pytest

import psi


@pytest.fixture
def bar():
    return psi.shapes.bar(6, 4, 0.3, 2.0)


def test_a_written_ply_reads_back_in_plyfile(tmp_path, bar):
    vertices, faces = bar
    uvs = np.stack([vertices[:, 0] / 2, np.arctan2(vertices[:, 2], vertices[:, 1])], axis=1)
    colors = np.tile(np.array([[255, 128, 0, 255]], dtype=np.uint8), (len(vertices), 1))
    path = tmp_path / "bar.ply"
    psi.write_mesh(path, vertices, faces, uvs=uvs, colors=colors, double=True)
    ply = plyfile.PlyData.read(path)
    v = ply["vertex"]
    np.testing.assert_array_equal(np.stack([v["x"], v["y"], v["z"]], axis=1), vertices)
    np.testing.assert_array_equal(np.stack([v["s"], v["t"]], axis=1), uvs.astype(np.float32))
    np.testing.assert_array_equal(v["red"], 255)
    np.testing.assert_array_equal(np.stack(ply["face"]["vertex_indices"]), faces)
    mesh = psi.read_mesh(path)
    assert mesh.format == "ply-binary-le"
    np.testing.assert_array_equal(mesh.vertices, vertices)
    np.testing.assert_array_equal(mesh.faces, faces)
    np.testing.assert_array_equal(mesh.uvs, uvs.astype(np.float32))
    np.testing.assert_array_equal(mesh.colors, colors)
    np.testing.assert_array_equal(mesh.corner_uvs, uvs.astype(np.float32)[faces])
    assert set(mesh.properties) == {"s", "t", "red", "green", "blue", "alpha"}


def test_like_carries_the_reference_attributes(tmp_path, bar):
    vertices, faces = bar
    ref = tmp_path / "ref.ply"
    psi.write_mesh(ref, vertices, faces, colors=np.full((len(vertices), 3), 0.5), ascii=True)
    mesh = psi.read_mesh(ref)
    assert mesh.format == "ply-ascii"
    np.testing.assert_array_equal(mesh.colors[:, :3], 128)
    moved = tmp_path / "moved.ply"
    psi.write_mesh(moved, vertices * 2, faces, like=mesh)
    back = psi.read_mesh(moved)
    # Binary PLY with float positions by default.
    np.testing.assert_array_equal(back.vertices, (vertices * 2).astype(np.float32))
    np.testing.assert_array_equal(back.colors[:, :3], 128)


def test_an_obj_with_quads_and_uvs(tmp_path):
    path = tmp_path / "quad.obj"
    path.write_text(
        "# a unit square\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\ng square\nf 1/1 2/2 3/3 4/4\n"
    )
    mesh = psi.read_mesh(path)
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3]])
    assert mesh.notes and "fan-triangulated" in mesh.notes[0]
    assert mesh.uvs is None
    np.testing.assert_array_equal(mesh.corner_uvs[1], [[0, 0], [1, 1], [0, 1]])
    out = tmp_path / "out.obj"
    psi.write_mesh(out, mesh.vertices + 1, mesh.faces, like=mesh)
    text = out.read_text()
    assert "g square" in text and "vt 1 1" in text
    assert repr(mesh).startswith("<psi.Mesh") and "4 vertices, 2 faces" in repr(mesh)


def test_colors_out_of_range_are_refused(tmp_path, bar):
    vertices, faces = bar
    with pytest.raises(psi.InputError, match="colors: vertex 0 has"):
        psi.write_mesh(tmp_path / "c.ply", vertices, faces, colors=np.full((len(vertices), 3), 2.0))
    with pytest.raises(psi.InputError, match=r"uvs: expected an array of shape \(k, 2\)"):
        psi.write_mesh(tmp_path / "c.ply", vertices, faces, uvs=np.zeros((len(vertices), 3)))
