#!/usr/bin/env python3
"""Attractor, not tape (issue 13; docs/RESULTS.md, docs/primitives.md "Attractor, not tape").

For each seed it runs the settled-behaviours experiment with the player's attractor tour
(player.attractor, idl/learner_config.proto TourPerturbation): every stored primitive is
played from rest in six arms on the same start, each for --play seconds,

  arm 0  closed loop            (the plain replay)
  arm 1  closed loop, pushed    (a SimControl PUSH at --push-at seconds)
  arm 2  tape                   (the hold's recorded motors, open loop, looped)
  arm 3  tape, pushed
  arm 4  replay tape            (arm 0's own commands, open loop: arm 0 again)
  arm 5  replay tape, pushed    (the same commands, blind to the push)

  direx run SPEC --in-process --quiet --runs-dir OUT --set seed=N --set name=NAME \\
      --set player.tour_play_s=PLAY --set player.attractor.push_at_s=AT \\
      --set player.attractor.push_velocity.x=VX ... --set player.attractor.tape=true

(skipped when the seed's run folder already has its recording and model). It reads the
tour episodes' sensors from the run's recording.mcap (episode 2 + arm K + k, checked
against the player's log), describes them in sliding windows of --window seconds (the
replay test's descriptor, monitor/descriptors.h: rolling axis = mean direction of the
body-frame ω, speed = mean planar speed / L; a window reproduces the target when its
speed is within 15 % and its axis within 20°), and measures per primitive and arm

  recovery time  the first window start t >= push (a window wholly after the push) from
                 which every window starting in [t, t + --hold] reproduces the target,
                 minus the push time: from then on the descriptor is back. Recovered
                 when <= --bar (5 s). The unpushed arms are measured the same way from
                 the same time: the control (does the descriptor hold at all over the
                 same window?).

The target is the primitive's stored behaviour (trainer_0.json); the same is reported
against the arm's own roll before the push (its descriptor over [settle, push]), which asks
whether the loop returns to where it was, whatever that is. A seed meets the bar when every
one of its primitives recovers. Prints one line per primitive, per seed, and medians
[min..max] over seeds; --json writes everything. Only Debian's python3 (no numpy); the
MCAP reader is the minimum for direx's uncompressed recordings.

  deploy/experiments/perturb_series.py deploy/experiments/sphere_settled.pbtxt \\
      --seeds 1-3 --out /tmp/attractor/tune
"""
import argparse
import glob
import json
import math
import os
import re
import statistics
import struct
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from primitives_series import ROOT, seeds, spread  # noqa: E402

ARMS = ["closed", "closed_pushed", "tape", "tape_pushed", "replay_tape", "replay_tape_pushed"]
SPEED_TOL, AXIS_TOL_DEG = 0.15, 20.0  # the replay test's (monitor/descriptors.h Reproduces)


# ---- MCAP and protobuf, the minimum


def mcap_records(data, start=8, end=None):
    """(opcode, content) of the records in data[start:end], chunks opened."""
    end = len(data) if end is None else end
    i = start
    while i + 9 <= end:
        op = data[i]
        (n,) = struct.unpack_from("<Q", data, i + 1)
        body = i + 9
        if op == 0x06:  # Chunk: start, end, uncompressed size, crc, compression, records
            j = body + 8 + 8 + 8 + 4
            (clen,) = struct.unpack_from("<I", data, j)
            compression = data[j + 4:j + 4 + clen].decode()
            j += 4 + clen
            (rlen,) = struct.unpack_from("<Q", data, j)
            if compression:
                raise SystemExit(f"chunk compression {compression!r} is not supported")
            yield from mcap_records(data, j + 8, j + 8 + rlen)
        else:
            yield op, data[body:body + n]
        if op == 0x02:  # Footer
            return
        i = body + n


def varint(b, i):
    v = shift = 0
    while True:
        c = b[i]
        i += 1
        v |= (c & 0x7F) << shift
        if c < 0x80:
            return v, i
        shift += 7


def fields(b):
    """(field number, wire type, value) of a protobuf message."""
    i, n = 0, len(b)
    while i < n:
        key, i = varint(b, i)
        f, wt = key >> 3, key & 7
        if wt == 0:
            v, i = varint(b, i)
        elif wt == 1:
            v = b[i:i + 8]
            i += 8
        elif wt == 2:
            ln, i = varint(b, i)
            v = b[i:i + ln]
            i += ln
        elif wt == 5:
            v = b[i:i + 4]
            i += 4
        else:
            raise ValueError(f"wire type {wt}")
        yield f, wt, v


