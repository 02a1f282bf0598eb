#!/usr/bin/env python3
"""Homeokinesis against its controls, paired by seed.

Runs the learning spec and each control spec of this folder with
`direx run SPEC --in-process --set seed=N [--set ...]` for every seed and setting (control
period, sensor-noise strength), at most --jobs at a time, reads each run's
run_summary.json and writes

  OUT/runs.jsonl   one line per run: setting, condition, seed, the metrics (resumable: a
                   run already listed is not run again)
  OUT/table.md     per setting and metric: median [IQR] of every condition, and the paired
                   gain learning - control per seed (mean, 95 % percentile bootstrap
                   interval over seeds, seeded) with the number of seeds where learning is
                   ahead

Only Debian's python3 (no numpy). Each run folder keeps spec.pbtxt, run_summary.json and
the logs; the recording, timeline and plots are deleted unless --keep.

  deploy/experiments/controls/measure.py --out /tmp/controls --seeds 1-30 \
      --rates 0.01,0.02 --noise 0.02,0.1,0.3 --conditions learning,zero,fixed_identity,noise_only
"""
import argparse
import concurrent.futures
import json
import math
import os
import queue
import random
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", "..", ".."))

SPECS = {
    "learning": os.path.join(REPO, "deploy", "experiments", "sphere_homeokinesis.pbtxt"),
    "zero": os.path.join(HERE, "zero.pbtxt"),
    "fixed_identity": os.path.join(HERE, "fixed_identity.pbtxt"),
    "fixed_0p3_identity": os.path.join(HERE, "fixed_0p3_identity.pbtxt"),
    "fixed_minus_identity": os.path.join(HERE, "fixed_minus_identity.pbtxt"),
    "learned_frozen": os.path.join(HERE, "learned_frozen.pbtxt"),
    "noise_only": os.path.join(HERE, "noise_only.pbtxt"),
    "hexapod_learning": os.path.join(REPO, "deploy", "experiments", "hexapod_homeokinesis.pbtxt"),
    "hexapod_zero": os.path.join(HERE, "hexapod_zero.pbtxt"),
    "hexapod_fixed_identity": os.path.join(HERE, "hexapod_fixed_identity.pbtxt"),
    "hexapod_noise_only": os.path.join(HERE, "hexapod_noise_only.pbtxt"),
}

# Higher is "more" for every metric; onset is reported with never = the run's duration
# (censored), so a lower onset is earlier.
METRICS = [
    ("onset_s", "onset (s, never = T)"),
    ("travel_L_per_s", "travel (L/s)"),
    ("travel_windowed_L_per_s", "travel per 10 s (L/s)"),
    ("sway_rms_L_per_s", "sway RMS (L/s)"),
    ("moving_fraction", "moving fraction"),
    ("modes_visited", "rolling modes visited"),
    ("directions_visited", "rolling directions visited"),
    ("occupancy_entropy_bits", "mode occupancy entropy (bits)"),
    ("mode_changes", "mode changes"),
    ("upright_fraction", "upright fraction"),
]


def parse_seeds(text):
    seeds = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            seeds.extend(range(int(a), int(b) + 1))
        else:
            seeds.append(int(part))
    return seeds


def setting_name(dt, noise):
    return "%gHz_noise%g" % (round(1.0 / dt), noise)


# One DDS domain per concurrent job, so that two runs' launchers never meet.
DOMAINS = queue.Queue()


def run_one(args, setting, dt, noise, condition, seed):
    domain = DOMAINS.get()
    try:
        for attempt in range(3):
            try:
                return run_attempt(args, setting, dt, noise, condition, seed, domain)
            except RuntimeError as e:
                error = e
                print("retrying after: %s" % e, file=sys.stderr, flush=True)
        raise error
    finally:
        DOMAINS.put(domain)


def run_attempt(args, setting, dt, noise, condition, seed, domain):
    runs_dir = os.path.join(args.out, "runs", setting, condition)
    os.makedirs(runs_dir, exist_ok=True)
    cmd = [args.bin, "run", SPECS[condition], "--in-process", "--set", "seed=%d" % seed,
           "--set", "domain_id=%d" % domain,
           "--set", "sim.control_dt=%g" % dt, "--set", "controller.noise.strength=%g" % noise,
           "--set", "duration_s=%g" % args.duration, "--runs-dir", runs_dir, "--quiet"]
    cmd += sum((["--set", s] for s in args.set), [])
    done = subprocess.run(cmd, capture_output=True, text=True)
    lines = [l for l in done.stdout.splitlines() if l.strip()]
    if done.returncode != 0 or not lines:
        raise RuntimeError("%s failed (%d):\n%s" % (" ".join(cmd), done.returncode,
                                                     done.stderr[-2000:]))
    run_dir = lines[-1]
    if not os.path.exists(os.path.join(run_dir, "run_summary.json")):
        raise RuntimeError("%s: no run_summary.json:\n%s" % (run_dir, done.stderr[-2000:]))
    with open(os.path.join(run_dir, "run_summary.json")) as f:
        summary = json.load(f)
    robot = summary["robots"][0]
    row = {"setting": setting, "control_dt": dt, "noise": noise, "condition": condition,
           "seed": seed, "duration_s": summary["duration_s"], "run_dir": run_dir,
           "command": " ".join(c for c in cmd if not c.startswith("domain_id"))}
    for key, _ in METRICS:
        value = robot.get(key, robot.get("rolling_modes", {}).get(key))
        row[key] = value
    if not args.keep:
        for name in ("recording.mcap", "plots", "timeline_0.csv", "metrics.csv"):
            path = os.path.join(run_dir, name)
            if os.path.isdir(path):
                shutil.rmtree(path)
            elif os.path.exists(path):
                os.remove(path)
    return row


