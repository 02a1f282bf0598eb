#!/usr/bin/env bash
# Recorder memory under accelerated soak traffic (docs/BENCHMARKS.md "Recorder
# memory"): a standalone `direx-monitor record` on its own DDS domain, fed by
# PASSES replays of SOURCE (a recording) at RATE x its recorded timing, with a
# flush every FLUSH s (the soak's 1 s divided by RATE keeps its chunk count per
# sample). Every 2 s it samples VmRSS, RssAnon and RssShmem of the recorder
# into OUT/rss.csv, then prints each one's least-squares slope over the samples
# after WARM s, per wall hour and per soak hour (= per wall hour / RATE), and
# the recorder's written samples and sequence gaps (0 = it kept up).
# Usage: tests/bench/recorder_rss.sh BIN_DIR SOURCE.mcap OUT PASSES RATE FLUSH WARM
set -u
bin=$1 src=$2 out=$3 passes=$4 rate=$5 flush=$6 warm=$7
dom=$(( (RANDOM % 60) + 150 ))
rm -rf "$out"; mkdir -p "$out"
"$bin/direx-monitor" record --domain $dom --run-dir "$out/run" --flush-period "$flush" \
  --log-level warn > "$out/rec.out" 2> "$out/rec.log" &
rec=$!
t0=$(date +%s.%N)
( while kill -0 $rec 2>/dev/null; do
    echo "$(echo "$(date +%s.%N) - $t0" | bc),$(awk '/^(VmRSS|RssAnon|RssShmem):/ {printf "%s,", $2}' /proc/$rec/status)"
    sleep 2
  done ) > "$out/rss.csv" &
mon=$!
for p in $(seq 1 "$passes"); do
  "$bin/direx-monitor" replay "$src" --domain $dom --rate "$rate" --wait-readers 1 --log-level warn \
    >> "$out/replay.out" 2>> "$out/replay.log"
done
sleep 2
kill -INT $rec; wait $rec; kill $mon 2>/dev/null
python3 - "$out" "$warm" "$rate" <<'PY'
import json, sys
out, warm, rate = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
rows = [l.strip().rstrip(",").split(",") for l in open(out + "/rss.csv")]
rows = [list(map(float, r)) for r in rows if len(r) == 4]
for col, name in ((1, "VmRSS"), (2, "RssAnon"), (3, "RssShmem")):
    pts = [(r[0], r[col] / 1024) for r in rows if r[0] >= warm]
    mt = sum(t for t, _ in pts) / len(pts); mm = sum(m for _, m in pts) / len(pts)
    s = sum((t - mt) * (m - mm) for t, m in pts) / sum((t - mt) ** 2 for t, _ in pts) * 3600
    print(f"{name}: {rows[0][col]/1024:.1f} MiB at start, {pts[0][1]:.1f} at {warm:.0f} s, "
          f"{rows[-1][col]/1024:.1f} at end ({rows[-1][0]:.0f} s); slope {s:+.2f} MiB/h wall, "
          f"{s/rate:+.2f} MiB per soak hour")
s = json.load(open(out + "/run/summary.json"))
print("written", s["recorder"]["written"], "sequence gaps",
      sum(t.get("sequence_gaps", 0) for t in s["topics"].values()))
PY