def vec3(b):
    out = [0.0, 0.0, 0.0]
    for f, wt, v in fields(b):
        if wt == 1 and 1 <= f <= 3:
            out[f - 1] = struct.unpack("<d", v)[0]
    return out


def sensor_sample(b):
    """robot_id, episode, tick, values, planar velocity of a SensorSample (idl/sensor.proto)."""
    robot = episode = tick = 0
    values, vel = [], [0.0, 0.0, 0.0]
    for f, wt, v in fields(b):
        if f == 1:
            robot = v
        elif f == 2:
            tick = v
        elif f == 6:
            episode = v
        elif f == 4:
            values = list(struct.unpack(f"<{len(v) // 8}d", v)) if wt == 2 else values + [struct.unpack("<d", v)[0]]
        elif f == 5:
            for g, _, w in fields(v):
                if g == 2:
                    vel = vec3(w)
    return robot, episode, tick, values, vel


def tour_samples(recording, robot=0, first_episode=2):
    """{episode: [(tick, omega_body[3], planar speed m/s)]} of the tour episodes."""
    with open(recording, "rb") as f:
        data = f.read()
    sensors_channel = None
    out = {}
    for op, content in mcap_records(data):
        if op == 0x04:  # Channel: id, schema id, topic
            cid, _ = struct.unpack_from("<HH", content, 0)
            (tl,) = struct.unpack_from("<I", content, 4)
            if content[8:8 + tl].decode() == "sensors":
                sensors_channel = cid
        elif op == 0x05:
            (cid,) = struct.unpack_from("<H", content, 0)
            if cid != sensors_channel:
                continue
            r, e, t, x, v = sensor_sample(content[2 + 4 + 8 + 8:])
            if r != robot or e < first_episode or len(x) < 6:
                continue
            out.setdefault(e, []).append((t, x[3:6], math.hypot(v[0], v[1])))
    for e in out:
        out[e].sort(key=lambda s: s[0])
    return out


# ---- descriptors (monitor/descriptors.cc DescribeSphere, without the motor frequency)


def describe(samples, body_length):
    if not samples:
        return None
    mean = [0.0, 0.0, 0.0]
    speed = 0.0
    for _, w, s in samples:
        n = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
        if n > 1e-9:
            for i in range(3):
                mean[i] += w[i] / n
        speed += s
    c = len(samples)
    mean = [m / c for m in mean]
    coherence = math.sqrt(sum(m * m for m in mean))
    axis = [m / coherence for m in mean] if coherence > 1e-9 else [0.0, 0.0, 0.0]
    return {"axis": axis, "coherence": coherence, "speed": speed / c / body_length}


def axis_angle(a, b):
    if a["coherence"] <= 1e-9 or b["coherence"] <= 1e-9:
        return 180.0
    dot = max(-1.0, min(1.0, sum(x * y for x, y in zip(a["axis"], b["axis"]))))
    return math.degrees(math.acos(dot))


def reproduces(d, target):
    if d is None or target is None or target["speed"] <= 0:
        return False
    return abs(d["speed"] - target["speed"]) <= SPEED_TOL * target["speed"] and \
        axis_angle(d, target) <= AXIS_TOL_DEG


def window_matches(samples, dt, window, step, target, body_length):
    """[(window start time, matches)] of sliding windows of `window` s every `step` s."""
    n, w, st = len(samples), int(round(window / dt)), max(1, int(round(step / dt)))
    return [(begin * dt, reproduces(describe(samples[begin:begin + w], body_length), target))
            for begin in range(0, n - w + 1, st)]


def recovery_time(matches, push_s, hold):
    """The first window start t >= push_s from which every window starting in [t, t + hold]
    reproduces, minus push_s; None if never (or too late in the episode to show it holds)."""
    last = matches[-1][0] if matches else 0
    for i, (t, ok) in enumerate(matches):
        if t < push_s - 1e-9 or not ok:
            continue
        if t + hold > last + 1e-9:
            return None
        if all(m for tt, m in matches[i:] if tt <= t + hold + 1e-9):
            return t - push_s
    return None


# ---- one seed


def spec_value(spec_text, name, default):
    m = re.search(r"\b" + name + r"\s*:\s*([-0-9.eE+]+)", spec_text)
    return float(m.group(1)) if m else default


