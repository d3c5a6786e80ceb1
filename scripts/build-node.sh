#!/usr/bin/env bash
# Builds duckiebot-node to deploy: release, with OpenSSL linked in
# statically from this machine's libssl-dev (roslibrust's HTTP client links
# OpenSSL though ROS 1's XML-RPC uses no TLS), so that the binary needs no
# libssl of a particular version where it runs (a robot's image has its
# own). Needs libssl-dev and pkg-config; the Dockerfile runs this. Prints
# the binary's path, then what it links (ldd).
set -euo pipefail
cd "$(dirname "$0")/.."
multiarch=$(gcc -dumpmachine)
lib=/usr/lib/$multiarch
if [ ! -f "$lib/libssl.a" ]; then
    echo "build-node: no $lib/libssl.a: install libssl-dev" >&2
    exit 1
fi
OPENSSL_STATIC=1 OPENSSL_LIB_DIR="$lib" OPENSSL_INCLUDE_DIR=/usr/include \
    cargo build --locked --release -p duckiebot-ros "$@" >&2
echo target/release/duckiebot-node
ldd target/release/duckiebot-node >&2 || true
