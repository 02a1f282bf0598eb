#!/usr/bin/env bash
# Installs the npm packages that the monitor tests use as independent MCAP and
# protobuf readers (@mcap/core, protobufjs) into tests/monitor/js/node_modules.
# Called by deploy/; safe to run again.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$here"
if [[ -f package-lock.json ]]; then
  npm ci --no-audit --no-fund
else
  npm install --no-audit --no-fund
fi
