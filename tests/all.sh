#!/usr/bin/env bash
# Every test of psi: the Rust workspace, then the Python module's pytest suite against the
# module installed (built in release by maturin) into the virtual environment .venv.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install --quiet --disable-pip-version-check \
    ./crates/python -r crates/python/tests/requirements.txt
.venv/bin/python -m pytest crates/python/tests
