"""ReservoirPy's quick start, through direx: fit an ESN on a series, then
generate 500 steps in closed loop (docs/learner_walkthrough.md)."""
import numpy as np
import direx

X = np.sin(np.arange(1500) * 2 * np.pi / 23.7)[:, None]     # your series, (T, D)

esn = direx.ESN(units=100, lr=1.0, sr=0.8, input_scaling=0.2, bias_scaling=0.2,
                ridge=1e-10, readout_uses_input=True, seed=42)
esn.fit(X[:1000])               # one-step-ahead predictor on the first 1000 steps
Y = esn.generate(500)           # the next 500 steps, fed back from its own output

print(f"NRMSE over 500 generated steps: {direx.nrmse(X[1000:], Y):.3g}")
