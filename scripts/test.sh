#!/usr/bin/env bash
# All the tests: the Rust workspace's, then the Python ones in a venv this
# script makes: the tool's outputs read back by independent libraries
# (tests/python) and the Python package against the command (python/tests).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --all-features
cargo build --release --quiet -p duckiebot-cli
python=$(scripts/pyenv.sh)
DUCKIEBOT="$PWD/target/release/duckiebot" "$python" -m pytest -q tests/python python/tests
