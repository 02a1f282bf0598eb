#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the default
# experiment with every service on this machine. For now that is the runtime
# demo: direx-demo-pong answers direx-demo-ping over DDS (shared memory and
# loopback UDP only), and ping prints round-trip statistics as JSON.
# Arguments are passed to direx-demo-ping (e.g. --set demo.messages=10000).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
build="${DIREX_BUILD_DIR:-$root/build}"

bash "$here/build.sh"
bin="$build/bin"
domain="${DIREX_DOMAIN:-7}"
"$bin/direx-demo-pong" --domain "$domain" &
pong=$!
trap 'kill -TERM $pong 2>/dev/null; wait $pong 2>/dev/null || true' EXIT
"$bin/direx-demo-ping" --domain "$domain" --warmup 100 "$@"
