#!/usr/bin/python3
"""The ESN through Python against the C++ library's own time, in one run.

The same work both ways (tests/bench/learner_bench.cc): a dense reservoir of
N = 100 and N = 1000 (leak 0.3, radius 1.1, input and bias scaling 0.5, ridge
1e-6, readout on [1; u; x], seed 1) on direx's Mackey-Glass series;
  generate: 2,000 closed-loop steps from a trained network
            (C++ BM_Generate; Python esn.generate(2000));
  fit:      a one-step predictor trained on 2,101 samples (100 washout) on the
            existing reservoir (C++ BM_Fit, FitPredictor; Python esn.fit(mg)).
Each round runs the C++ cases (Google Benchmark, CPU time, median of
--repetitions) and the Python cases (CPU time of the calls, median of as many
repetitions, each the mean over >= --min-time s), in alternating order, and
prints Python / C++ per case; the summary gives the median ratio and its
range over the rounds. Not a test (no ctest entry): run it on a quiet machine,
pinned to one core:

  cmake --build build -j2 --target learner_bench _direx
  taskset -c 0 /usr/bin/python3 tests/bench/learner_python_bench.py --build build
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

CASES = [("generate", 100), ("generate", 1000), ("fit", 100), ("fit", 1000)]
CPP_NAME = {"generate": "BM_Generate", "fit": "BM_Fit"}


def cpp_round(bench, min_time, repetitions):
    """{(case, n): median CPU seconds} from one learner_bench run."""
    names = "|".join(f"{CPP_NAME[c]}/{n}/100" for c, n in CASES)
    out = subprocess.run(
        [bench, f"--benchmark_filter=^({names})$", f"--benchmark_min_time={min_time}",
         f"--benchmark_repetitions={repetitions}", "--benchmark_report_aggregates_only=true",
         "--benchmark_format=json"], check=True, capture_output=True, text=True).stdout
    times = {}
    for b in json.loads(out)["benchmarks"]:
        if b.get("aggregate_name", "median") != "median":
            continue  # one repetition has no aggregates: take the run itself
        name, n, _ = b["run_name"].split("/")
        case = {v: k for k, v in CPP_NAME.items()}[name]
        scale = {"ms": 1e-3, "us": 1e-6, "ns": 1e-9, "s": 1.0}[b["time_unit"]]
        times[(case, int(n))] = b["cpu_time"] * scale
    return times


def params(direx, n):
    return dict(units=n, lr=0.3, sr=1.1, input_scaling=0.5, bias_scaling=0.5, ridge=1e-6,
                washout=100, readout_uses_input=True, seed=1)


def cpu_per_call(f, min_time):
    """Mean CPU seconds of f() over at least min_time seconds."""
    f()  # warm caches as Google Benchmark's first iterations do
    calls, start = 0, time.process_time()
    while True:
        f()
        calls += 1
        elapsed = time.process_time() - start
        if elapsed >= min_time:
            return elapsed / calls


_NETWORKS = {}


def python_round(direx, min_time, repetitions):
    times = {}
    for n in (100, 1000):
        # One reservoir per N for the whole run (building one at N = 1000, its
        # spectral radius included, costs seconds; neither side times it).
        if n not in _NETWORKS:
            _NETWORKS[n] = direx.ESN(**params(direx, n)).initialize(direx.mackey_glass(2101, 1))
        esn = _NETWORKS[n]
        assert n == 100 or esn.core.kernel == "dense-float", esn.core.kernel
        # generate: as BM_Generate, a predictor of mg(2100), then 2,000 steps.
        esn.fit(direx.mackey_glass(2100, 1))
        times[("generate", n)] = statistics.median(
            cpu_per_call(lambda: esn.generate(2000), min_time) for _ in range(repetitions))
        # fit: as BM_Fit, mg(2101) on the built reservoir.
        mg = direx.mackey_glass(2101, 1)
        times[("fit", n)] = statistics.median(
            cpu_per_call(lambda: esn.fit(mg), min_time) for _ in range(repetitions))
    return times


def load_average():
    with open("/proc/loadavg") as f:
        return f.read().split()[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default="build", help="the CMake build directory")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repetitions", type=int, default=3)
    ap.add_argument("--min-time", type=float, default=0.5, help="seconds per measurement")
    a = ap.parse_args()
    sys.path.insert(0, os.path.join(a.build, "python"))
    import direx

    bench = os.path.join(a.build, "bin", "learner_bench")
    cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo")
                if ln.startswith("model name")), "?")
    print(f"# {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}, {cpu}, "
          f"{os.uname().release}, nproc {os.cpu_count()}, "
          f"affinity {sorted(os.sched_getaffinity(0))}, load {load_average()}, "
          f"python {sys.version.split()[0]}")
    ratios = {c: [] for c in CASES}
    header = " ".join(f"{c} N={n}".rjust(26) for c, n in CASES)
    print(f"{'round':>5} {'load':>5} {header}   (C++ ms / Python ms = ratio)")
    for r in range(a.rounds):
        if r % 2 == 0:
            cpp = cpp_round(bench, a.min_time, a.repetitions)
            py = python_round(direx, a.min_time, a.repetitions)
        else:
            py = python_round(direx, a.min_time, a.repetitions)
            cpp = cpp_round(bench, a.min_time, a.repetitions)
        cells = []
        for c in CASES:
            ratios[c].append(py[c] / cpp[c])
            cells.append(f"{cpp[c] * 1e3:8.3f} / {py[c] * 1e3:8.3f} = {ratios[c][-1]:5.3f}")
        print(f"{r + 1:>5} {load_average():>5} " + " ".join(x.rjust(26) for x in cells),
              flush=True)
    print("\nPython / C++ over the rounds: median [min, max]")
    for c in CASES:
        v = ratios[c]
        print(f"  {c} N={c[1]}: {statistics.median(v):.3f} [{min(v):.3f}, {max(v):.3f}]"
              .replace(f"{c} N=", f"{c[0]} N="))


if __name__ == "__main__":
    main()
