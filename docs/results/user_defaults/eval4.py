from eval import *
for name, X in fresh4.items():
    cells = [fmt([score(name, X, kw, s) for s in range(1, 11)]) for kw in (OLD, {}, NEW_NOSCALE)]
    print(f"| {name}{' (100 steps)' if name in chaotic else ''} | held out, round 4 | " + " | ".join(cells) + " |", flush=True)
