#!/usr/bin/env bash
# All the tests: the Rust workspace's, then the Python ones in venvs this
# script makes (scripts/pyenv.sh): the tool's outputs read back by
# independent libraries (tests/python), the Python package against the
# command (python/tests), and its duckietown-world drop-in against
# duckietown-world itself (in a venv of its own).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --all-features
cargo build --release --quiet -p duckiebot-cli
{ read -r python; read -r dtw; } < <(scripts/pyenv.sh)
export DUCKIEBOT="$PWD/target/release/duckiebot"
"$python" -m pytest -q tests/python python/tests
"$dtw" -m pytest -q python/tests/test_duckietown_world.py
