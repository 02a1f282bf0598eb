#!/usr/bin/env bash
# The test command: installs what is missing, builds, and runs the test suite
# (everything except tests labelled `long`). Extra arguments go to ctest,
# e.g. deploy/test.sh -R Demo, or -L long to run the long experiments.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
build="${DIREX_BUILD_DIR:-$root/build}"

bash "$here/build.sh" --with-test-tools
# npm packages of the independent MCAP readers (monitor tests only).
bash "$root/tests/monitor/js/install.sh" >/dev/null
# Shared-memory leftovers of earlier killed participants (specs/fastdds.md 8).
fastdds shm clean >/dev/null 2>&1 || true
status=0
if [[ $# -gt 0 ]]; then
  ctest --test-dir "$build" --output-on-failure -j2 "$@" || status=$?
else
  ctest --test-dir "$build" --output-on-failure -j2 -LE long || status=$?
fi
fastdds shm clean >/dev/null 2>&1 || true
exit $status
