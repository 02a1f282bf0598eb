"""Tuning grids (docs/results/learner.md, "Defaults for your own series"): the
inputs and targets standardised in NumPy, which is what ScaleInputsToSeries does
to the reservoir, up to the readout ridge; seeds 1-5."""
import sys, numpy as np, direx, series
tune, held, chaotic = series.bank()
def score(name, X, cfg, seed):
    X = X if X.ndim == 2 else X[:, None]
    cfg = dict(cfg); norm = cfg.pop("normalize", False)
    mu, sd = X[:1600].mean(0), X[:1600].std(0)
    Z = (X - mu) / sd if norm else X
    try:
        esn = direx.ESN(seed=seed, **cfg).fit(Z[:1600])
        Y = esn.generate(400)
    except Exception as e:
        return float("nan")
    if norm: Y = Y * sd + mu
    h = 100 if name in chaotic else 400
    e = direx.nrmse(X[1600:1600 + h], Y[:h])
    return e if np.isfinite(e) else 99.0
def run(cfgs, which):
    for label, cfg in cfgs:
        row = []
        for name, X in which.items():
            row.append(np.median([score(name, X, cfg, s) for s in range(1, 6)]))
        print(f"{label:28s} " + " ".join(f"{v:8.2g}" for v in row), flush=True)
