#!/usr/bin/env bash
# The closed loop in two placements, interleaved round by round so that the
# machine's load hits them alike (docs/BENCHMARKS.md "Closed loop"):
#   in-process   direx-sim + direx-controller components in one direx-node,
#                on the in-memory bus (protobuf messages, same as over DDS)
#   dds          the same two components as processes over DDS, lock-step
# Each prints the seconds of the loop alone (the launcher's "… s simulated in
# T s") for 120 simulated seconds.
# Usage: tests/bench/placement_bench.sh [BIN_DIR] [ROUNDS]
set -euo pipefail
bin="${1:-build/bin}"
rounds="${2:-3}"
spec="$(dirname "$0")/../../deploy/experiments/sphere_homeokinesis.pbtxt"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
two=(--set 'services[0]={name: "controller" binary: "direx-controller"}'
     --set 'services[1]={name: "sim" binary: "direx-sim"}')
loop_s() { sed -n 's/^direx: .* s simulated in \([0-9.e+-]*\) s$/\1/p' "$1" | tail -1; }
printf 'round\tin_process_s\tdds_s\tratio\n'
for r in $(seq 1 "$rounds"); do
  "$bin/direx" run "$spec" --in-process --quiet --runs-dir "$out/runs" "${two[@]}" >/dev/null 2>"$out/in.log"
  "$bin/direx" run "$spec" --quiet --runs-dir "$out/runs" "${two[@]}" >/dev/null 2>"$out/dds.log"
  in_s="$(loop_s "$out/in.log")"
  dds_s="$(loop_s "$out/dds.log")"
  printf '%s\t%s\t%s\t%.2f\n' "$r" "$in_s" "$dds_s" "$(echo "$dds_s / $in_s" | bc -l)"
done
