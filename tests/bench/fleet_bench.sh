#!/usr/bin/env bash
# Fleet speed (docs/BENCHMARKS.md "Fleet speed"): N spheres (default 64) in one
# direx-sim, lock-step with direx-controller and the recorder over DDS, against
# the physics alone of the same robots. Each round runs every variant once and,
# right after each, the physics alone (build/bench/fleet_physics_bench: the
# run's resolved spec, one World per robot on one thread, no bus, the same
# number of steps), interleaved, so that the machine's load hits them alike.
#   loop_s      the launcher's "… s simulated in T s"
#   alone_s     the physics alone, wall seconds for the same steps
#   ratio       alone_s / loop_s = the loop's speed / the physics' speed
#   in_run_s    the sim's own `physics_us` counter of that run (wall time
#               inside World::step, summed over robots, services.json)
#   in_run_ratio  in_run_s / loop_s
# A run whose launcher exits non-zero (a service slow to stop on a busy
# machine) is reported on stderr and still measured.
# Variants are environment settings of direx (e.g. DIREX_ASYNC_TOPICS=...), given
# as NAME=ENV pairs after the options; the default is one variant, "default".
# -D picks the DDS domain (default: a random one in 120..219).
# Usage: tests/bench/fleet_bench.sh [-b BIN_DIR] [-n ROBOTS] [-d SECONDS] [-r ROUNDS] [-D DOMAIN] [NAME=ENV ...]
set -euo pipefail
bin=build/bin robots=64 duration=10 rounds=3 domain=$(( (RANDOM % 100) + 120 ))
while getopts "b:n:d:r:D:" o; do
  case "$o" in
    b) bin="$OPTARG" ;; n) robots="$OPTARG" ;; d) duration="$OPTARG" ;; r) rounds="$OPTARG" ;; D) domain="$OPTARG" ;;
    *) echo "usage: $0 [-b BIN_DIR] [-n ROBOTS] [-d SECONDS] [-r ROUNDS] [-D DOMAIN] [NAME=ENV ...]" >&2; exit 2 ;;
  esac
done
shift $((OPTIND - 1))
bench="$bin/../bench"
variants=("$@")
[ ${#variants[@]} -gt 0 ] || variants=("default=")
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
{
  echo "name: \"fleet\" duration_s: $duration time_mode: LOCK_STEP"
  echo 'controller { form: MOTOR_SPACE drive_motors: true ownership_strength: 10 }'
  for i in $(seq 0 $((robots - 1))); do echo "robots { id: $i }"; done
} > "$out/spec.pbtxt"
printf 'round\tvariant\tload1\tloop_s\tsteps_per_s\talone_s\tratio\tin_run_s\tin_run_ratio\tmisses\n'
for r in $(seq 1 "$rounds"); do
  for v in "${variants[@]}"; do
    name="${v%%=*}" env="${v#*=}"
    load="$(cut -d' ' -f1 /proc/loadavg)"
    rm -rf "$out/runs"
    rc=0
    env $env "$bin/direx" run "$out/spec.pbtxt" --quiet --runs-dir "$out/runs" \
      --set "domain_id=$domain" >/dev/null 2>"$out/log" || rc=$?
    # A service that failed to stop still leaves a complete loop: say so, go on.
    [ "$rc" = 0 ] || { echo "round $r $name: direx run exited $rc:" >&2; grep -v '^direx: {' "$out/log" >&2; }
    loop_s="$(sed -n 's/^direx: .* s simulated in \([0-9.e+-]*\) s$/\1/p' "$out/log" | tail -1)"
    run="$(ls -d "$out"/runs/*/)"
    read -r physics_s steps misses < <(python3 -c '
import json, sys
s = json.load(open(sys.argv[1]))["services"]["sim"]
print(s.get("physics_us", 0) / 1e6, s.get("steps", 0), s.get("lockstep_miss", 0))' \
      "${run}services.json")
    alone_s="$("$bench/fleet_physics_bench" --spec "${run}spec.pbtxt" --steps "$steps" |
      sed -n 's/.* wall_s \([0-9.e+-]*\) .*/\1/p')"
    printf '%s\t%s\t%s\t%s\t%.1f\t%.3f\t%.3f\t%.3f\t%.3f\t%s\n' "$r" "$name" "$load" "$loop_s" \
      "$(echo "$steps / $loop_s" | bc -l)" "$alone_s" "$(echo "$alone_s / $loop_s" | bc -l)" \
      "$physics_s" "$(echo "$physics_s / $loop_s" | bc -l)" "$misses"
  done
done
