"""direx learner: echo-state networks and conceptors with a C++ core.

Series are NumPy arrays of shape (T, D) or (T,), time along the first axis.
C-contiguous float64 arrays are read in place, and outputs are new float64
arrays written by the C++ loops directly (no copies). See
docs/learner_walkthrough.md.

    import numpy as np, direx
    X = np.sin(np.arange(1000) * 2 * np.pi / 12.9)[:, None]
    esn = direx.ESN(units=100, lr=1.0, sr=0.8, input_scaling=0.2, ridge=1e-10)
    esn.fit(X[:500])          # one-step-ahead: X[t] -> X[t + 1]
    Y = esn.generate(500)     # closed loop, continuing after X[499]
"""

from ._direx import (  # noqa: F401  (the public API)
    ConceptorNetwork,
    Distribution,
    EsnCore,
    EsnParams,
    LoadingParams,
    SeriesFileError,
    adapt_aperture,
    and_,
    conceptor,
    conceptor_defaults,
    correlation,
    morph,
    not_,
    nrmse,
    or_,
    read_series,
)
from . import _direx

# ReservoirPy-style keyword -> EsnParams field.
_ALIASES = {
    "units": "reservoir_size",
    "lr": "leak_rate",
    "sr": "spectral_radius",
    "rc_connectivity": "density",
    "warmup": "washout",
}


def esn_params(**kwargs):
    """EsnParams with the C++ defaults (learner/esn.h), overridden by keywords:
    EsnParams field names or the ReservoirPy names units, lr, sr,
    rc_connectivity, warmup."""
    p = EsnParams()
    for key, value in kwargs.items():
        field = _ALIASES.get(key, key)
        if not hasattr(p, field) or field.startswith("_"):
            raise TypeError(f"unknown ESN parameter '{key}'")
        setattr(p, field, value)
    return p


class ESN:
    """An echo-state network and its state (learner/esn.h).

    fit(X) trains a one-step-ahead predictor of the series X, after which
    generate(n) continues X in closed loop; fit(X, Y) trains an input-output
    mapping, after which run(U) maps new inputs. Both continue from the state
    that training (or the last call) left. Defaults are the C++ EsnParams
    defaults, the same as `direx-esn esn --input`.
    """

    def __init__(self, **kwargs):
        self.params = esn_params(**kwargs)
        self._core = EsnCore()

    def fit(self, X, Y=None):
        if Y is None:
            self._core.fit_predictor(self.params, X)
        else:
            self._core.fit(self.params, X, Y)
        return self

    def generate(self, n_steps):
        """(n_steps, D) closed-loop outputs."""
        return self._core.generate(int(n_steps))

    def run(self, X):
        """(T, L) outputs for inputs X, teacher forced."""
        return self._core.run(X)

    def warmup(self, X):
        """Drive the state with X (as fit(X) would) before generate()."""
        self._core.warmup(X)
        return self

    def save(self, path):
        self._core.save(str(path))

    @property
    def core(self):
        return self._core

    @classmethod
    def load(cls, path):
        core = _direx.load(str(path))
        if not isinstance(core, EsnCore):
            raise ValueError(f"{path}: a conceptor network, not a plain ESN (use direx.load)")
        esn = cls()
        esn._core = core
        esn.params = core.params
        return esn


def load(path):
    """A model file of direx-esn or of save(): an ESN or a ConceptorNetwork."""
    core = _direx.load(str(path))
    if isinstance(core, EsnCore):
        esn = ESN()
        esn._core = core
        esn.params = core.params
        return esn
    return core


def load_patterns(patterns, apertures=10.0, names=None, params=None, loading=None, **kwargs):
    """A ConceptorNetwork with the (T, D) patterns loaded into one new
    reservoir. Defaults: the reservoir and loading of `direx-esn conceptor`;
    keywords override reservoir fields (as esn_params)."""
    res, load_p = conceptor_defaults()
    if params is None:
        params = res
        for key, value in kwargs.items():
            setattr(params, _ALIASES.get(key, key), value)
    if loading is None:
        loading = load_p
    if not hasattr(apertures, "__len__"):
        apertures = [float(apertures)]
    return ConceptorNetwork.load(params, list(patterns), list(apertures), names, loading)
