#!/usr/bin/env bash
# The closed loop in three placements, interleaved round by round so that the
# machine's load hits them alike (docs/BENCHMARKS.md "Closed loop"):
#   closed_loop  the old in-process loop (direx-hk-experiment, no bus at all)
#   in-process   direx-sim + direx-controller components in one direx-node,
#                on the in-memory bus (protobuf messages, same as over DDS)
#   dds          the same two components as processes over DDS, lock-step
# Each prints the seconds of the loop alone for 120 simulated seconds.
# Usage: tests/bench/placement_bench.sh [BIN_DIR] [ROUNDS]
set -euo pipefail
bin="${1:-build/bin}"
rounds="${2:-3}"
spec="$(dirname "$0")/../../deploy/experiments/sphere_homeokinesis.pbtxt"
out="$(mktemp -d)"
two=(--set 'services[0]={name: "controller" binary: "direx-controller"}'
     --set 'services[1]={name: "sim" binary: "direx-sim"}')
loop_s() { sed -n 's/^direx: .* s simulated in \([0-9.e+-]*\) s$/\1/p' "$1" | tail -1; }
printf 'round\tclosed_loop_s\tin_process_s\tdds_s\n'
for r in $(seq 1 "$rounds"); do
  t0=$(date +%s.%N)
  "$bin/direx-hk-experiment" --robot sphere --form motor --seconds 120 --seeds 1 --fixed-start 1 \
      --plots 0 --quiet --out "$out/hk" >/dev/null 2>&1
  closed=$(echo "$(date +%s.%N) - $t0" | bc)
  "$bin/direx" run "$spec" --in-process --quiet --runs-dir "$out/runs" "${two[@]}" >/dev/null 2>"$out/in.log"
  "$bin/direx" run "$spec" --quiet --runs-dir "$out/runs" "${two[@]}" >/dev/null 2>"$out/dds.log"
  printf '%s\t%s\t%s\t%s\n' "$r" "$closed" "$(loop_s "$out/in.log")" "$(loop_s "$out/dds.log")"
done
rm -rf "$out"
