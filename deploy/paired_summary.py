#!/usr/bin/env python3
"""Prints a run's behaviour beside its controls of the same seed, and writes it
to RUN_DIR/paired_summary.md. Usage: paired_summary.py RUN_DIR CONTROL_DIR...

Every claim stands beside its controls: a number homeokinesis shares with the
zero controller or a fixed C is not a result of learning."""
import json
import os
import sys

FIELDS = [
    ("onset_s", "onset (s)"),
    ("travel_L_per_s", "travel (body lengths/s)"),
    ("sway_rms_L_per_s", "sway RMS (L/s)"),
    ("moving_fraction", "moving fraction"),
    ("axis_switches", "rolling-axis switches"),
    ("modes_visited", "rolling modes visited"),
]


def robot0(run_dir):
    with open(os.path.join(run_dir, "run_summary.json")) as f:
        summary = json.load(f)
    robot = summary["robots"][0]
    modes = robot.get("rolling_modes", {})
    robot["modes_visited"] = modes.get("modes_visited")
    return summary, robot


def cell(value):
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def main(argv):
    if len(argv) < 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    runs = argv[1:]
    rows = []
    for path in runs:
        try:
            summary, robot = robot0(path)
        except (OSError, KeyError, IndexError, json.JSONDecodeError) as e:
            print(f"paired_summary: {path}: no usable run_summary.json ({e})", file=sys.stderr)
            return 1
        name = os.path.basename(os.path.normpath(path)).rsplit("-", 3)[0]
        rows.append((name, summary.get("seed"), robot))
    header = "| run | seed | " + " | ".join(label for _, label in FIELDS) + " |"
    lines = [header, "|" + "---|" * (len(FIELDS) + 2)]
    for name, seed, robot in rows:
        values = [cell(robot.get(k)) if not (k == "onset_s" and robot.get(k) is None) else "never"
                  for k, _ in FIELDS]
        lines.append(f"| {name} | {seed} | " + " | ".join(values) + " |")
    text = "\n".join(lines)
    print(text)
    with open(os.path.join(runs[0], "paired_summary.md"), "w") as f:
        f.write("# The run beside its controls (same seed)\n\n" + text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
