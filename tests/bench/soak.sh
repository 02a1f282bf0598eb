#!/usr/bin/env bash
# Soak (docs/BENCHMARKS.md "Soak"): N spheres (default 16) free-running at real
# time with direx-controller and the recorder over DDS, for D simulated seconds
# (default 3600). Every S seconds (default 10) it samples the resident memory
# (VmRSS) of each service into rss.csv; at the end it prints, per service, the
# RSS slope after the warm-up (least squares over samples after W seconds,
# default 600, in MiB per hour), and from the run folder: steps, the sim's
# stale_ticks (steps without a fresh command) and lagging_commands (steps
# driven by the answer to an older sample), and the recorder's drops and
# sequence gaps per topic. Exit 0 when memory is flat (|slope| <= 8 MiB/h per
# service), 0 drops, 0 gaps and every step driven by a fresh command; else 1.
# -D picks the DDS domain (default: a random one in 120..219).
# Usage: tests/bench/soak.sh [-b BIN_DIR] [-n ROBOTS] [-d SECONDS] [-s SAMPLE_S] [-w WARMUP_S] [-o OUT_DIR] [-D DOMAIN]
set -euo pipefail
bin=build/bin robots=16 duration=3600 every=10 warmup=600 out="" domain=$(( (RANDOM % 100) + 120 ))
while getopts "b:n:d:s:w:o:D:" o; do
  case "$o" in
    b) bin="$OPTARG" ;; n) robots="$OPTARG" ;; d) duration="$OPTARG" ;;
    s) every="$OPTARG" ;; w) warmup="$OPTARG" ;; o) out="$OPTARG" ;; D) domain="$OPTARG" ;;
    *) echo "usage: $0 [-b BIN_DIR] [-n ROBOTS] [-d SECONDS] [-s SAMPLE_S] [-w WARMUP_S] [-o OUT_DIR] [-D DOMAIN]" >&2
       exit 2 ;;
  esac
done
[ -n "$out" ] || out="$(mktemp -d)"
mkdir -p "$out"
bin="$(cd "$bin" && pwd)"
{
  echo "name: \"soak\" duration_s: $duration time_mode: FREE_RUNNING"
  echo 'sim { real_time_factor: 1 }'
  echo 'controller { form: MOTOR_SPACE drive_motors: true ownership_strength: 10 }'
  for i in $(seq 0 $((robots - 1))); do echo "robots { id: $i }"; done
} > "$out/spec.pbtxt"
"$bin/direx" run "$out/spec.pbtxt" --quiet --runs-dir "$out/runs" --set "domain_id=$domain" \
  >"$out/direx.out" 2>"$out/direx.log" &
launcher=$!
trap 'kill "$launcher" 2>/dev/null || true' INT TERM
echo "t_s,service,rss_kib,load1" > "$out/rss.csv"
t0=$(date +%s)
while kill -0 "$launcher" 2>/dev/null; do
  now=$(( $(date +%s) - t0 ))
  load="$(cut -d' ' -f1 /proc/loadavg)"
  for pid in $(pgrep -P "$launcher" || true); do
    comm="$(cat "/proc/$pid/comm" 2>/dev/null || true)"
    case "$comm" in
      direx-sim|direx-controlle) ;;
      direx-monitor) tr '\0' ' ' < "/proc/$pid/cmdline" | grep -q ' record ' || continue ;;
      *) continue ;;
    esac
    rss="$(awk '/^VmRSS:/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)"
    [ -n "$rss" ] && echo "$now,$comm,$rss,$load" >> "$out/rss.csv"
  done
  sleep "$every"
done
wait "$launcher" || { echo "direx run failed:" >&2; tail -20 "$out/direx.log" >&2; exit 1; }
run="$(ls -d "$out"/runs/*/ | head -1)"
echo "run: $run"
grep -E "simulated in|run took" "$out/direx.log" || true
python3 - "$out/rss.csv" "$run" "$warmup" "$robots" <<'PY'
import csv, json, sys
rss_csv, run, warmup, robots = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
series = {}
loads = []
for row in csv.DictReader(open(rss_csv)):
    series.setdefault(row["service"], []).append((float(row["t_s"]), float(row["rss_kib"]) / 1024))
    loads.append(float(row["load1"]))
ok = True
for name, pts in sorted(series.items()):
    after = [(t, m) for t, m in pts if t >= warmup]
    if len(after) < 3:
        print(f"{name}: too few samples after the warm-up ({len(after)})"); ok = False; continue
    n = len(after); mt = sum(t for t, _ in after) / n; mm = sum(m for _, m in after) / n
    slope = sum((t - mt) * (m - mm) for t, m in after) / sum((t - mt) ** 2 for t, _ in after)
    per_h = slope * 3600
    flat = abs(per_h) <= 8
    ok &= flat
    print(f"{name}: RSS {pts[0][1]:.1f} MiB at start, {after[0][1]:.1f} after warm-up, "
          f"{pts[-1][1]:.1f} at end; slope after {warmup:.0f} s: {per_h:+.2f} MiB/h "
          f"({'flat' if flat else 'NOT flat'}, {n} samples)")
if loads:
    s = sorted(loads)
    print(f"load average (1 min): median {s[len(s)//2]:.1f}, min {s[0]:.1f}, max {s[-1]:.1f}")
sim = json.load(open(run + "services.json"))["services"].get("sim", {})
steps = sim.get("steps", 0)
stale, lagging = sim.get("stale_ticks", 0), sim.get("lagging_commands", 0)
print(f"sim: {steps} steps x {robots} robots; stale_ticks {stale}, lagging_commands {lagging}, "
      f"divergences {sim.get('divergences', 0)}")
ok &= stale == 0 and lagging == 0 and steps > 0
topics = json.load(open(run + "summary.json"))["topics"]
for name, t in sorted(topics.items()):
    bad = t.get("dropped", 0) or t.get("sequence_gaps", 0)
    ok &= not bad
    print(f"recorder {name}: {t['count']} recorded, dropped {t.get('dropped', 0)}, "
          f"sequence gaps {t.get('sequence_gaps', 0)}")
print("SOAK", "PASSED" if ok else "FAILED")
sys.exit(0 if ok else 1)
PY
