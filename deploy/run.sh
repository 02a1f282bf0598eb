#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the default
# experiment with every service on this machine: the sphere under
# homeokinesis for two simulated minutes (deploy/experiments/
# sphere_homeokinesis.pbtxt), with direx-sim, direx-controller and the
# direx-monitor recorder, started and stopped by the launcher. The run folder
# (runs/<run-id>/: resolved spec, logs, recording.mcap, metrics, report.md
# with plots, run_summary.json) is printed at the end.
# Arguments go to `direx run`, e.g. --set seed=3 or --duration 30; a first
# argument ending in .pbtxt replaces the default spec.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
build="${DIREX_BUILD_DIR:-$root/build}"

bash "$here/build.sh"
spec="$here/experiments/sphere_homeokinesis.pbtxt"
if [[ $# -gt 0 && "$1" == *.pbtxt ]]; then
  spec="$1"
  shift
fi
cd "$root"
exec "$build/bin/direx" run "$spec" "$@"
