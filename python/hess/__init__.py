"""hess from Python: the simulator, DP, sizing and analyses of the Rust library, with numpy.

Every function calls the library function behind the CLI command of the same name
(``hess simulate``, ``hess dp``, ...); ``result.summary`` is the dict the command prints with
``--json`` and ``result.trace`` maps each per-step quantity to a numpy float64 array (the flags
to bool arrays). Nothing is computed in Python: this module only packages arguments and results.

    >>> import hess
    >>> sedan = hess.Vehicle.preset("sedan", vehicle={"m_veh_kg": 1890})
    >>> r = hess.simulate(sedan, hess.Cycle.builtin("cltc_p"), sc="109s1p", strategy="dp")
    >>> r.summary["cost_per_100km"], r.trace["soc_sc"][-1]

Errors are :class:`InputError` (bad name, file, key or value), :class:`InfeasibleError` (no
feasible DP trajectory, a cycle the motor cannot follow) or :class:`HessError`, each with the
CLI's message. Long calls release the GIL; ``size``, ``study_run`` (and ``feasibility`` with
``sizes="selected"``) stop at the next candidate on Ctrl-C, and take ``progress(done, total)``.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Dict, List, Mapping, Optional, Union

import numpy as np

from . import _hess
from ._hess import HessError, InfeasibleError, InputError

__version__: str = _hess.__version__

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

PathLike = Union[str, "os.PathLike[str]"]
Progress = Callable[[int, int], Any]


def _merge(base: Dict[str, Any], over: Mapping[str, Any]) -> Dict[str, Any]:
    """Deep-merge ``over`` into a copy of ``base`` (tables key by key, as preset files merge)."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _merge(dict(out[k]), v)
        else:
            out[k] = v
    return out


class Vehicle:
    """A validated vehicle preset (``--vehicle``): a built-in or a TOML file, with overrides.

    Overrides are preset tables, as keyword arguments (``vehicle={"m_veh_kg": 1890}``) or a
    dict (``overrides={"vehicle": {...}}``), merged over the preset's keys before validation:
    a bad key or value raises :class:`InputError` with the message the CLI gives for the same
    key in a file.
    """

    __slots__ = ("_v",)

    def __init__(self, _v: "_hess.Vehicle") -> None:
        self._v = _v

    @classmethod
    def preset(
        cls, name: str, overrides: Optional[Mapping[str, Any]] = None, **tables: Any
    ) -> "Vehicle":
        """A built-in preset (``sedan``, ``suv``, ``bus``, ``truck``), with overrides."""
        return cls._load(name, overrides, tables)

    @classmethod
    def from_toml(
        cls, path: PathLike, overrides: Optional[Mapping[str, Any]] = None, **tables: Any
    ) -> "Vehicle":
        """A preset file (``base = "sedan"`` plus the keys that differ, or a full vehicle)."""
        return cls._load(os.fspath(path), overrides, tables)

    @classmethod
    def _load(cls, name: str, overrides: Optional[Mapping[str, Any]], tables: Mapping[str, Any]) -> "Vehicle":
        merged = _merge(dict(overrides or {}), tables)
        return cls(_hess.Vehicle.load(name, merged or None))

    @staticmethod
    def builtin_names() -> List[str]:
        return _hess.Vehicle.builtin_names()

    @property
    def name(self) -> str:
        return self._v.name

    @property
    def source(self) -> str:
        """The name or path the preset was loaded from."""
        return self._v.source

    @property
    def description(self) -> str:
        return self._v.description

    @property
    def default_cycle(self) -> str:
        return self._v.default_cycle

    def to_dict(self) -> Dict[str, Any]:
        """The resolved preset (``hess presets show --json``)."""
        return self._v.to_dict()

    def to_toml(self) -> str:
        return self._v.to_toml()

    def __repr__(self) -> str:
        return f"Vehicle({self.name!r})"


