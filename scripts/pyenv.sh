#!/usr/bin/env bash
# Makes (or refreshes) the Python test environments and prints their
# pythons, one per line: target/pyenv (tests/python/requirements.txt) and
# target/dtwenv, where the duckietown-world drop-in is tested against
# duckietown-world itself (tests/python/requirements-dtw.txt: it needs
# numpy < 1.24). Needs Python 3 with venv and pip; the pinned packages come
# from PyPI. The package is built once, as a wheel, from ./python (maturin
# compiles the Rust crates: a few minutes the first time) and installed in
# both.
set -euo pipefail
cd "$(dirname "$0")/.."
venv() {
    local dir=$1 req=$2
    if [ ! -x "$dir/bin/python" ]; then
        python3 -m venv "$dir" >&2
    fi
    # Reinstall only when the requirements changed.
    if ! cmp -s "$req" "$dir/requirements.txt"; then
        "$dir/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req" >&2
        cp "$req" "$dir/requirements.txt"
    fi
}
venv target/pyenv tests/python/requirements.txt
venv target/dtwenv tests/python/requirements-dtw.txt
# Built in a target folder of its own (beside the workspace's: sharing one
# made the two builds undo each other's artifacts).
rm -rf target/wheels
CARGO_TARGET_DIR="$PWD/target/python" target/pyenv/bin/python -m pip wheel --quiet --disable-pip-version-check --no-deps -w target/wheels ./python >&2
for dir in target/pyenv target/dtwenv; do
    "$dir/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps --force-reinstall target/wheels/duckiebot-*.whl >&2
done
echo target/pyenv/bin/python
echo target/dtwenv/bin/python
