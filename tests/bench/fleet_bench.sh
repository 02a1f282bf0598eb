#!/usr/bin/env bash
# Fleet speed (docs/BENCHMARKS.md "Fleet speed"): N spheres (default 64) in one
# direx-sim, lock-step with direx-controller and the recorder over DDS, against
# the physics alone of the same robots in the same run: the sim's `physics_us`
# counter (wall time inside World::step, services.json). Each round runs every
# variant once, interleaved, so that the machine's load hits them alike.
#   loop_s     the launcher's "… s simulated in T s"
#   physics_s  physics_us / 1e6 of that run
#   ratio      physics_s / loop_s = the loop's speed / the physics' speed
# Variants are environment settings of direx (e.g. DIREX_ASYNC_TOPICS=...), given
# as NAME=ENV pairs after the options; the default is one variant, "default".
# Usage: tests/bench/fleet_bench.sh [-b BIN_DIR] [-n ROBOTS] [-d SECONDS] [-r ROUNDS] [NAME=ENV ...]
set -euo pipefail
bin=build/bin robots=64 duration=10 rounds=3
while getopts "b:n:d:r:" o; do
  case "$o" in
    b) bin="$OPTARG" ;; n) robots="$OPTARG" ;; d) duration="$OPTARG" ;; r) rounds="$OPTARG" ;;
    *) echo "usage: $0 [-b BIN_DIR] [-n ROBOTS] [-d SECONDS] [-r ROUNDS] [NAME=ENV ...]" >&2; exit 2 ;;
  esac
done
shift $((OPTIND - 1))
variants=("$@")
[ ${#variants[@]} -gt 0 ] || variants=("default=")
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
{
  echo "name: \"fleet\" duration_s: $duration time_mode: LOCK_STEP"
  echo 'controller { form: MOTOR_SPACE drive_motors: true ownership_strength: 10 }'
  for i in $(seq 0 $((robots - 1))); do echo "robots { id: $i }"; done
} > "$out/spec.pbtxt"
domain=$(( (RANDOM % 100) + 120 ))
printf 'round\tvariant\tload1\tloop_s\tphysics_s\tratio\tsteps_per_s\tmisses\n'
for r in $(seq 1 "$rounds"); do
  for v in "${variants[@]}"; do
    name="${v%%=*}" env="${v#*=}"
    load="$(cut -d' ' -f1 /proc/loadavg)"
    rm -rf "$out/runs"
    env $env "$bin/direx" run "$out/spec.pbtxt" --quiet --runs-dir "$out/runs" \
      --set "domain_id=$domain" >/dev/null 2>"$out/log" || { cat "$out/log" >&2; exit 1; }
    loop_s="$(sed -n 's/^direx: .* s simulated in \([0-9.e+-]*\) s$/\1/p' "$out/log" | tail -1)"
    read -r physics_s steps misses < <(python3 -c '
import json, sys
s = json.load(open(sys.argv[1]))["services"]["sim"]
print(s.get("physics_us", 0) / 1e6, s.get("steps", 0), s.get("lockstep_miss", 0))' \
      "$(ls -d "$out"/runs/*/)services.json")
    printf '%s\t%s\t%s\t%s\t%.3f\t%.3f\t%.0f\t%s\n' "$r" "$name" "$load" "$loop_s" "$physics_s" \
      "$(echo "$physics_s / $loop_s" | bc -l)" "$(echo "$steps / $loop_s" | bc -l)" "$misses"
  done
done
