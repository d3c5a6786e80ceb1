#!/usr/bin/env bash
# Installs, when missing, what the ROS 1 integration tests (tests/ros) need:
# ROS 1 Noetic from Debian's own packages (roscore, rosbag, rospy, genpy and
# the standard messages), pytest and numpy for the system Python, and the
# libraries the node's crate builds against. Idempotent and quiet: it asks
# dpkg first, runs `apt-get update` only when something is missing, and
# prints nothing on standard output but, last, the Python to run the tests
# with (the system one, where Debian's ROS packages live):
#
#     python=$(scripts/rosenv.sh)
#     DUCKIEBOT=$PWD/target/release/duckiebot \
#     DUCKIEBOT_NODE=$PWD/target/release/duckiebot-node \
#         "$python" -m pytest -q tests/ros
set -euo pipefail
packages=(
    ros-core python3-rosbag python3-rospy python3-genpy python3-genmsg
    python3-roslz4 python3-pytest python3-numpy python3-message-filters
    python3-nav-msgs python3-sensor-msgs python3-geometry-msgs python3-tf2-msgs python3-std-msgs
    ros-nav-msgs ros-sensor-msgs ros-geometry-msgs ros-tf2-msgs ros-std-msgs
    libssl-dev pkg-config
)
missing=()
for p in "${packages[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
        missing+=("$p")
    fi
done
if [ ${#missing[@]} -gt 0 ]; then
    [ "$(id -u)" -eq 0 ] && sudo=() || sudo=(sudo)
    echo "rosenv: installing ${missing[*]}" >&2
    export DEBIAN_FRONTEND=noninteractive
    "${sudo[@]}" apt-get update -qq >&2
    "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null </dev/null
fi
/usr/bin/python3 -c 'import rospy, rosbag, genpy, genmsg, pytest, numpy' >&2
echo /usr/bin/python3
