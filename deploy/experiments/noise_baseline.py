#!/usr/bin/env python3
"""The undirected baseline of issue 13 (docs/RESULTS.md, "Undirected baseline (issue 13)").

For each seed: the homeokinetic settled run (primitives_series.py's, run folder
series-*-sN under OUT, run if missing); an AR(order) fitted to its recorded motor stream
(noise_fit.py); then the same spec, the same holds and the same trainer with the motors
driven by that AR process (controller.motor_output AR_NOISE; run colored-*-sN) and by
white noise of the same variance and means (run white-*-sN). The controller still learns
and holds on its sensors, but its output is not sent. Prints, paired by seed: settled
holds, primitives, distinct rolls, replays that reproduce, best replay speed, and the
exploration's mean speed; and how close the noise's spectrum came (the motor stream's
autocorrelation at 0.1, 0.5, 1 and 2 s in both runs).

  deploy/experiments/noise_baseline.py deploy/experiments/sphere_settled.pbtxt --seeds 11-20 \\
      --out /tmp/switchblend/runs [--order 300]
"""
import argparse
import glob
import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import noise_fit  # noqa: E402
from primitives_series import ROOT, run_seed, seed_row, seeds, spread  # noqa: E402

LAGS = (10, 50, 100, 200)  # steps of 10 ms


def existing(out, name, s):
    """A finished run folder (trainer_0.json written) of NAME for seed s, or None."""
    found = sorted(glob.glob(os.path.join(out, f"{name}-*-s{s}", "trainer_0.json")))
    return os.path.dirname(found[-1]) if found else None


def ensure(spec, s, out, name, sets, direx):
    run = run_seed(spec, s, out, name, sets, direx) if not existing(out, name, s) else None
    return run or existing(out, name, s)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("spec", help="experiment spec, e.g. deploy/experiments/sphere_settled.pbtxt")
    ap.add_argument("--seeds", default="11-20")
    ap.add_argument("--out", required=True, help="runs folder (shared with primitives_series.py)")
    ap.add_argument("--order", type=int, default=300, help="AR order of the coloured noise (default 300)")
    ap.add_argument("--explore-s", type=float, default=600.0,
                    help="exploration time whose mean speed is reported (trainer.train_at_s, 600)")
    ap.add_argument("--direx", default=os.path.join(ROOT, "build", "bin", "direx"))
    args = ap.parse_args()
    table = {"series": [], "colored": [], "white": []}
    for s in seeds(args.seeds):
        homeo = ensure(args.spec, s, args.out, "series", (), args.direx)
        if not homeo:
            print(f"seed {s}: no homeokinetic run", file=sys.stderr)
            continue
        fit = noise_fit.fit(os.path.join(homeo, "timeline_0.csv"), args.order, LAGS)
        runs = {"series": homeo}
        for name, white in (("colored", False), ("white", True)):
            runs[name] = ensure(args.spec, s, args.out, name, noise_fit.sets(fit, white), args.direx)
        line = [f"seed {s}: AR({args.order}) a1..a3 {['%.4f' % a for a in fit['ar'][:3]]} innovation "
                f"s.d. {fit['innovation_sd']:.4f}, clamp gain {noise_fit.clamp_gain(fit):.3f} "
                f"(motor s.d. {fit['sd']:.3f})"]
        for name, run in runs.items():
            row = seed_row(args.out, name, s, run if run and os.path.exists(
                os.path.join(run, "primitives.json")) else None)
            acf = {}
            if run and os.path.exists(os.path.join(run, "timeline_0.csv")):
                f = noise_fit.fit(os.path.join(run, "timeline_0.csv"), 1, LAGS)
                acf, row["motor_sd"] = f["acf"], f["sd"]
                row["explore_speed"] = noise_fit.mean_speed(os.path.join(run, "timeline_0.csv"),
                                                            args.explore_s)
            row["acf"] = acf
            table[name].append(row)
            line.append(f"  {name:8s} {row['holds_settled']}/{row['holds']} settled, {row['primitives']} "
                        f"primitives, {row['distinct_rolls']} distinct rolls, {row['reproduced']}/"
                        f"{row['replayed']} reproduce, best replay {row['best']}, exploration "
                        f"{row['explore_speed']} L/s, motor s.d. {row.get('motor_sd', float('nan')):.3f}, acf "
                        + "/".join(f"{acf[k]:.2f}" for k in LAGS if k in acf))
        print("\n".join(line))
    n = len(table["series"])
    print(f"\n{n} seeds ({args.seeds}), median [min..max]; homeokinesis | coloured (AR({args.order})) | white:")

    def col(key, fmt=spread):
        return " | ".join(fmt([r.get(key) for r in table[name]]) for name in table)

    print(f"  settled holds          {col('holds_settled')}")
    print(f"  primitives             {col('primitives')}")
    print(f"  distinct rolls         {col('distinct_rolls')}")
    print("  >= 3 distinct rolls    " + " | ".join(
        f"{sum(1 for r in table[name] if r['distinct_rolls'] >= 3)}/{len(table[name])}" for name in table))
    print("  replays reproduce      " + " | ".join(
        f"{sum(r['reproduced'] for r in table[name])} of {sum(r['replayed'] for r in table[name])}"
        for name in table))
    print(f"  best replay (L/s)      {col('best')}")
    print(f"  exploration (L/s)      {col('explore_speed')}")
    print(f"  motor s.d.             {col('motor_sd')}")
    for k in LAGS:
        print(f"  motor acf at {k * 0.01:.1f} s     " + " | ".join(
            spread([r["acf"].get(k) for r in table[name]]) for name in table))
    pairs = [(h, c) for h, c in zip(table["series"], table["colored"])]
    print("  seeds with more distinct rolls under homeokinesis than coloured noise: "
          f"{sum(1 for h, c in pairs if h['distinct_rolls'] > c['distinct_rolls'])}/{len(pairs)}, "
          f"equal {sum(1 for h, c in pairs if h['distinct_rolls'] == c['distinct_rolls'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
