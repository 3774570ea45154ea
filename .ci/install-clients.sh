#!/usr/bin/env bash
# Installs the real readers that the animation tests (crates/anim/tests/clients.rs) run, from
# the package registries: Debian's Chromium (as root), pxr (PyPI usd-core) in a venv, and the
# npm packages of .ci/clients/package-lock.json (glTF-Validator, playwright-core, three).
# Everything but Chromium goes to .clients/ (gitignored); each part is skipped when it already
# matches its pinned list, so a second run takes a second.
set -euo pipefail
cd "$(dirname "$0")/.."
dest=.clients
mkdir -p "$dest"

if ! command -v chromium >/dev/null 2>&1; then
    if [ "$(id -u)" -ne 0 ]; then
        echo "install-clients: chromium is missing; install Debian's package 'chromium' as root" >&2
        exit 1
    fi
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium >/dev/null
fi

if ! cmp -s .ci/clients/requirements.txt "$dest/venv/requirements.txt"; then
    rm -rf "$dest/venv"
    python3 -m venv "$dest/venv"
    "$dest/venv/bin/pip" install --quiet --disable-pip-version-check -r .ci/clients/requirements.txt
    cp .ci/clients/requirements.txt "$dest/venv/requirements.txt"
fi

if ! cmp -s .ci/clients/package-lock.json "$dest/node/package-lock.json"; then
    rm -rf "$dest/node"
    mkdir -p "$dest/node"
    cp .ci/clients/package.json .ci/clients/package-lock.json "$dest/node/"
    (cd "$dest/node" && npm ci --silent --no-audit --no-fund)
fi

echo "install-clients: chromium $(chromium --version 2>/dev/null | awk '{print $2}'), $("$dest/venv/bin/python" -c 'from pxr import Usd; print("usd-core %d.%d.%d" % Usd.GetVersion())' 2>/dev/null), node $(node --version)"
