#!/usr/bin/env python3
"""Fit an AR(p) process to a run's recorded motor stream (docs/RESULTS.md, "Undirected
baseline (issue 13)").

Reads RUN/timeline_0.csv (the exploration episode as direx-monitor writes it: columns
y0..y(m-1) are the motor commands the robot got, one row per control step), removes each
channel's mean, pools the channels' autocovariances c_0..c_p and solves the Yule-Walker
equations (Levinson-Durbin) for one set of coefficients a_1..a_p shared by all channels;
the innovation s.d. is sqrt(c_0 - sum_k a_k c_k). Yule-Walker of order p reproduces the
autocorrelation up to lag p exactly; the default p = 300 is 3 s at 100 Hz (the stream's
autocorrelation is still 0.3 there). Printed as the --set arguments of
controller.motor_output AR_NOISE (idl/controller_config.proto, MotorNoiseConfig), which
then drives the motors with noise of the same spectrum (up to the shared coefficients,
independent channels and a Gaussian marginal, clamped at +-1 with its s.d. raised so
that the clamped stream keeps the recorded variance), or with white noise of the same
variance and means (--white). Only Debian's python3 (no numpy).

  deploy/experiments/noise_fit.py RUN [--order 300] [--white]
"""
import argparse
import csv
import math
import operator
import os
import sys


def read_motors(timeline):
    """Motor channels of a timeline CSV, as lists."""
    with open(timeline, newline="") as f:
        reader = csv.DictReader(f)
        names = [n for n in reader.fieldnames if n.startswith("y") and n[1:].isdigit()]
        names.sort(key=lambda n: int(n[1:]))
        chans = [[] for _ in names]
        for row in reader:
            for c, n in zip(chans, names):
                c.append(float(row[n]))
    return chans


def autocov(x, lags):
    """Biased autocovariances c_0..c_lags of a mean-removed series."""
    n = len(x)
    return [sum(map(operator.mul, x[k:], x[:n - k])) / n for k in range(lags + 1)]


def mean_speed(timeline, until_s):
    """Mean planar speed (column `speed`, m/s; the sphere's L is 1 m) over t < until_s."""
    total, n = 0.0, 0
    with open(timeline, newline="") as f:
        for row in csv.DictReader(f):
            if float(row["t"]) < until_s:
                total, n = total + float(row["speed"]), n + 1
    return total / n if n else None


def levinson(c, p):
    """Yule-Walker AR(p) coefficients and innovation variance from autocovariances c."""
    a = []
    e = c[0]
    for k in range(1, p + 1):
        acc = c[k] - sum(a[j] * c[k - 1 - j] for j in range(len(a)))
        r = acc / e
        a = [a[j] - r * a[k - 2 - j] for j in range(len(a))] + [r]
        e *= 1 - r * r
    return a, e


def fit(timeline, order=2, lags=(1, 10, 50, 100, 200)):
    """The AR(order) fit and the stream's autocorrelations at `lags` (steps)."""
    chans = read_motors(timeline)
    means = [sum(c) / len(c) for c in chans]
    centred = [[v - m for v in c] for c, m in zip(chans, means)]
    top = max(order, max(lags))
    covs = [autocov(c, top) for c in centred]
    pooled = [sum(cv[k] for cv in covs) / len(covs) for k in range(top + 1)]
    ar, var = levinson(pooled, order)
    return {
        "ar": ar,
        "innovation_sd": math.sqrt(max(var, 0.0)),
        "mean": means,
        "sd": math.sqrt(pooled[0]),
        "acf": {k: pooled[k] / pooled[0] for k in lags},
        "steps": len(chans[0]) if chans else 0,
    }


def clamped_var(mean, sd):
    """Variance of clamp(N(mean, sd^2), -1, 1), by Simpson's rule on [-1, 1] plus the tails."""
    if sd <= 0:
        return 0.0
    phi = lambda x: math.exp(-0.5 * ((x - mean) / sd) ** 2) / (sd * math.sqrt(2 * math.pi))
    cdf = lambda x: 0.5 * (1 + math.erf((x - mean) / (sd * math.sqrt(2))))
    n = 400
    h = 2.0 / n
    m1 = m2 = 0.0
    for i in range(n + 1):
        x = -1 + i * h
        w = 1 if i in (0, n) else (4 if i % 2 else 2)
        m1 += w * x * phi(x)
        m2 += w * x * x * phi(x)
    lo, hi = cdf(-1.0), 1 - cdf(1.0)
    m1 = m1 * h / 3 - lo + hi
    m2 = m2 * h / 3 + lo + hi
    return m2 - m1 * m1


def clamp_gain(f):
    """The factor on the noise's s.d. after which the clamped stream has the recorded
    variance (the clamp at +-1 takes some away): bisection, at most 10."""
    target = f["sd"] ** 2
    var = lambda k: sum(clamped_var(m, k * f["sd"]) for m in f["mean"]) / len(f["mean"])
    if var(10.0) < target:
        return 10.0
    lo, hi = 1.0, 10.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if var(mid) < target else (lo, mid)
    return 0.5 * (lo + hi)


def sets(f, white=False):
    """--set arguments for `direx run` (controller.motor_output AR_NOISE): the fitted AR
    (Yule-Walker: its autocorrelation is the stream's up to lag `order`, its stationary s.d.
    the stream's), or white noise (no `ar`) of the stream's s.d.; both with the channels'
    means and the innovation scaled by clamp_gain, so that the clamped output keeps the
    recorded variance."""
    k = clamp_gain(f)
    out = ["controller.motor_output=AR_NOISE",
           "controller.motor_noise.mean=" + ",".join(f"{max(-1.0, min(1.0, m)):.6g}" for m in f["mean"])]
    if white:
        out.append(f"controller.motor_noise.innovation_sd={k * f['sd']:.6g}")
    else:
        out.append("controller.motor_noise.ar=" + ",".join(f"{a:.9g}" for a in f["ar"]))
        out.append(f"controller.motor_noise.innovation_sd={k * f['innovation_sd']:.6g}")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", help="run folder with timeline_0.csv")
    ap.add_argument("--order", type=int, default=300, help="AR order, 1..1024 (default 300: 3 s)")
    ap.add_argument("--white", action="store_true", help="white noise of the same variance instead")
    args = ap.parse_args()
    if not 1 <= args.order <= 1024:
        print("noise_fit.py: --order must be 1..1024", file=sys.stderr)
        return 2
    f = fit(os.path.join(args.run, "timeline_0.csv"), args.order)
    print(f"# {f['steps']} steps, s.d. {f['sd']:.3f}, means {['%.3f' % m for m in f['mean']]}; "
          f"AR({args.order}) innovation s.d. {f['innovation_sd']:.4f}, clamp gain {clamp_gain(f):.3f}; "
          "acf at lag (steps) " + ", ".join(f"{k}: {v:.2f}" for k, v in sorted(f["acf"].items())),
          file=sys.stderr)
    print(" ".join("--set " + s for s in sets(f, args.white)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
