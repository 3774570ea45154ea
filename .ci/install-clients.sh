#!/usr/bin/env bash
# Installs the real readers that the animation tests (crates/anim/tests/clients.rs) run, from
# the package registries: Debian's Chromium and Blender (as root; Blender's glTF add-on needs
# Debian's numpy), pxr (PyPI usd-core) in a venv, and the npm packages of
# .ci/clients/package-lock.json (glTF-Validator, playwright-core, three). Everything from PyPI
# and npm goes to .clients/ (gitignored); each part is skipped when it is already there, so a
# second run takes a second.
set -euo pipefail
cd "$(dirname "$0")/.."
dest=.clients
mkdir -p "$dest"

missing=()
command -v chromium >/dev/null 2>&1 || missing+=(chromium)
command -v blender >/dev/null 2>&1 || missing+=(blender)
[ -d /usr/lib/python3/dist-packages/numpy ] || missing+=(python3-numpy)
if [ ${#missing[@]} -gt 0 ]; then
    if [ "$(id -u)" -ne 0 ]; then
        echo "install-clients: missing ${missing[*]}; install these Debian packages as root" >&2
        exit 1
    fi
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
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

echo "install-clients: chromium $(chromium --version 2>/dev/null | awk '{print $2}'), $(blender --version 2>/dev/null | head -1), $("$dest/venv/bin/python" -c 'from pxr import Usd; print("usd-core %d.%d.%d" % Usd.GetVersion())' 2>/dev/null), node $(node --version)"
