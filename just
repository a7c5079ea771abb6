#!/usr/bin/env bash
# Bootstraps `just` (PyPI's rust-just, pinned) into .venv the first time, then runs it.
set -euo pipefail
cd "$(dirname "$0")"
if [ ! -x .venv/bin/just ]; then
    echo "bootstrap: installing just into .venv"
    [ -x .venv/bin/python ] || python3 -m venv .venv
    .venv/bin/python -m pip install --quiet --disable-pip-version-check "rust-just==1.59.0"
fi
exec .venv/bin/just "$@"
