"""Before/after for users' series with no options: fit X[:1600] (washout 100
+ 1500), generate 400 (the CLI's default split of 2000 samples); chaotic
series scored on the first 100 generated steps. Seeds 1-10."""
import numpy as np, direx, series
tune, held, chaotic = series.bank()
fresh = series.fresh()
fresh3 = series.fresh3()
fresh4 = series.fresh4()
chaotic = chaotic | {"rossler_x", "lorenz_z", "mg_tau30"}
OLD = dict(lr=0.8, sr=0.96, input_scaling=1.0, bias_scaling=0.0, ridge=1e-4, readout_uses_input=False)
d = direx.user_params()
NEW_NOSCALE = dict(lr=d.leak_rate, sr=d.spectral_radius, input_scaling=d.input_scaling, bias_scaling=d.bias_scaling, ridge=d.ridge, readout_uses_input=False)
def score(name, X, kw, seed):
    X = X if X.ndim == 2 else X[:, None]
    h = 100 if name in chaotic else 400
    try:
        Y = direx.ESN(seed=seed, **kw).fit(X[:1600]).generate(400)
        e = direx.nrmse(X[1600:1600 + h], Y[:h])
    except ValueError:
        e = float("inf")
    return e if np.isfinite(e) else float("inf")
def fmt(v):
    v = np.array(v)
    return f"{np.median(v):.2g} [{v.min():.2g}, {v.max():.2g}]"
groups = [("tuned on", {**tune, "triangle": held["triangle"], "lorenz_x": held["lorenz_x"]}),
          ("held out, round 1", {k: v for k, v in held.items() if k not in ("triangle", "lorenz_x")}),
          ("held out, round 2", fresh),
          ("held out, round 3", fresh3),
          ("held out, round 4", fresh4)]
if __name__ == "__main__":
  print("| series | set | before: EsnParams defaults | after: UserEsnParams, scaled | UserEsnParams, not scaled |")
  print("|---|---|---|---|---|")
  for gname, g in groups:
      for name, X in g.items():
          cells = [fmt([score(name, X, kw, s) for s in range(1, 11)]) for kw in (OLD, {}, NEW_NOSCALE)]
          print(f"| {name}{' (100 steps)' if name in chaotic else ''} | {gname} | " + " | ".join(cells) + " |", flush=True)