def tour_arms_from_log(run):
    """{episode: (primitive, arm)} from the player's 'tour plays primitive' lines."""
    arms = {}
    names = {"closed loop": "closed", "closed loop, pushed": "closed_pushed", "tape": "tape",
             "tape, pushed": "tape_pushed", "replay tape": "replay_tape",
             "replay tape, pushed": "replay_tape_pushed"}
    for log in glob.glob(os.path.join(run, "logs", "*.log")):
        with open(log, errors="replace") as f:
            for line in f:
                m = re.search(r"tour plays primitive (\d+) in episode (\d+)(?: \(arm ([a-z, ]+)\))?", line)
                if m:
                    arms[int(m.group(2))] = (int(m.group(1)), names.get(m.group(3) or "closed loop"))
    return arms


def analyse(run, args):
    with open(os.path.join(run, "spec.pbtxt")) as f:
        spec_text = f.read()
    dt = spec_value(spec_text, "control_dt", 0.01)
    body_length = spec_value(spec_text, "diameter", 1.0)
    with open(os.path.join(run, "trainer_0.json")) as f:
        trainer = json.load(f)
    targets = [{"axis": p["axis"], "coherence": p["coherence"], "speed": p["speed"]}
               for p in trainer["primitives"]]
    arms = tour_arms_from_log(run)
    episodes = tour_samples(os.path.join(run, "recording.mcap"))
    K = len(targets)
    rows = []
    for k in range(K):
        row = {"primitive": k, "target": targets[k]}
        for a, arm in enumerate(ARMS):
            e = 2 + a * K + k
            if arms.get(e) != (k, arm):
                row[arm] = {"missing": f"episode {e} is {arms.get(e)} in the player's log"}
                continue
            samples = episodes.get(e, [])
            need = int(round(args.play / dt))
            if len(samples) < need:
                row[arm] = {"missing": f"episode {e} has {len(samples)} samples, want {need}"}
                continue
            pre = [s for s in samples if args.settle <= s[0] * dt < args.push_at]
            own = describe(pre, body_length)
            res = {"episode": e, "before_push": own,
                   "reproduces_before_push": reproduces(own, targets[k])}
            # Knocked off: the window that starts at the push does not reproduce the roll
            # the arm had before it.
            w = int(round(args.window / dt))
            at = int(round(args.push_at / dt))
            res["knocked_off"] = not reproduces(describe(samples[at:at + w], body_length), own)
            for name, target in (("target", targets[k]), ("own", own)):
                m = window_matches(samples, dt, args.window, args.step, target, body_length)
                r = recovery_time(m, args.push_at, args.hold)
                after = [ok for t, ok in m if t >= args.push_at - 1e-9]
                res[name] = {"recovery_s": r, "recovered": r is not None and r <= args.bar,
                             "windows_after_push_matching": sum(after) / len(after) if after else None,
                             "window_starts_s": [t for t, _ in m], "matches": [ok for _, ok in m]}
            row[arm] = res
        rows.append(row)
    return rows


def run_seed(s, args):
    pattern = os.path.join(args.out, f"{args.name}-*-s{s}")
    done = [d for d in sorted(glob.glob(pattern))
            if os.path.exists(os.path.join(d, "recording.mcap")) and os.path.exists(os.path.join(d, "trainer_0.json"))]
    if not done:
        sets = [f"seed={s}", f"name={args.name}", f"duration_s={args.duration}",
                f"player.tour_play_s={args.play}", f"player.attractor.push_at_s={args.push_at}",
                "player.attractor.tape=true"]
        for axis, v in zip("xyz", args.push_v):
            if v:
                sets.append(f"player.attractor.push_velocity.{axis}={v}")
        for axis, v in zip("xyz", args.push_w):
            if v:
                sets.append(f"player.attractor.push_angular_velocity.{axis}={v}")
        cmd = [args.direx, "run", args.spec, "--in-process", "--quiet", "--runs-dir", args.out]
        for extra in sets + args.set:
            cmd += ["--set", extra]
        print(" ".join(cmd), file=sys.stderr, flush=True)
        rc = subprocess.run(cmd, stdout=subprocess.DEVNULL).returncode
        if rc != 0:
            print(f"seed {s}: direx run exited {rc}", file=sys.stderr)
        done = [d for d in sorted(glob.glob(pattern))
                if os.path.exists(os.path.join(d, "recording.mcap")) and os.path.exists(os.path.join(d, "trainer_0.json"))]
    if not done:
        return None
    return {"seed": s, "run": done[-1], "primitives": analyse(done[-1], args)}


