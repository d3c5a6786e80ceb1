#!/usr/bin/env bash
# Creates (or refreshes) the Python test environment in target/pyenv and
# prints its python. Needs Python 3 with venv and pip; installs the pinned
# packages of tests/python/requirements.txt from PyPI, then the package
# itself from ./python (maturin builds the Rust crates: a few minutes the
# first time).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/pyenv
req=tests/python/requirements.txt
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv" >&2
fi
# Reinstall only when the requirements changed.
if ! cmp -s "$req" "$venv/requirements.txt"; then
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req" >&2
    cp "$req" "$venv/requirements.txt"
fi
# Built in a target folder of its own (beside the workspace's: sharing one
# made the two builds undo each other's artifacts).
CARGO_TARGET_DIR="$PWD/target/python" "$venv/bin/python" -m pip install --quiet --disable-pip-version-check ./python >&2
echo "$venv/bin/python"
