#!/usr/bin/env python3
"""Run a primitives experiment over seeds and summarise it (docs/RESULTS.md, issue 13).

For each seed it runs (skipping a seed whose run folder already has primitives.json)

  direx run SPEC --in-process --quiet --runs-dir OUT --set seed=N --set name=NAME [--set ...]

and reads the run folder's trainer_0.json and primitives.json (written by
`direx-monitor primitives`). It prints one line per seed and the medians [min..max] over
seeds: primitives stored, distinct rolls (monitor/descriptors.h CountDistinctRolls),
settled holds (SETTLED segmentation only), replays that reproduce their behaviour (speed
within 15 %, axis within 20°), the replays' axis and speed errors, the best replay's speed
against homeokinesis' mean speed over its exploration. Only Debian's python3 (no numpy).

  deploy/experiments/primitives_series.py deploy/experiments/sphere_settled.pbtxt \\
      --seeds 11-20 --out /tmp/settled [--set controller.motor_output=COLORED_NOISE]
"""
import argparse
import glob
import json
import os
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def seeds(text):
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def spread(values):
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    return f"{statistics.median(values):.2f} [{min(values):.2f}..{max(values):.2f}]"


def run_seed(spec, s, out, name="series", sets=(), direx=os.path.join(ROOT, "build", "bin", "direx")):
    """Runs SPEC for seed s into OUT (unless a run folder NAME-*-sN there has primitives.json);
    returns that run folder, or None. Importable (deploy/experiments/switch_blend.py)."""
    pattern = os.path.join(out, f"{name}-*-s{s}", "primitives.json")
    if not glob.glob(pattern):
        cmd = [direx, "run", spec, "--in-process", "--quiet", "--runs-dir", out,
               "--set", f"seed={s}", "--set", f"name={name}"]
        for extra in sets:
            cmd += ["--set", extra]
        done = subprocess.run(cmd, stdout=subprocess.DEVNULL)
        if done.returncode != 0:
            print(f"seed {s}: direx run exited {done.returncode}", file=sys.stderr)
    found = sorted(glob.glob(pattern))
    if not found:
        # The run may be complete with its report cut short (direx run gives a report
        # 5 min): make it.
        for spec_file in sorted(glob.glob(os.path.join(out, f"{name}-*-s{s}", "spec.pbtxt"))):
            subprocess.run([os.path.join(os.path.dirname(direx), "direx-monitor"), "report",
                            os.path.dirname(spec_file)], stdout=subprocess.DEVNULL)
        found = sorted(glob.glob(pattern))
    return os.path.dirname(found[-1]) if found else None


def seed_row(out, name, s, run):
    """The per-seed numbers main prints, from run folder RUN of seed s (or None).
    Importable (deploy/experiments/noise_baseline.py)."""
    trainer = {}
    tj = sorted(glob.glob(os.path.join(out, f"{name}-*-s{s}", "trainer_0.json")))
    if tj:
        with open(tj[-1]) as f:
            trainer = json.load(f)
    prims = {}
    if run:
        with open(os.path.join(run, "primitives.json")) as f:
            prims = json.load(f).get("0", {})
    replays = [p for p in prims.get("primitives", []) if "replay" in p]
    row = {
        "seed": s,
        "primitives": len(prims.get("primitives", [])),
        "distinct_rolls": trainer.get("distinct_rolls", 0),
        "holds_settled": trainer.get("holds_settled"),
        "holds": len(trainer["holds"]) if "holds" in trainer else None,
        "reproduced": sum(1 for p in replays if p.get("reproduces")),
        "replayed": len(replays),
        "axis_error": statistics.median([p["axis_error_deg"] for p in replays]) if replays else None,
        "speed_error": statistics.median([abs(p["speed_error"]) for p in replays
                                          if p.get("speed_error") is not None]) if replays else None,
        "best": prims.get("best_replay_speed"),
        "homeokinesis": prims.get("homeokinesis", {}).get("speed"),
        "coherence": statistics.median([p["behaviour"]["coherence"] for p in prims.get("primitives", [])])
        if prims.get("primitives") else None,
    }
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("spec", help="experiment spec, e.g. deploy/experiments/sphere_settled.pbtxt")
    ap.add_argument("--seeds", default="11-20", help="seeds, e.g. 1-5,11 (default 11-20)")
    ap.add_argument("--out", required=True, help="runs folder")
    ap.add_argument("--name", default="series", help="run name prefix (default series)")
    ap.add_argument("--set", action="append", default=[], help="extra --set PATH=VALUE for every run")
    ap.add_argument("--direx", default=os.path.join(ROOT, "build", "bin", "direx"))
    args = ap.parse_args()
    rows = []
    for s in seeds(args.seeds):
        run = run_seed(args.spec, s, args.out, args.name, args.set, args.direx)
        row = seed_row(args.out, args.name, s, run)
        rows.append(row)
        held = f"{row['holds_settled']}/{row['holds']} holds settled, " if row["holds"] is not None else ""
        print(f"seed {s}: {held}{row['primitives']} primitives, {row['distinct_rolls']} distinct rolls, "
              f"{row['reproduced']}/{row['replayed']} replays reproduce, axis error "
              f"{row['axis_error'] if row['axis_error'] is None else round(row['axis_error'])} deg, "
              f"best replay {row['best']} vs homeokinesis {row['homeokinesis']} L/s"
              + ("" if run else " (no primitives.json)"))
    n = len(rows)
    print(f"\n{n} seeds ({args.seeds}), median [min..max]:")
    if any(r["holds"] is not None for r in rows):
        print(f"  settled holds        {spread([r['holds_settled'] for r in rows])} of {spread([r['holds'] for r in rows])}")
    print(f"  primitives           {spread([r['primitives'] for r in rows])}")
    print(f"  behaviour coherence  {spread([r['coherence'] for r in rows])}")
    print(f"  distinct rolls       {spread([r['distinct_rolls'] for r in rows])}; >= 3 in "
          f"{sum(1 for r in rows if r['distinct_rolls'] >= 3)}/{n}")
    print(f"  replays reproduce    {sum(r['reproduced'] for r in rows)} of {sum(r['replayed'] for r in rows)}; "
          f"seeds where every replay does: {sum(1 for r in rows if r['replayed'] and r['reproduced'] == r['replayed'])}/{n}")
    print(f"  axis error (deg)     {spread([r['axis_error'] for r in rows])}")
    print(f"  |speed error|        {spread([r['speed_error'] for r in rows])}")
    print(f"  best replay (L/s)    {spread([r['best'] for r in rows])}")
    print(f"  homeokinesis (L/s)   {spread([r['homeokinesis'] for r in rows])}")
    print(f"  best >= homeokinesis {sum(1 for r in rows if r['best'] is not None and r['homeokinesis'] is not None and r['best'] >= r['homeokinesis'])}/{n}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