def quantile(values, q):
    v = sorted(values)
    if not v:
        return float("nan")
    pos = q * (len(v) - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (pos - lo) * (v[hi] - v[lo])


def value_of(row, key):
    v = row.get(key)
    if key == "onset_s" and v is None:
        return row["duration_s"]  # never rolled: censored at the run's end
    return v


def bootstrap_mean(diffs, rng, reps):
    n = len(diffs)
    means = sorted(sum(rng.choice(diffs) for _ in range(n)) / n for _ in range(reps))
    return quantile(means, 0.025), quantile(means, 0.975)


def fmt(v):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if abs(v) >= 100:
        return "%.0f" % v
    if abs(v) >= 10:
        return "%.1f" % v
    return "%.3g" % v


def write_table(args, rows):
    rng = random.Random(args.boot_seed)
    out = ["# Homeokinesis against its controls, paired by seed", "",
           "Generated by `deploy/experiments/controls/measure.py`; %d runs. Gain = learning - "
           "control per seed: mean, 95 %% bootstrap interval (%d resamples of the seeds, seed "
           "%d), and seeds where learning is higher (onset: earlier). Onset never reached = "
           "the run's duration." % (len(rows), args.boot, args.boot_seed), ""]
    settings = sorted({r["setting"] for r in rows})
    for setting in settings:
        here = [r for r in rows if r["setting"] == setting]
        conds = sorted({r["condition"] for r in here}, key=lambda c: (c != "learning" and
                                                                       c != "hexapod_learning", c))
        learning = conds[0]
        out += ["## %s" % setting, ""]
        by = {c: {r["seed"]: r for r in here if r["condition"] == c} for c in conds}
        seeds = sorted(by[learning])
        out.append("| metric | " + " | ".join(
            "%s median [IQR] (n, rolled)" % c for c in conds) + " |")
        out.append("|---" * (len(conds) + 1) + "|")
        for key, label in METRICS:
            if all(value_of(r, key) is None for r in here):
                continue
            cells = []
            for c in conds:
                vals = [value_of(r, key) for r in by[c].values() if value_of(r, key) is not None]
                extra = ""
                if key == "onset_s":
                    rolled = sum(1 for r in by[c].values() if r.get("onset_s") is not None)
                    extra = ", %d/%d" % (rolled, len(by[c]))
                cells.append("%s [%s, %s] (%d%s)" % (fmt(quantile(vals, 0.5)),
                                                    fmt(quantile(vals, 0.25)),
                                                    fmt(quantile(vals, 0.75)), len(vals), extra))
            out.append("| %s | %s |" % (label, " | ".join(cells)))
        out += ["", "Paired gain, learning - control:", "",
                "| metric | " + " | ".join(c for c in conds[1:]) + " |",
                "|---" * len(conds) + "|"]
        for key, label in METRICS:
            if all(value_of(r, key) is None for r in here):
                continue
            cells = []
            for c in conds[1:]:
                pairs = [(value_of(by[learning][s], key), value_of(by[c][s], key))
                         for s in seeds if s in by[c]]
                pairs = [(a, b) for a, b in pairs if a is not None and b is not None]
                if not pairs:
                    cells.append("–")
                    continue
                diffs = [a - b for a, b in pairs]
                lo, hi = bootstrap_mean(diffs, rng, args.boot)
                ahead = sum(1 for d in diffs if (d < 0 if key == "onset_s" else d > 0))
                cells.append("%s [%s, %s] %d/%d" % (fmt(sum(diffs) / len(diffs)), fmt(lo),
                                                    fmt(hi), ahead, len(diffs)))
            out.append("| %s | %s |" % (label, " | ".join(cells)))
        out.append("")
    with open(os.path.join(args.out, "table.md"), "w") as f:
        f.write("\n".join(out) + "\n")
    write_compact(args, rows)


def write_compact(args, rows):
    """compact.md: per metric one table, settings as rows, conditions as columns (median
    [IQR]), and the paired gain against each control with its interval."""
    rng = random.Random(args.boot_seed)
    settings = sorted({r["setting"] for r in rows}, key=lambda s: (-float(s.split("Hz")[0]), s))
    conds = sorted({r["condition"] for r in rows}, key=lambda c: (not c.endswith("learning"), c))
    learning = conds[0]
    by = {(r["setting"], r["condition"], r["seed"]): r for r in rows}
    out = []
    for key, label in METRICS:
        if all(value_of(r, key) is None for r in rows):
            continue
        out += ["### %s" % label, "",
                "| setting | seeds | " + " | ".join(conds) + " | " +
                " | ".join("gain vs %s" % c for c in conds[1:]) + " |",
                "|---" * (2 + 2 * len(conds) - 1) + "|"]
        for setting in settings:
            seeds = sorted(s for (st, c, s) in by if st == setting and c == learning)
            cells = []
            for c in conds:
                vals = [value_of(by[(setting, c, s)], key) for s in seeds
                        if (setting, c, s) in by and value_of(by[(setting, c, s)], key) is not None]
                cell = "%s [%s, %s]" % (fmt(quantile(vals, 0.5)), fmt(quantile(vals, 0.25)),
                                        fmt(quantile(vals, 0.75))) if vals else "–"
                if key == "onset_s" and vals:
                    rolled = sum(1 for s in seeds if (setting, c, s) in by and
                                 by[(setting, c, s)].get("onset_s") is not None)
                    n = sum(1 for s in seeds if (setting, c, s) in by)
                    cell += " %d/%d" % (rolled, n)
                cells.append(cell)
            for c in conds[1:]:
                diffs = []
                for s in seeds:
                    if (setting, c, s) not in by:
                        continue
                    a, b = value_of(by[(setting, learning, s)], key), value_of(by[(setting, c, s)], key)
                    if a is not None and b is not None:
                        diffs.append(a - b)
                if not diffs:
                    cells.append("–")
                    continue
                lo, hi = bootstrap_mean(diffs, rng, args.boot)
                ahead = sum(1 for d in diffs if (d < 0 if key == "onset_s" else d > 0))
                cells.append("%s [%s, %s] %d/%d" % (fmt(sum(diffs) / len(diffs)), fmt(lo), fmt(hi),
                                                    ahead, len(diffs)))
            out.append("| %s | %d | %s |" % (setting, len(seeds), " | ".join(cells)))
        out.append("")
    with open(os.path.join(args.out, "compact.md"), "w") as f:
        f.write("\n".join(out) + "\n")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--bin", default=os.path.join(REPO, "build", "bin", "direx"))
    p.add_argument("--out", required=True)
    p.add_argument("--seeds", default="1-30")
    p.add_argument("--rates", default="0.01", help="control periods, s (comma list)")
    p.add_argument("--noise", default="0.1", help="sensor-noise strengths (comma list)")
    p.add_argument("--conditions", default="learning,zero,fixed_identity,noise_only")
    p.add_argument("--duration", type=float, default=120)
    p.add_argument("--set", action="append", default=[], help="extra --set for every run")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--domain", type=int, default=60, help="DDS domain of the first job")
    p.add_argument("--boot", type=int, default=10000)
    p.add_argument("--boot-seed", type=int, default=12)
    p.add_argument("--keep", action="store_true")
    p.add_argument("--table-only", action="store_true")
    args = p.parse_args()
    args.jobs = max(1, min(args.jobs, 2))  # a 2-core machine shared with others
    os.makedirs(args.out, exist_ok=True)
    log = os.path.join(args.out, "runs.jsonl")
    rows = []
    if os.path.exists(log):
        with open(log) as f:
            rows = [json.loads(l) for l in f if l.strip()]
    have = {(r["setting"], r["condition"], r["seed"]) for r in rows}
    # Seed-major: a sweep cut short has the first seeds of every setting and condition.
    todo = []
    for seed in parse_seeds(args.seeds):
        for dt in [float(x) for x in args.rates.split(",")]:
            for noise in [float(x) for x in args.noise.split(",")]:
                setting = setting_name(dt, noise)
                for condition in args.conditions.split(","):
                    if (setting, condition, seed) not in have:
                        todo.append((setting, dt, noise, condition, seed))
    for slot in range(args.jobs):
        DOMAINS.put(args.domain + slot)
    if not args.table_only and todo:
        with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool, open(log, "a") as f:
            futures = [pool.submit(run_one, args, *t) for t in todo]
            for i, fut in enumerate(concurrent.futures.as_completed(futures)):
                try:
                    row = fut.result()
                except RuntimeError as e:
                    print("FAILED: %s" % e, file=sys.stderr, flush=True)
                    with open(os.path.join(args.out, "failures.txt"), "a") as bad:
                        bad.write(str(e) + "\n")
                    continue
                rows.append(row)
                f.write(json.dumps(row) + "\n")
                f.flush()
                print("%d/%d %s %s seed %d onset %s travel %s" % (
                    i + 1, len(todo), row["setting"], row["condition"], row["seed"],
                    row["onset_s"], row["travel_L_per_s"]), file=sys.stderr, flush=True)
    write_table(args, rows)
    print(os.path.join(args.out, "table.md"))


if __name__ == "__main__":
    main()
