from grid_common import *
import itertools
res = []
for lr, sr, ins, bs, rd in itertools.product([0.3, 0.5, 1.0], [0.8, 1.0, 1.1], [0.2, 0.5], [0.2, 0.5], [1e-8, 1e-6, 1e-4]):
    cfg = dict(lr=lr, sr=sr, input_scaling=ins, bias_scaling=bs, ridge=rd, readout_uses_input=True, normalize=True)
    row = [np.median([score(n, X, cfg, s) for s in range(1, 6)]) for n, X in tune.items()]
    res.append((np.exp(np.mean(np.log(np.minimum(row, 99)))), row, cfg))
res.sort(key=lambda r: r[0])
for g, row, cfg in res[:15]:
    print(f"{g:8.2g}", " ".join(f"{v:8.2g}" for v in row), {k: v for k, v in cfg.items() if k != 'normalize'})
