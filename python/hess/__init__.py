"""hess from Python: the simulator, DP, sizing and analyses of the Rust library, with numpy.

Every function calls the library function behind the CLI command of the same name
(``hess simulate``, ``hess dp``, ...); ``result.summary`` is the dict the command prints with
``--json`` and ``result.trace`` maps each per-step quantity to a numpy float64 array (the flags
to bool arrays). Nothing is computed in Python: this module only packages arguments and results.

Errors are :class:`InputError` (bad name, file, key or value), :class:`InfeasibleError` (no
feasible DP trajectory, a cycle the motor cannot follow) or :class:`HessError`, each with the
CLI's message. Long calls release the GIL; ``size``, ``study_run`` (and ``feasibility`` with
``sizes="selected"``) stop at the next candidate on Ctrl-C, and take ``progress(done, total)``.
:class:`Vehicle`, :class:`Cycle`, the results and the exceptions pickle, so they can be sent to
worker processes (``concurrent.futures.ProcessPoolExecutor``, submitit, ...).

Examples
--------
>>> import hess
>>> sedan = hess.Vehicle.preset("sedan", vehicle={"m_veh_kg": 1890})
>>> r = hess.simulate(sedan, hess.Cycle.builtin("cltc_p"), sc="109s1p", strategy="constant-split=0.3")
>>> r.summary["vehicle"], r.trace["soc_sc"].shape
('sedan-custom', (1800,))
"""

from ._api import (
    CompareResult,
    Cycle,
    FeasibilityResult,
    Result,
    SizeResult,
    Vehicle,
    compare,
    dp,
    feasibility,
    sil,
    simulate,
    size,
    study_merge,
    study_run,
)
from ._hess import HessError, InfeasibleError, InputError
from ._hess import __version__ as __version__

__all__ = [
    "Vehicle",
    "Cycle",
    "Result",
    "CompareResult",
    "SizeResult",
    "FeasibilityResult",
    "simulate",
    "dp",
    "compare",
    "sil",
    "size",
    "feasibility",
    "study_run",
    "study_merge",
    "HessError",
    "InputError",
    "InfeasibleError",
]

# Shown (repr, help, pickles) as hess.X, where users import them from, not hess._api.X; the
# exceptions are named hess.X by the extension already.
for _name in __all__:
    _obj = globals()[_name]
    if getattr(_obj, "__module__", None) == "hess._api":
        _obj.__module__ = __name__
del _name, _obj
