#!/usr/bin/env python3
"""Does a homeokinetic roll survive when learning stops? (docs/RESULTS.md, issue 13)

The ceiling for replaying a behaviour: the controller that made it, frozen. For each seed
and freezing time T it runs

  direx run deploy/experiments/controls/learned_frozen.pbtxt --in-process \
      --set seed=N --set controller.learn_for_s=T --set duration_s=T+60

and compares the roll of the 3 s before T (rolling axis in the body frame, planar speed)
with the roll from T+10 s to T+60 s, the way a primitive's replay is compared with its
behaviour (monitor/descriptors.h): it reproduces when the speed is within 15 % and the
axis within 20 degrees. Prints one line per run and a summary per T (median [min..max]).
Only Debian's python3 (no numpy).

  deploy/experiments/controls/frozen_axis.py --seeds 11-20 --at 300,600 --out /tmp/frozen
"""
import argparse
import csv
import glob
import math
import os
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def seeds(text):
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def describe(rows, begin, end):
    """Mean unit body-frame ω (with its sense), its coherence, mean planar speed."""
    sx = sy = sz = 0.0
    n = 0
    for r in rows[begin:end]:
        w = (float(r["x3"]), float(r["x4"]), float(r["x5"]))
        norm = math.sqrt(sum(c * c for c in w))
        if norm > 1e-9:
            sx, sy, sz, n = sx + w[0] / norm, sy + w[1] / norm, sz + w[2] / norm, n + 1
    mean = (sx / max(n, 1), sy / max(n, 1), sz / max(n, 1))
    coherence = math.sqrt(sum(c * c for c in mean))
    axis = tuple(c / coherence for c in mean) if coherence > 1e-9 else (0.0, 0.0, 0.0)
    dt = float(rows[1]["t"]) - float(rows[0]["t"])
    dist = 0.0
    for a, b in zip(rows[begin:end - 1], rows[begin + 1:end]):
        dist += math.hypot(float(b["px"]) - float(a["px"]), float(b["py"]) - float(a["py"]))
    return axis, coherence, dist / (dt * max(end - begin - 1, 1))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", default="11-20", help="seeds, e.g. 1-5,11 (default 11-20)")
    ap.add_argument("--at", default="300,600", help="freezing times T in s (default 300,600)")
    ap.add_argument("--out", required=True, help="runs folder")
    ap.add_argument("--direx", default=os.path.join(ROOT, "build", "bin", "direx"))
    args = ap.parse_args()
    spec = os.path.join(ROOT, "deploy", "experiments", "controls", "learned_frozen.pbtxt")
    results = {}
    for T in [int(t) for t in args.at.split(",")]:
        for s in seeds(args.seeds):
            name = f"frozen-T{T}"
            found = sorted(glob.glob(os.path.join(args.out, f"{name}-*-s{s}", "timeline_0.csv")))
            if not found:
                subprocess.run([args.direx, "run", spec, "--in-process", "--quiet", "--runs-dir", args.out,
                                "--set", f"seed={s}", "--set", f"controller.learn_for_s={T}",
                                "--set", f"duration_s={T + 60}", "--set", f"name={name}"],
                               check=True, stdout=subprocess.DEVNULL)
                found = sorted(glob.glob(os.path.join(args.out, f"{name}-*-s{s}", "timeline_0.csv")))
            with open(found[-1]) as f:
                rows = list(csv.DictReader(f))
            dt = float(rows[1]["t"]) - float(rows[0]["t"])
            i = int(round(T / dt))
            a1, c1, v1 = describe(rows, i - int(round(3 / dt)), i)
            a2, c2, v2 = describe(rows, i + int(round(10 / dt)), i + int(round(60 / dt)))
            angle = math.degrees(math.acos(max(-1.0, min(1.0, sum(p * q for p, q in zip(a1, a2))))))
            speed_err = abs(v2 - v1) / v1 if v1 > 0 else math.inf
            ok = angle <= 20 and speed_err <= 0.15
            results.setdefault(T, []).append((angle, speed_err, v1, v2, ok))
            print(f"seed {s} T {T}: before coherence {c1:.2f} speed {v1:.2f} m/s; after coherence {c2:.2f} "
                  f"speed {v2:.2f} m/s; axis {angle:.0f} deg, speed error {speed_err:.2f}: "
                  f"{'reproduces' if ok else 'does not reproduce'}")
    for T, r in sorted(results.items()):
        def med(k):
            v = [x[k] for x in r]
            return f"{statistics.median(v):.2f} [{min(v):.2f}..{max(v):.2f}]"
        print(f"T = {T} s, {len(r)} seeds: axis error {med(0)} deg, speed error {med(1)}, speed before {med(2)}, "
              f"after {med(3)}; reproduces {sum(x[4] for x in r)}/{len(r)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
