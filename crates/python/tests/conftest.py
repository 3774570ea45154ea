"""Fixtures of the psi module's tests: the repository, the real meshes, the psi binary."""

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def repo() -> Path:
    """The repository root."""
    return REPO


@pytest.fixture(scope="session")
def data() -> Path:
    """`../shared/data` beside the repository (or `$PSI_DATA`); the test is skipped without."""
    path = Path(os.environ.get("PSI_DATA", REPO.parent / "shared" / "data"))
    if not path.is_dir():
        pytest.skip(f"real meshes not found at {path} (set PSI_DATA)")
    return path


@pytest.fixture(scope="session")
def psi_bin() -> Path:
    """The `psi` command line: `$PSI_BIN`, or the workspace's debug build (built if needed)."""
    if "PSI_BIN" in os.environ:
        return Path(os.environ["PSI_BIN"])
    subprocess.run(["cargo", "build", "--quiet", "--bin", "psi"], cwd=REPO, check=True)
    meta = subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps"],
        cwd=REPO,
        check=True,
        capture_output=True,
        text=True,
    )
    return Path(json.loads(meta.stdout)["target_directory"]) / "debug" / "psi"