def _f64(name: str, a: Any) -> np.ndarray:
    """``a`` as a contiguous 1-D float64 array; what numpy would convert with a loss (complex
    values, a masked array's hidden entries, text) is refused, naming the parameter."""
    if isinstance(a, np.ma.MaskedArray):
        raise InputError(f"{name}: masked arrays are not accepted (fill the masked entries, e.g. a.filled(np.nan))")
    if isinstance(a, (str, bytes)):
        raise InputError(f"{name}: expected an array of numbers, got {type(a).__name__}")
    try:
        raw = np.asarray(a)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name}: not an array of numbers ({e})") from None
    if raw.dtype.kind == "c":
        raise InputError(f"{name}: complex values are not accepted (give real numbers)")
    if raw.dtype.kind not in "biuf":
        raise InputError(f"{name}: expected an array of numbers, got dtype {raw.dtype}")
    x = np.ascontiguousarray(raw, dtype=np.float64)
    if x.ndim != 1:
        raise InputError(f"{name}: expected a 1-D array, got shape {x.shape}")
    return x


class Cycle:
    """A validated 1 Hz driving cycle (``--cycle``)."""

    __slots__ = ("_c",)

    def __init__(self, _c: "_hess.Cycle") -> None:
        self._c = _c

    @classmethod
    def builtin(cls, name: str) -> "Cycle":
        return cls(_hess.Cycle.builtin(name))

    @classmethod
    def from_csv(cls, path: PathLike) -> "Cycle":
        """A CSV file ``time_s,speed_kmh[,grade_pct][,payload_kg]``, validated as the CLI does."""
        return cls(_hess.Cycle.from_csv(os.fspath(path)))

    @classmethod
    def load(cls, name_or_path: PathLike) -> "Cycle":
        """A built-in name, else a CSV path (exactly as ``--cycle``)."""
        return cls(_hess.Cycle.load(os.fspath(name_or_path)))

    @classmethod
    def from_arrays(
        cls,
        speed_kmh: Any,
        grade_pct: Any = None,
        payload_kg: Any = None,
        name: str = "arrays",
    ) -> "Cycle":
        """From 1 Hz arrays (row k at t = k s): validated as a CSV file (errors say
        ``name:line`` with line = row + 2). ``payload_kg`` NaN: the vehicle's default load."""
        return cls(
            _hess.Cycle.from_arrays(
                _f64("speed_kmh", speed_kmh),
                None if grade_pct is None else _f64("grade_pct", grade_pct),
                None if payload_kg is None else _f64("payload_kg", payload_kg),
                name,
            )
        )

    @staticmethod
    def builtin_names() -> List[str]:
        return _hess.Cycle.builtin_names()

    @property
    def name(self) -> str:
        return self._c.name

    @property
    def steps(self) -> int:
        """Number of steps (rows − 1): the length of every trace array."""
        return self._c.steps

    def __len__(self) -> int:
        return len(self._c)

    @property
    def time_s(self) -> np.ndarray:
        return self._c.time_s

    @property
    def speed_kmh(self) -> np.ndarray:
        return self._c.speed_kmh

    @property
    def grade_pct(self) -> np.ndarray:
        return self._c.grade_pct

    @property
    def payload_kg(self) -> np.ndarray:
        return self._c.payload_kg

    def stats(self) -> Dict[str, Any]:
        return self._c.stats()

    def __repr__(self) -> str:
        return f"Cycle({self.name!r}, steps={self.steps})"


Trace = Dict[str, np.ndarray]


def _pandas():
    try:
        import pandas
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("to_pandas() needs pandas: pip install pandas") from e
    return pandas


class Result:
    """A run: ``summary`` (the CLI's ``--json``) and ``trace`` (one array per quantity, or None
    when called with ``trace=False``); SIL adds the controller's ``stats``."""

    __slots__ = ("summary", "trace", "stats")

    def __init__(self, summary: Dict[str, Any], trace: Optional[Trace], stats: Optional[Dict[str, Any]] = None):
        self.summary = summary
        self.trace = trace
        self.stats = stats

    def to_pandas(self):
        """The trace as a DataFrame, one row per step (indexed by ``k``)."""
        if self.trace is None:
            raise ValueError("no trace: the call was made with trace=False")
        return _pandas().DataFrame(self.trace).set_index("k")

    def __repr__(self) -> str:
        s = self.summary
        return f"Result({s.get('vehicle')!r}, {s.get('cycle')!r}, {s.get('strategy')!r}, cost_per_100km={s.get('cost_per_100km')})"


