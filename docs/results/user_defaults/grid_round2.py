from grid_common import *
import itertools
t2 = {**tune, "triangle": held["triangle"], "lorenz_x": held["lorenz_x"]}
res = []
for lr, sr, ins, bs, rd in itertools.product([0.3, 0.5, 0.7, 1.0], [0.8, 0.9, 1.0, 1.1], [0.2, 0.35, 0.5], [0.2, 0.5], [1e-8, 1e-7, 1e-6, 1e-5, 1e-4]):
    cfg = dict(lr=lr, sr=sr, input_scaling=ins, bias_scaling=bs, ridge=rd, readout_uses_input=True, normalize=True)
    allruns = [[score(n, X, cfg, s) for s in range(1, 6)] for n, X in t2.items()]
    row = [np.median(r) for r in allruns]
    worst = max(max(r) for r in allruns)
    res.append((np.exp(np.mean(np.log(np.minimum(np.nan_to_num(row, nan=2.0), 2.0)))), worst, row, cfg))
res.sort(key=lambda r: (-sum(v < 0.1 for v in r[2]), r[0]))
print("geo  worst  " + " ".join(f"{k[:8]:>8s}" for k in t2))
for g, w, row, cfg in res[:25]:
    print(f"{g:8.2g} {w:8.2g}", " ".join(f"{v:8.2g}" for v in row), {k: v for k, v in cfg.items() if k not in ('normalize', 'readout_uses_input')})