def fmt(r):
    return "-" if r is None else f"{r:.1f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("spec", help="e.g. deploy/experiments/sphere_settled.pbtxt")
    ap.add_argument("--seeds", default="11-20")
    ap.add_argument("--out", required=True, help="runs folder")
    ap.add_argument("--name", default="perturb")
    ap.add_argument("--play", type=float, default=30.0, help="seconds per tour arm (30)")
    ap.add_argument("--push-at", type=float, default=15.0, help="push time into the episode, s (15)")
    ap.add_argument("--push-v", type=float, nargs=3, default=[1.5, 0.0, 0.0], metavar=("X", "Y", "Z"),
                    help="push velocity change, world frame, m/s (1.5 0 0)")
    ap.add_argument("--push-w", type=float, nargs=3, default=[0.0, 0.0, 6.0], metavar=("X", "Y", "Z"),
                    help="push angular velocity change, world frame, rad/s (0 0 6)")
    ap.add_argument("--duration", type=float, default=2100.0,
                    help="run duration_s: 600 s exploration + 6 arms x K primitives x play, "
                         "and a little (2100: K <= 8 at 30 s)")
    ap.add_argument("--settle", type=float, default=10.0, help="the replay test's settling time, s (10)")
    ap.add_argument("--window", type=float, default=3.0,
                    help="descriptor window, s (3: chosen on the plain replays of tuning seeds 1-5)")
    ap.add_argument("--step", type=float, default=0.5, help="window step, s (0.5)")
    ap.add_argument("--hold", type=float, default=5.0, help="a recovery must hold this long, s (5)")
    ap.add_argument("--bar", type=float, default=5.0, help="recovered within, s (5)")
    ap.add_argument("--set", action="append", default=[], help="extra --set PATH=VALUE for every run")
    ap.add_argument("--json", help="write every measurement here")
    ap.add_argument("--plot", help="PNG: share of replays whose window reproduces the stored "
                                   "behaviour against time, per arm (gnuplot; FILE.dat and FILE.gp beside it)")
    ap.add_argument("--direx", default=os.path.join(ROOT, "build", "bin", "direx"))
    args = ap.parse_args()
    results = []
    for s in seeds(args.seeds):
        res = run_seed(s, args)
        if res is None:
            print(f"seed {s}: no run")
            continue
        results.append(res)
        for p in res["primitives"]:
            cells = []
            for arm in ARMS:
                a = p[arm]
                if "missing" in a:
                    cells.append(f"{arm}: missing")
                    continue
                cells.append(f"{arm}: {'ok' if a['reproduces_before_push'] else 'off'} before, "
                             f"recovery {fmt(a['target']['recovery_s'])} s (own {fmt(a['own']['recovery_s'])})")
            print(f"seed {s} primitive {p['primitive']}: " + "; ".join(cells), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"args": vars(args), "seeds": results}, f, indent=1)
    summarize(results, args)
    if args.plot:
        plot(results, args)
    return 0


def plot(results, args):
    """Per arm and window start: the share of (seed, primitive) replays that reproduce."""
    base = os.path.splitext(args.plot)[0]
    shown = ["closed", "closed_pushed", "replay_tape_pushed", "tape_pushed"]
    titles = {"closed": "closed loop, no push (control)", "closed_pushed": "closed loop, pushed",
              "replay_tape_pushed": "replay tape, pushed", "tape_pushed": "hold tape, pushed"}
    series = {}
    for arm in shown:
        rows = [p[arm]["target"] for res in results for p in res["primitives"] if "missing" not in p[arm]]
        if not rows:
            continue
        starts = rows[0]["window_starts_s"]
        n = min(len(r["matches"]) for r in rows)
        series[arm] = [(starts[i] + args.window / 2, sum(r["matches"][i] for r in rows) / len(rows), len(rows))
                       for i in range(n)]
    with open(base + ".dat", "w") as f:
        for arm in shown:
            if arm not in series:
                continue
            f.write(f"# {arm}: window centre (s), share reproducing, replays\n")
            for t, share, count in series[arm]:
                f.write(f"{t:.2f} {share:.4f} {count}\n")
            f.write("\n\n")
    plots = [f"'{base}.dat' index {i} with lines lw 2 title '{titles[arm]} (n = {series[arm][0][2]})'"
             for i, arm in enumerate(a for a in shown if a in series)]
    with open(base + ".gp", "w") as f:
        f.write(f"""set terminal pngcairo size 900,480
set output '{args.plot}'
set xlabel 'time in the episode (s), centre of a {args.window:g}-s window'
set ylabel 'share reproducing the stored behaviour'
set yrange [0:1]
set key outside bottom center horizontal maxrows 2
set arrow from {args.push_at},0 to {args.push_at},1 nohead dt 2
set label 'push' at {args.push_at + 0.3},0.95
set title 'Attractor, not tape: seeds {args.seeds}, push {args.push_v} m/s + {args.push_w} rad/s'
plot {', '.join(plots)}
""")
    subprocess.run(["gnuplot", base + ".gp"], check=False)