class CompareResult:
    """``hess compare``: ``summary`` (its JSON), ``trace`` (strategy label → trace)."""

    __slots__ = ("summary", "trace")

    def __init__(self, summary: Dict[str, Any], traces: Optional[List[Trace]]):
        self.summary = summary
        self.trace: Optional[Dict[str, Trace]] = (
            None if traces is None else {row["strategy"]: t for row, t in zip(summary["rows"], traces)}
        )

    def to_pandas(self):
        """The comparison table, one row per strategy."""
        return _pandas().DataFrame(self.summary["rows"]).set_index("strategy")


class SizeResult:
    """``hess size``: ``summary`` (the scenario object of its JSON list)."""

    __slots__ = ("summary",)

    def __init__(self, summary: Dict[str, Any]):
        self.summary = summary

    def to_pandas(self):
        """One row per candidate pack."""
        return _pandas().DataFrame(self.summary["candidates"])


class FeasibilityResult:
    """``hess feasibility``: ``summary`` (its JSON)."""

    __slots__ = ("summary",)

    def __init__(self, summary: Dict[str, Any]):
        self.summary = summary

    def to_pandas(self):
        """One row per scenario and era (nested scores as dotted columns)."""
        return _pandas().json_normalize(self.summary["rows"])


def _cycle(c: Optional[Union[Cycle, str]]) -> Optional["_hess.Cycle"]:
    if c is None:
        return None
    if isinstance(c, Cycle):
        return c._c
    if not isinstance(c, (str, os.PathLike)):
        raise TypeError(f"cycle: expected a hess.Cycle, a built-in name or a CSV path, got {type(c).__name__}")
    return Cycle.load(c)._c


def _vehicle(v: Union[Vehicle, str]) -> "_hess.Vehicle":
    if isinstance(v, Vehicle):
        return v._v
    if not isinstance(v, str):
        raise TypeError(f"vehicle: expected a hess.Vehicle or a preset name, got {type(v).__name__}")
    return Vehicle.preset(v)._v


def simulate(
    vehicle: Union[Vehicle, str],
    cycle: Optional[Union[Cycle, str]] = None,
    sc: Optional[str] = None,
    strategy: str = "battery-only",
    era: Optional[str] = None,
    soc_sc0: float = 0.75,
    trace: bool = True,
    allow_foreign_policy: bool = False,
) -> Result:
    """``hess simulate``: one vehicle on one cycle (default: the vehicle's) with a strategy
    (``battery-only | constant-split=F | rules=FILE | mpc[=H] | policy=BLOB[:f32|:int] | dp``).
    A policy trained for another vehicle, SC pack or DC/DC rating raises InputError unless
    ``allow_foreign_policy`` (then ``summary["warnings"]`` names the mismatch)."""
    s, t = _hess.simulate(
        _vehicle(vehicle), _cycle(cycle), sc, strategy, era, soc_sc0, trace, allow_foreign_policy
    )
    return Result(s, t)


def dp(
    vehicle: Union[Vehicle, str],
    cycle: Optional[Union[Cycle, str]] = None,
    sc: Optional[str] = None,
    era: Optional[str] = None,
    soc0: float = 0.75,
    trace: bool = True,
    progress: Optional[Progress] = None,
    shortfall: str = "auto",
) -> Result:
    """``hess dp``: the DP optimum, re-simulated (``sc`` required). ``shortfall`` is
    ``hess dp --shortfall``: ``"auto"`` (default) minimises unserved energy where the power
    limits cannot be met, ``"off"`` refuses such a cycle, ``"on"`` always uses that mode."""
    s, t = _hess.dp(_vehicle(vehicle), _cycle(cycle), sc, era, soc0, trace, progress, shortfall)
    return Result(s, t)


