#!/usr/bin/env bash
# All the tests: the Rust workspace's, then the Python ones in venvs this
# script makes (scripts/pyenv.sh): the tool's outputs read back by
# independent libraries (tests/python), the Python package against the
# command (python/tests), and its duckietown-world drop-in against
# duckietown-world itself (in a venv of its own); last the ROS node against
# ROS 1 itself (tests/ros, the system Python with Debian's ROS packages).
set -euo pipefail
cd "$(dirname "$0")/.."
# ROS 1 from Debian for the node's tests (and the libraries its crate
# builds against): installed when missing (scripts/rosenv.sh).
rospython=$(scripts/rosenv.sh)
cargo test --workspace --all-features
cargo build --release --quiet -p duckiebot-cli
{ read -r python; read -r dtw; } < <(scripts/pyenv.sh)
export DUCKIEBOT="$PWD/target/release/duckiebot"
"$python" -m pytest -q tests/python python/tests
"$dtw" -m pytest -q python/tests/test_duckietown_world.py
# The ROS node against a real master, rosbag and rospy (tests/ros): the
# build `cargo test` made (a release build of its ROS client would add
# minutes; the numbers are the same).
DUCKIEBOT_NODE="$PWD/target/debug/duckiebot-node" "$rospython" -m pytest -q -p no:cacheprovider tests/ros
