#!/usr/bin/env bash
# Every test of psi: installs the real readers the tests hand psi's files to
# (.ci/install-clients.sh: Debian packages as root, PyPI and npm into .clients/) and the Slurm
# the farm test starts (tests/farm/slurm.sh install: Debian's slurm-wlm and munge), runs the Rust
# workspace's tests, then the Python module's pytest suite against the module installed (built in
# release by maturin) into the virtual environment .venv.
#
# The installs mostly wait on downloads and the build on the CPU, so the installs run in the
# background while the tests compile; their output is shown when they end.
set -euo pipefail
cd "$(dirname "$0")/.."
log=$(mktemp)
(bash .ci/install-clients.sh && bash tests/farm/slurm.sh install) >"$log" 2>&1 &
installs=$!
trap 'kill "$installs" 2>/dev/null || true; rm -f "$log"' EXIT
cargo test --workspace --no-run
if ! wait "$installs"; then
    cat "$log" >&2
    echo "tests/all.sh: installing the test clients failed (above)" >&2
    exit 1
fi
cat "$log"
cargo test --workspace
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install --quiet --disable-pip-version-check \
    ./crates/python -r crates/python/tests/requirements.txt
.venv/bin/python -m pytest crates/python/tests