def compare(
    vehicle: Union[Vehicle, str],
    cycle: Optional[Union[Cycle, str]] = None,
    sc: Optional[str] = None,
    strategies: str = _hess.DEFAULT_STRATEGIES,
    era: Optional[str] = None,
    soc0: float = 0.75,
    trace: bool = True,
    progress: Optional[Progress] = None,
    allow_foreign_policy: bool = False,
) -> CompareResult:
    """``hess compare``: strategies (comma-separated) on one scenario, gaps to the DP. A policy
    trained for another vehicle, SC pack or DC/DC rating raises InputError unless
    ``allow_foreign_policy`` (then ``summary["warnings"]`` names the mismatch)."""
    s, t = _hess.compare(
        _vehicle(vehicle),
        _cycle(cycle),
        sc,
        strategies,
        era,
        soc0,
        trace,
        progress,
        allow_foreign_policy,
    )
    return CompareResult(s, t)


def sil(
    vehicle: Union[Vehicle, str],
    cycle: Optional[Union[Cycle, str]] = None,
    sc: Optional[str] = None,
    *,
    weights: PathLike,
    era: Optional[str] = None,
    path: str = "f32",
    soc_sc0: float = 0.75,
    trace: bool = True,
    allow_foreign_policy: bool = False,
) -> Result:
    """``hess sil``: the on-board controller (weights blob) against the plant; ``sc`` None:
    the paper's size for the vehicle. ``path``: ``f32`` or ``int`` actor arithmetic. A blob
    trained for another vehicle, SC pack or DC/DC rating raises InputError unless
    ``allow_foreign_policy`` (then ``summary["warnings"]`` names the mismatch)."""
    s, t, stats = _hess.sil(
        _vehicle(vehicle),
        os.fspath(weights),
        _cycle(cycle),
        sc,
        era,
        path,
        soc_sc0,
        trace,
        allow_foreign_policy,
    )
    return Result(s, t, stats)


def size(
    vehicle: Union[Vehicle, str],
    cycle: Optional[Union[Cycle, str]] = None,
    out: PathLike = "results/size",
    rule: str = _hess.DEFAULT_RULE,
    era: Optional[str] = None,
    fresh: bool = False,
    progress: Optional[Progress] = None,
) -> SizeResult:
    """``hess size --vehicle``: DP for every candidate × initial SoC, stored under ``out``
    (resumable). ``progress(done, total)`` counts candidates."""
    return SizeResult(
        _hess.size(_vehicle(vehicle), _cycle(cycle), os.fspath(out), rule, era, fresh, progress)
    )


def feasibility(
    vehicle: Union[Vehicle, str],
    cycle: Optional[Union[Cycle, str]] = None,
    sc: Optional[str] = None,
    era: str = "all",
    ems: Optional[str] = None,
    policies: Optional[PathLike] = None,
    sizes: str = "paper",
    size_dir: PathLike = "results/size",
    progress: Optional[Progress] = None,
    allow_foreign_policy: bool = False,
) -> FeasibilityResult:
    """``hess feasibility --vehicle``: the five scores per era, payback, break-even, verdicts.
    An EMS policy trained for another vehicle, SC pack or DC/DC rating raises InputError unless
    ``allow_foreign_policy`` (then ``summary["warnings"]`` and the row's ``ems_note`` name it)."""
    return FeasibilityResult(
        _hess.feasibility(
            _vehicle(vehicle),
            _cycle(cycle),
            sc,
            era,
            ems,
            None if policies is None else os.fspath(policies),
            sizes,
            os.fspath(size_dir),
            progress,
            allow_foreign_policy,
        )
    )


def study_run(
    file: PathLike,
    out: PathLike,
    shard: Optional[str] = None,
    shards: Optional[int] = None,
    progress: Optional[Progress] = None,
) -> Dict[str, Any]:
    """``hess study run FILE --out DIR [--shard K/N]``: one shard's units into the shared study
    directory (without ``shard``: from SLURM_ARRAY_TASK_* / JOB_COMPLETION_INDEX, else all).
    Returns the run report (``--json``)."""
    return _hess.study_run(os.fspath(file), os.fspath(out), shard, shards, progress)


def study_merge(dir: PathLike, out: Optional[PathLike] = None, shards: Optional[int] = None) -> Dict[str, Any]:
    """``hess study merge DIR``: check every unit, write the report (default ``DIR/report``)."""
    return _hess.study_merge(os.fspath(dir), None if out is None else os.fspath(out), shards)
