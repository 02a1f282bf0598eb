#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the default
# experiment with every service on this machine: the sphere under
# homeokinesis for two simulated minutes (deploy/experiments/
# sphere_homeokinesis.pbtxt), with direx-sim, direx-controller and the
# direx-monitor recorder, started and stopped by the launcher. The run folder
# (runs/<run-id>/: resolved spec, logs, recording.mcap, metrics, report.md
# with plots, run_summary.json) is printed at the end, after a table of the
# run beside its controls of the same seed (zero controller, fixed C = I;
# deploy/experiments/controls/), also written to RUN_DIR/paired_summary.md.
# Arguments go to `direx run`, e.g. --set seed=3 or --duration 30; a first
# argument ending in .pbtxt replaces the default spec.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
build="${DIREX_BUILD_DIR:-$root/build}"

bash "$here/build.sh"
spec="$here/experiments/sphere_homeokinesis.pbtxt"
default=1
if [[ $# -gt 0 && "$1" == *.pbtxt ]]; then
  spec="$1"
  default=0
  shift
fi
cd "$root"
run_dir=$("$build/bin/direx" run "$spec" "$@" | tail -n 1)
echo "$run_dir"
# The default experiment's claim stands beside its controls, same seed and
# settings: the zero controller and a fixed C = I (in one process each; fast).
if [[ $default -eq 1 && -d "$run_dir" ]]; then
  controls=()
  for control in zero fixed_identity; do
    echo "direx: control '$control', same seed and settings" >&2
    controls+=("$("$build/bin/direx" run "$here/experiments/controls/$control.pbtxt" "$@" \
                 --in-process --quiet 2>/dev/null | tail -n 1)")
  done
  python3 "$here/paired_summary.py" "$run_dir" "${controls[@]}"
  echo "$run_dir"
fi
