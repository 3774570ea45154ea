"""The module against the `psi` command line: the same frames, the same manifest."""

import subprocess

import blake3
import numpy as np

import psi


def heads(repo):
    folder = repo / "configs" / "meshes" / "ict-facekit"
    return [folder / f"{name}.obj" for name in ("generic_neutral_mesh", "jawOpen", "mouthSmile_L")]


def test_frames_are_those_of_psi_morph(repo, psi_bin, tmp_path):
    files = heads(repo)
    count = 11
    subprocess.run(
        [psi_bin, "morph", *files, "--frames", str(count), "--out", tmp_path, "-q"], check=True
    )
    it = psi.Interpolator([psi.read_mesh(f) for f in files])
    ts = np.arange(count) / (count - 1)
    frames = it.frames(ts, threads=2)
    for i in range(count):
        written = psi.read_mesh(tmp_path / "frames" / f"{i:04}.ply")
        np.testing.assert_array_equal(written.faces, it.faces)
        # psi morph writes float positions: the same values, rounded to float32.
        np.testing.assert_array_equal(
            written.vertices, frames[i].astype(np.float32).astype(np.float64), err_msg=f"frame {i}"
        )


def test_run_writes_what_psi_run_writes(repo, psi_bin, tmp_path):
    config = repo / "configs" / "bar.toml"
    cli_out, py_out = tmp_path / "cli", tmp_path / "py"
    subprocess.run([psi_bin, "run", config, "--out", cli_out, "-q", "--threads", "1"], check=True)
    manifest = psi.run(config, out=py_out, threads=2)
    # Same inputs, same frames, same bytes: the manifests (which hash every file) are equal.
    assert manifest == __import__("json").loads((cli_out / "manifest.json").read_text())
    assert manifest["frame_count"] == 48 and manifest["frames"] == [0, 48]
    for entry in manifest["files"]:
        data = (py_out / entry["path"]).read_bytes()
        assert len(data) == entry["bytes"]
        assert blake3.blake3(data).hexdigest() == entry["blake3"], entry["path"]


def test_run_of_some_frames(repo, tmp_path, capsys):
    config = repo / "configs" / "heads.toml"
    manifest = psi.run(config, frames=range(8, 12), out=tmp_path, threads=2, quiet=False)
    assert manifest["frames"] == [8, 12]
    assert (tmp_path / "manifest.frames-8-12.json").exists()
    stems = sorted(e["path"] for e in manifest["files"] if e["path"].startswith("frames/"))
    assert stems == [f"frames/{i:04}.{ext}" for i in range(8, 12) for ext in ("obj", "ply")]
    assert f"files in {tmp_path} after" in capsys.readouterr().err
    assert psi.run(config, frames=9, out=tmp_path, quiet=True)["frames"] == [9, 10]
    assert psi.run(config, frames=(0, 2), shard=(2, 2), out=tmp_path)["frames"] == [1, 2]


def test_check_reports_what_psi_check_prints(repo, psi_bin):
    files = heads(repo)
    report = psi.check(files)
    assert report["config"] is None and report["correspond"] and report["mismatches"] == []
    cli = subprocess.run([psi_bin, "check", *files], capture_output=True, text=True, check=True)
    for mesh in report["meshes"]:
        assert f"vertices: {mesh['vertices']}" in cli.stdout
        assert f"components: {mesh['components']}" in cli.stdout
        assert f"boundary loops: {mesh['boundary_loops']}" in cli.stdout
        assert mesh["vertices"] == 11248 and mesh["faces"] == 22288
    config = psi.check(repo / "configs" / "heads.toml")
    assert config["config"] == str(repo / "configs" / "heads.toml")
    assert [m["name"] for m in config["meshes"]] == ["neutral", "jaw", "smile"]
