#!/usr/bin/env bash
# Installs the npm packages of the live view page (three, uplot, protobufjs)
# into monitor/web/node_modules, from package-lock.json; the build copies
# their dist files into build/share/direx/liveview (monitor/web/bundle.cmake).
# Called by deploy/build.sh; safe to run again.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$here"
# npm writes node_modules/.package-lock.json on every install: newer than the
# lock file means it is installed from it already.
if [[ node_modules/.package-lock.json -nt package-lock.json ]]; then
  exit 0
fi
npm ci --no-audit --no-fund --ignore-scripts
