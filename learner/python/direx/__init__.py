"""direx learner: echo-state networks and conceptors with a C++ core.

Series are NumPy arrays of shape (T, D) or (T,), time along the first axis.
C-contiguous float64 arrays are read in place, and outputs are new float64
arrays written by the C++ loops directly (no copies). See
docs/learner_walkthrough.md.

    import numpy as np, direx
    X = np.sin(np.arange(1000) * 2 * np.pi / 12.9)[:, None]
    esn = direx.ESN(units=100)  # the reservoir is built at the first fit
    esn.fit(X[:500])          # one-step-ahead: X[t] -> X[t + 1]
    Y = esn.generate(500)     # closed loop, continuing after X[499]
    esn.fit(X[:800])          # a new readout on the same reservoir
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
    mackey_glass,
    nrmse,
    or_,
    read_series,
    user_params,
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


# The fields of EsnParams that make the reservoir (W, W_in, b and the
# state update); ridge and washout belong to the readout, the sizes to the data.
_RESERVOIR_FIELDS = (
    "reservoir_size", "spectral_radius", "leak_rate", "input_scaling", "bias_scaling",
    "density", "seed", "readout_uses_input", "readout_uses_bias", "reservoir_distribution",
    "input_distribution", "bias_distribution",
)


def esn_params(base=None, **kwargs):
    """EsnParams from `base` (default: direx.user_params(), the defaults of
    direx.ESN and `direx-esn esn --input`), overridden by keywords: EsnParams
    field names or the ReservoirPy names units, lr, sr, rc_connectivity,
    warmup."""
    p = user_params() if base is None else base
    for key, value in kwargs.items():
        field = _ALIASES.get(key, key)
        if not hasattr(p, field) or field.startswith("_"):
            raise TypeError(f"unknown ESN parameter '{key}'")
        setattr(p, field, value)
    return p


def _as_2d(X):
    shape = getattr(X, "shape", None)
    if shape is None:
        return len(X), 1
    return (shape[0], 1) if len(shape) == 1 else (shape[0], shape[1])


class ESN:
    """An echo-state network and its state (learner/esn.h).

    The reservoir (W, W_in, b) is built once, at the first fit (or by
    initialize), for the dimensions of that data; every later fit trains a
    new readout on the same reservoir, as in ReservoirPy. fit(X) trains a
    one-step-ahead predictor of the series X, after which generate(n)
    continues X in closed loop; fit(X, Y) trains an input-output mapping,
    after which run(U) maps new inputs. Both continue from the state that
    training (or the last call) left.

    Defaults: direx.user_params() (learner/esn.h UserEsnParams), the same as
    `direx-esn esn --input` (for fit(X, Y): user_params(closed_loop=False),
    as with --target). Unless input_scaling is given (or
    scale_inputs=False), the input weights are scaled to the series the
    reservoir is built on (learner/esn.h ScaleInputsToSeries), as the CLI
    does without --input-scaling. ridge and washout (esn.params.ridge, ...)
    may change between fits; to change the reservoir, call reset().
    """

    def __init__(self, scale_inputs=None, **kwargs):
        self._kwargs = dict(kwargs)
        self._scale_arg = scale_inputs
        self.params = esn_params(**kwargs)
        given = {_ALIASES.get(k, k) for k in kwargs}
        self._default_readout = "readout_uses_input" not in given
        self.scale_inputs = ("input_scaling" not in given) if scale_inputs is None else bool(
            scale_inputs)
        self._core = EsnCore()
        self._built = None  # the params the reservoir was built with

    def initialize(self, X, Y=None):
        """Build the reservoir for the dimensions of X (and Y: default X's),
        its input weights scaled to X if scale_inputs. fit() calls it once."""
        p = self.params
        if Y is not None and self._default_readout:
            # A mapping has no closed loop: its readout also reads u
            # (direx.user_params(closed_loop=False), as direx-esn esn --target).
            p.readout_uses_input = user_params(False).readout_uses_input
        p.input_size = _as_2d(X)[1]
        p.output_size = _as_2d(X if Y is None else Y)[1]
        self._core.build(p, X if self.scale_inputs else None)
        self._built = self._core.params
        self.params = self._core.params
        return self

    def reset(self, **kwargs):
        """Drop the reservoir (and readout); the next fit builds a new one,
        with the keywords given here overriding the earlier ones."""
        self.__init__(scale_inputs=self._scale_arg, **{**self._kwargs, **kwargs})
        return self

    def _check_reservoir(self):
        changed = [f for f in _RESERVOIR_FIELDS
                   if getattr(self.params, f) != getattr(self._built, f)]
        if changed:
            raise ValueError(f"ESN: {', '.join(changed)} changed after the reservoir was built "
                             "(they are in its weights); call reset() to build a new one")

    def fit(self, X, Y=None):
        if self._built is None:
            self.initialize(X, Y)
        else:
            self._check_reservoir()
        r, w = self.params.ridge, self.params.washout
        if Y is None:
            self._core.fit_predictor(X, r, w)
        else:
            self._core.fit(X, Y, r, w)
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
    def built(self):
        """True once the reservoir exists (after initialize, fit or load)."""
        return self._built is not None

    @property
    def core(self):
        return self._core

    @classmethod
    def load(cls, path):
        core = _direx.load(str(path))
        if not isinstance(core, EsnCore):
            raise ValueError(f"{path}: a conceptor network, not a plain ESN (use direx.load)")
        return cls._from_core(core)

    @classmethod
    def _from_core(cls, core):
        esn = cls()
        esn._core = core
        esn.params = core.params
        esn._built = core.params
        return esn


def load(path):
    """A model file of direx-esn or of save(): an ESN or a ConceptorNetwork."""
    core = _direx.load(str(path))
    if isinstance(core, EsnCore):
        return ESN._from_core(core)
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