def summarize(results, args):
    n = len(results)
    print(f"\n{n} seeds ({args.seeds}); push {args.push_v} m/s, {args.push_w} rad/s at {args.push_at} s of "
          f"{args.play} s; windows {args.window} s, recovered within {args.bar} s holding {args.hold} s")
    for target in ("target", "own"):
        print(f"\nagainst {'the stored behaviour' if target == 'target' else 'its own roll before the push'}:")
        for arm in ARMS:
            per_seed_share, per_seed_all, times = [], 0, []
            total = ok = 0
            for res in results:
                vals = [p[arm] for p in res["primitives"] if "missing" not in p[arm]]
                if not vals:
                    continue
                rec = [v[target]["recovered"] for v in vals]
                total += len(rec)
                ok += sum(rec)
                per_seed_share.append(sum(rec) / len(rec))
                per_seed_all += all(rec)
                times += [v[target]["recovery_s"] for v in vals if v[target]["recovery_s"] is not None]
            print(f"  {arm:14s} recovered {ok} of {total}; seeds where all do {per_seed_all}/{n}; "
                  f"share per seed {spread(per_seed_share)}; recovery time {spread(times)} s")
    print("\nwhere the unpushed closed loop holds the descriptor over the same window (the control "
          "recovers at once), the pushed arms of the same primitive:")
    for target in ("target", "own"):
        print(f"  against {'the stored behaviour' if target == 'target' else 'its own roll'}:")
        for arm in ("closed_pushed", "replay_tape_pushed", "tape_pushed"):
            ok = tot = seeds_with = seeds_all = seeds_any = 0
            times = []
            for res in results:
                held = [p[arm] for p in res["primitives"] if "missing" not in p[arm]
                        and "missing" not in p["closed"] and p["closed"][target]["recovered"]]
                if not held:
                    continue
                rec = [a[target]["recovered"] for a in held]
                ok, tot = ok + sum(rec), tot + len(rec)
                seeds_with, seeds_all, seeds_any = seeds_with + 1, seeds_all + all(rec), seeds_any + any(rec)
                times += [a[target]["recovery_s"] for a in held if a[target]["recovery_s"] is not None]
            print(f"    {arm:18s} {ok} of {tot} recover; of the {seeds_with} seeds with such a replay, all "
                  f"recover in {seeds_all}, one at least in {seeds_any}; recovery time {spread(times)} s")
    print("\npaired by seed and primitive, pushed (closed loop vs replay tape, the same commands up to "
          "the push):")
    for target in ("target", "own"):
        pairs = [(p["closed_pushed"], p["replay_tape_pushed"]) for res in results for p in res["primitives"]
                 if "missing" not in p["closed_pushed"] and "missing" not in p["replay_tape_pushed"]]
        held = [(c, t) for c, t in pairs if c["reproduces_before_push" if target == "target" else "episode"]]
        both = sum(1 for c, t in held if c[target]["recovered"] and t[target]["recovered"])
        only_c = sum(1 for c, t in held if c[target]["recovered"] and not t[target]["recovered"])
        only_t = sum(1 for c, t in held if t[target]["recovered"] and not c[target]["recovered"])
        print(f"  {'stored behaviour, where it held before the push' if target == 'target' else 'own roll'}: "
              f"{len(held)} pairs; both recover {both}, only the closed loop {only_c}, only the tape {only_t}")
    before = [p["closed_pushed"]["reproduces_before_push"] for res in results for p in res["primitives"]
              if "missing" not in p["closed_pushed"]]
    print(f"  closed loop reproduced the stored behaviour before the push in {sum(before)} of {len(before)}")
    print("\nknocked off by the push (the window from the push is not the roll before it):")
    for arm in ARMS:
        vals = [p[arm] for res in results for p in res["primitives"] if "missing" not in p[arm]]
        print(f"  {arm:14s} {sum(v['knocked_off'] for v in vals)} of {len(vals)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
