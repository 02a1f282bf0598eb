#!/usr/bin/env python3
"""Switch and blend tests of issue 13 over seeds (docs/RESULTS.md, "Switch and blend (issue 13)").

For each seed it takes the settled run that primitives_series.py makes (the same run folder
NAME-*-sN under OUT, run if missing) and, when the trainer stored at least two primitives,
runs build/bin/switch_blend on it (deploy/experiments/switch_blend.cc: switches
a -> b at a tick, blends from rest) and judges:

  switch  reached when the 1-s window descriptor matches b's by the replay test (speed
          within 15 %, axis within 20 deg) and keeps matching for 3 s; the bar is
          reach time <= morph_s + 1 s. Against b's behaviour (the trainer's descriptor,
          the issue's bar) and against b's own replay from rest (what b's loop does);
          "reachable" pairs are those whose b replays as its behaviour at all.
  blend   mu in {0, .25, .5, .75, 1}, each from rest, described after 10 s. With D0, D1
          the descriptors at mu = 0 and 1 (the blend's own ends):
            theta(mu) = signed angle of the axis along the great circle from D0's axis
                        towards D1's (deg), so theta(0) = 0, theta(1) = angle(D0, D1);
            axis monotonic: theta(mu_(i+1)) >= theta(mu_i) - 10 deg for every step;
            speed monotonic: in the sense of s(1) - s(0), every step back is at most
                        7.5 % of the larger of the two speeds;
          (10 deg and 7.5 % are half the replay test's tolerances.) An end-to-end change
          below 20 deg (axis) or 15 % (speed) is no change and is not tested; a pair with
          neither change is "flat". A pair is monotonic when every changing part is.
          The seed's pair is the one whose ends are furthest apart in axis (theta(1));
          the seed passes when that pair is monotonic. Reported beside it: every pair,
          and whether the intermediate axes stay within 20 deg of the great circle.
These definitions were fixed before the held-out seeds 11-20 were run (tuning: seeds 1-10).

  deploy/experiments/switch_blend.py deploy/experiments/sphere_settled.pbtxt --seeds 11-20 \\
      --out /tmp/switchblend/runs [--morph-s 1] [--plot docs/results/switch_blend_mu.png]
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from primitives_series import ROOT, run_seed, seeds, spread  # noqa: E402

MUS = [0.0, 0.25, 0.5, 0.75, 1.0]
AXIS_SLACK, SPEED_SLACK = 10.0, 0.075
AXIS_CHANGE, SPEED_CHANGE = 20.0, 0.15


def unit(v):
    n = math.sqrt(sum(c * c for c in v))
    return [c / n for c in v] if n > 1e-12 else [0.0, 0.0, 0.0]


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def angle(a, b):
    return math.degrees(math.acos(max(-1.0, min(1.0, dot(unit(a), unit(b))))))


def blend_judgement(points):
    """theta(mu), speeds, and the monotonicity verdict of one blend pair."""
    axes = [unit([c or 0.0 for c in p["descriptor"]["axis"]]) for p in points]
    speeds = [p["descriptor"]["speed"] or 0.0 for p in points]
    a0, a1 = axes[0], axes[-1]
    perp = [y - dot(a1, a0) * x for x, y in zip(a0, a1)]
    perp = unit(perp)
    normal = [a0[1] * perp[2] - a0[2] * perp[1], a0[2] * perp[0] - a0[0] * perp[2],
              a0[0] * perp[1] - a0[1] * perp[0]]
    theta = [math.degrees(math.atan2(dot(a, perp), dot(a, a0))) for a in axes]
    off_arc = [abs(math.degrees(math.asin(max(-1.0, min(1.0, dot(a, normal)))))) for a in axes]
    axis_change = theta[-1] >= AXIS_CHANGE
    axis_mono = all(theta[i + 1] >= theta[i] - AXIS_SLACK for i in range(len(theta) - 1))
    s0, s1 = speeds[0], speeds[-1]
    speed_change = abs(s1 - s0) >= SPEED_CHANGE * max(s0, s1, 1e-9)
    sgn = 1.0 if s1 >= s0 else -1.0
    speed_mono = all(sgn * (speeds[i + 1] - speeds[i]) >= -SPEED_SLACK * max(speeds[i], speeds[i + 1])
                     for i in range(len(speeds) - 1))
    flat = not axis_change and not speed_change
    mono = (not flat) and (axis_mono or not axis_change) and (speed_mono or not speed_change)
    # How graded the change is: the largest single step's share of the end-to-end change
    # (1/4 for an even ramp, about 1 for a jump at one mu). Reported, not part of the verdict.
    axis_step = max(abs(theta[i + 1] - theta[i]) for i in range(len(theta) - 1)) / theta[-1] \
        if theta[-1] > 1e-9 else None
    speed_step = max(abs(speeds[i + 1] - speeds[i]) for i in range(len(speeds) - 1)) / abs(s1 - s0) \
        if abs(s1 - s0) > 1e-9 else None
    return {"axis_step": axis_step, "speed_step": speed_step, "theta": theta, "speeds": speeds, "coherence": [p["descriptor"]["coherence"] for p in points],
            "off_arc": off_arc, "axis_change": axis_change, "axis_mono": axis_mono,
            "speed_change": speed_change, "speed_mono": speed_mono, "flat": flat, "monotonic": mono,
            "on_arc": max(off_arc[1:-1]) <= 20.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("spec", help="experiment spec, e.g. deploy/experiments/sphere_settled.pbtxt")
    ap.add_argument("--seeds", default="11-20")
    ap.add_argument("--out", required=True, help="runs folder (shared with primitives_series.py)")
    ap.add_argument("--name", default="series", help="run name prefix (default series)")
    ap.add_argument("--morph-s", type=float, default=1.0, help="morphing time of a switch (default 1 s)")
    ap.add_argument("--plot", help="PNG: blend mu against theta and speed, the seeds' pairs (gnuplot)")
    ap.add_argument("--direx", default=os.path.join(ROOT, "build", "bin", "direx"))
    args = ap.parse_args()
    tool = os.path.join(os.path.dirname(args.direx), "switch_blend")
    bar = args.morph_s + 1.0
    rows = []
    plot_rows = []
    for s in seeds(args.seeds):
        run = run_seed(args.spec, s, args.out, args.name, (), args.direx)
        if not run:
            print(f"seed {s}: no run")
            continue
        with open(os.path.join(run, "primitives.json")) as f:
            tour = json.load(f).get("0", {})
        k = len(tour.get("primitives", []))
        if k < 2:
            print(f"seed {s}: {k} primitive(s), no switch or blend to test")
            rows.append({"seed": s, "k": k})
            continue
        out = os.path.join(run, f"switch_blend_m{args.morph_s:g}.json")
        if os.path.exists(out):
            with open(out) as f:
                if "reach_from_rest_s" not in f.read():
                    os.remove(out)  # made by an older switch_blend
        if not os.path.exists(out):
            done = subprocess.run([tool, run, "--morph-s", str(args.morph_s), "--out", out])
            if done.returncode != 0:
                print(f"seed {s}: switch_blend exited {done.returncode}", file=sys.stderr)
                continue
        with open(out) as f:
            sb = json.load(f)
        # The harness replays against the tour's (the same episodes, so the same numbers).
        agree = []
        for hp, tp in zip(sb["replays"], tour["primitives"]):
            if "replay" in tp:
                agree.append(angle(hp["replay"]["axis"], tp["replay"]["axis"]))
        reproducible = {p["index"] for p in sb["replays"] if p["reproduces"]}
        sw = sb["switches"]
        reach_b = [x["reach_behaviour_s"] for x in sw]
        reach_r = [x["reach_replay_s"] for x in sw]
        within_b = sum(1 for r in reach_b if r is not None and r <= bar + 1e-9)
        within_r = sum(1 for r in reach_r if r is not None and r <= bar + 1e-9)
        reach_sw = [x for x in sw if x["to"] in reproducible]
        within_reach = sum(1 for x in reach_sw
                           if x["reach_behaviour_s"] is not None and x["reach_behaviour_s"] <= bar + 1e-9)
        ever_reach = sum(1 for x in reach_sw if x["reach_behaviour_s"] is not None)
        rest = [p["reach_from_rest_s"] for p in sb["replays"] if p["index"] in reproducible]
        blends = []
        for b in sb["blends"]:
            j = blend_judgement(b["points"])
            j.update({"a": b["a"], "b": b["b"]})
            blends.append(j)
        chosen = max(blends, key=lambda j: j["theta"][-1])
        row = {
            "seed": s, "k": k, "harness_vs_tour_deg": max(agree) if agree else None,
            "switches": len(sw), "within_b": within_b, "within_r": within_r,
            "reachable": len(reach_sw), "within_reachable": within_reach, "ever_reachable": ever_reach,
            "reach_b_median": statistics.median([r for r in reach_b if r is not None])
            if any(r is not None for r in reach_b) else None,
            "reach_r_median": statistics.median([r for r in reach_r if r is not None])
            if any(r is not None for r in reach_r) else None,
            "rest_median": statistics.median([r for r in rest if r is not None])
            if any(r is not None for r in rest) else None,
            "blend_pairs": len(blends),
            "mono_pairs": sum(1 for j in blends if j["monotonic"]),
            "flat_pairs": sum(1 for j in blends if j["flat"]),
            "chosen": chosen,
            "blends": blends,
        }
        rows.append(row)
        plot_rows.append((s, chosen))
        print(f"seed {s}: {k} primitives ({len(reproducible)} replay as themselves); harness vs tour replay "
              f"axis <= {row['harness_vs_tour_deg']:.1f} deg; switches reaching b's behaviour within "
              f"{bar:g} s: {within_b}/{len(sw)} (into reproducible b: {within_reach}/{len(reach_sw)}, "
              f"median {row['reach_b_median']} s; from rest {row['rest_median']} s; "
              f"ever {ever_reach}/{len(reach_sw)}), b's replay within {bar:g} s: {within_r}/{len(sw)}; "
              f"blends monotonic {row['mono_pairs']}/{len(blends)} (flat {row['flat_pairs']}); "
              f"pair {chosen['a']}-{chosen['b']}: theta "
              + "/".join(f"{t:.0f}" for t in chosen["theta"]) + " deg, speed "
              + "/".join(f"{v:.2f}" for v in chosen["speeds"]) + " L/s, coherence "
              + "/".join(f"{c:.2f}" for c in chosen["coherence"])
              + f" -> {'monotonic' if chosen['monotonic'] else ('flat' if chosen['flat'] else 'not monotonic')}"
              + (f", largest axis step {chosen['axis_step']:.2f} of the change" if chosen["axis_step"] else "")
              + ("" if chosen["on_arc"] else " (off the arc)"))
    tested = [r for r in rows if "switches" in r]
    n = len(rows)
    print(f"\n{n} seeds ({args.seeds}); {len(tested)} with >= 2 primitives; morph {args.morph_s:g} s, "
          f"bar {bar:g} s; median [min..max]:")
    if not tested:
        return 0
    print(f"  switches reaching b's behaviour within the bar   {sum(r['within_b'] for r in tested)} of "
          f"{sum(r['switches'] for r in tested)}")
    print(f"  ... into a b that replays as itself              {sum(r['within_reachable'] for r in tested)} of "
          f"{sum(r['reachable'] for r in tested)} (ever: {sum(r['ever_reachable'] for r in tested)})")
    print(f"  switches reaching b's replay within the bar      {sum(r['within_r'] for r in tested)} of "
          f"{sum(r['switches'] for r in tested)}")
    print(f"  reach time to b's behaviour (s, median per seed) {spread([r['reach_b_median'] for r in tested])}")
    print(f"  reach time to b's replay (s, median per seed)    {spread([r['reach_r_median'] for r in tested])}")
    print(f"  control: reproducible b from rest, same rule (s) {spread([r['rest_median'] for r in tested])}")
    print(f"  seeds whose every switch into a reproducible b meets the bar: "
          f"{sum(1 for r in tested if r['reachable'] and r['within_reachable'] == r['reachable'])}/{len(tested)}"
          f" (seeds with such a switch: {sum(1 for r in tested if r['reachable'])})")
    print(f"  blend pairs monotonic                            {sum(r['mono_pairs'] for r in tested)} of "
          f"{sum(r['blend_pairs'] for r in tested)} (flat {sum(r['flat_pairs'] for r in tested)})")
    print(f"  seeds whose pair is monotonic                    "
          f"{sum(1 for r in tested if r['chosen']['monotonic'])}/{len(tested)} (bar: >= 8 of 10 seeds); "
          f"on the arc too: {sum(1 for r in tested if r['chosen']['monotonic'] and r['chosen']['on_arc'])}")
    print(f"  the pair's end-to-end axis angle (deg)           {spread([r['chosen']['theta'][-1] for r in tested])}")
    print(f"  the pair's largest axis step / its change        {spread([r['chosen']['axis_step'] for r in tested])}"
          " (0.25: an even ramp, 1: one jump)")
    print(f"  the pair's largest speed step / its change       {spread([r['chosen']['speed_step'] for r in tested])}")
    print("  every pair: axis monotonic where it changes      "
          f"{sum(1 for r in tested for j in r['blends'] if j['axis_change'] and j['axis_mono'])} of "
          f"{sum(1 for r in tested for j in r['blends'] if j['axis_change'])}; speed "
          f"{sum(1 for r in tested for j in r['blends'] if j['speed_change'] and j['speed_mono'])} of "
          f"{sum(1 for r in tested for j in r['blends'] if j['speed_change'])}")
    print(f"  harness vs tour replay axis (deg, max per seed)  {spread([r['harness_vs_tour_deg'] for r in tested])}")
    if args.plot and plot_rows:
        dat = args.plot + ".dat"
        with open(dat, "w") as f:
            for s, c in plot_rows:
                f.write(f"# seed {s} pair {c['a']}-{c['b']}\n")
                for mu, t, v in zip(MUS, c["theta"], c["speeds"]):
                    f.write(f"{mu} {t:.3f} {v:.4f} {t / c['theta'][-1] if c['theta'][-1] > 1e-6 else 0:.4f}\n")
                f.write("\n\n")
        blocks = len(plot_rows)
        names = " ".join(str(s) for s, _ in plot_rows)
        script = (
            f"names = '{names}'\n"
            f"set terminal pngcairo size 1100,420 font ',10'\nset output '{args.plot}'\n"
            "set multiplot layout 1,2\nset xlabel 'blend weight mu (0 = A, 1 = B)'\n"
            "set key outside right top title 'seed'\n"
            "set xtics 0,0.25,1\nset grid\n"
            "set ylabel 'axis progress theta(mu) / theta(1)'\nset title 'rolling axis along A -> B'\n"
            f"plot for [i=0:{blocks - 1}] '{dat}' index i using 1:4 with linespoints title word(names, i + 1)\n"
            "set ylabel 'speed (L/s)'\nset title 'speed'\n"
            f"plot for [i=0:{blocks - 1}] '{dat}' index i using 1:3 with linespoints title word(names, i + 1)\n"
            "unset multiplot\n")
        subprocess.run(["gnuplot"], input=script.encode(), check=False)
        os.remove(dat)
        print(f"  plot: {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
