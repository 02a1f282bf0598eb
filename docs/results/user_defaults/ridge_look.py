"""A look at a larger ridge with the other UserEsnParams (docs/results/learner.md,
"Defaults for your own series"): seeds 1-5."""
import numpy as np, direx, series
from eval import score, fmt, groups, chaotic
d = direx.user_params()
print("| series | set | ridge 1e-5 (chosen) | 1e-4 | 1e-3 |")
for gname, g in groups[:4]:  # rounds 1-3 (round 4 came after)
    for name, X in g.items():
        cells = [fmt([score(name, X, dict(ridge=r), s) for s in range(1, 6)]) for r in (1e-5, 1e-4, 1e-3)]
        print(f"| {name} | {gname} | " + " | ".join(cells) + " |", flush=True)
