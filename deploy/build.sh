#!/usr/bin/env bash
# Installs what is missing (deploy/install.sh), then configures and builds
# direx into build/ (or $DIREX_BUILD_DIR). Used by run.sh and test.sh.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
build="${DIREX_BUILD_DIR:-$root/build}"
jobs="${DIREX_JOBS:-2}"

bash "$here/install.sh" "$@"
# npm packages of the live view page, copied into the build (monitor/web).
bash "$root/monitor/web/install.sh" >/dev/null
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE="${DIREX_BUILD_TYPE:-RelWithDebInfo}" -UDIREX_AREAS >/dev/null
cmake --build "$build" -j"$jobs"
