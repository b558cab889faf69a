"""The implementation of the public API of :mod:`hess` (re-exported there, under ``__all__``).

Kept in a private module so that ``dir(hess)`` shows the API and nothing else, while the
annotations here still resolve (``typing.get_type_hints(hess.simulate)``).
"""

from __future__ import annotations

import importlib
import os
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple, Union

import numpy as np

from . import _hess
from ._hess import InputError

PathLike = Union[str, "os.PathLike[str]"]
Progress = Callable[[int, int], Any]
Trace = Dict[str, np.ndarray]


def _merge(base: Dict[str, Any], over: Mapping[str, Any]) -> Dict[str, Any]:
    """Deep-merge ``over`` into a copy of ``base`` (tables key by key, as preset files merge)."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _merge(dict(out[k]), v)
        else:
            out[k] = v
    return out


def _overrides(overrides: Optional[Mapping[str, Any]], tables: Mapping[str, Any]) -> Optional[Dict[str, Any]]:
    return _merge(dict(overrides or {}), tables) or None


class Vehicle:
    """A validated vehicle preset (``--vehicle``): a built-in or a TOML file, with overrides.

    Made by :meth:`preset`, :meth:`from_toml` or :meth:`from_toml_str`, not by calling the
    class. Overrides are preset tables, as keyword arguments (``vehicle={"m_veh_kg": 1890}``)
    or a dict (``overrides={"vehicle": {...}}``), merged over the preset's keys before
    validation: a bad key or value raises :class:`InputError` with the message the CLI gives
    for the same key in a file. The preset's keys and units are ``hess presets keys``.

    A vehicle pickles as its resolved preset (:meth:`to_toml`), which loads back to the same
    preset bit for bit, so it can be sent to worker processes.

    Examples
    --------
    >>> sedan = hess.Vehicle.preset("sedan")
    >>> sedan.name, sedan.default_cycle
    ('sedan', 'cltc_p')
    >>> hess.Vehicle.preset("sedan", vehicle={"m_veh_kg": 1890}).to_dict()["vehicle"]["m_veh_kg"]
    1890.0
    """

    __slots__ = ("_v",)

    def __init__(self, _v: "_hess.Vehicle") -> None:
        self._v = _v

    @classmethod
    def preset(
        cls, name: str, overrides: Optional[Mapping[str, Any]] = None, **tables: Any
    ) -> "Vehicle":
        """A built-in preset, with overrides.

        Parameters
        ----------
        name : str
            A built-in preset: ``sedan``, ``suv``, ``bus``, ``truck`` (:meth:`builtin_names`).
        overrides : mapping, optional
            Preset tables merged over the preset's keys, e.g. ``{"vehicle": {"m_veh_kg":
            1890}}`` (values in the units of ``hess presets keys``: kg, m, W, ...).
        **tables : dict
            More tables, merged over ``overrides``: ``vehicle={"m_veh_kg": 1890}``.

        Returns
        -------
        Vehicle
            The validated preset, named ``<name>-custom`` when overridden (unless the
            overrides give a ``name``).

        Raises
        ------
        InputError
            Unknown name, unknown key, bad value (the message names the key).

        Examples
        --------
        >>> hess.Vehicle.preset("suv").name
        'suv'
        >>> hess.Vehicle.preset("sedan", aging={"temp_k": 308.15}).name
        'sedan-custom'
        """
        return cls(_hess.Vehicle.load(name, _overrides(overrides, tables)))

    @classmethod
    def from_toml(
        cls, path: PathLike, overrides: Optional[Mapping[str, Any]] = None, **tables: Any
    ) -> "Vehicle":
        """A preset file (``base = "sedan"`` plus the keys that differ, or a full vehicle).

        Parameters
        ----------
        path : str or os.PathLike
            The TOML file (``hess presets show NAME`` writes a full one).
        overrides : mapping, optional
            Preset tables merged over the file's keys (as in :meth:`preset`).
        **tables : dict
            More tables, merged over ``overrides``.

        Returns
        -------
        Vehicle
            The validated preset; :attr:`source` is ``path``.

        Raises
        ------
        InputError
            Unreadable file, TOML syntax error (with its line), unknown key, bad value (the
            message names the file and the key).

        Examples
        --------
        >>> hess.Vehicle.from_toml("my_sedan.toml", vehicle={"m_veh_kg": 1500})  # doctest: +SKIP
        Vehicle('sedan-custom')
        """
        return cls(_hess.Vehicle.load(os.fspath(path), _overrides(overrides, tables)))

    @classmethod
    def from_toml_str(
        cls,
        text: str,
        overrides: Optional[Mapping[str, Any]] = None,
        *,
        label: str = "<string>",
        **tables: Any,
    ) -> "Vehicle":
        """A preset from TOML text: :meth:`from_toml` without the file.

        Parameters
        ----------
        text : str
            The preset file's content (``base = "sedan"`` plus keys, or a full vehicle).
        overrides : mapping, optional
            Preset tables merged over the text's keys (as in :meth:`preset`).
        label : str, default ``"<string>"``
            Names the text in error messages, where a file's path would be.
        **tables : dict
            More tables, merged over ``overrides``.

        Returns
        -------
        Vehicle
            The validated preset; :attr:`source` is ``label``.

        Raises
        ------
        InputError
            TOML syntax error (``<string>: ... line N``), unknown key, bad value (the message
            names ``label`` and the key, as for a file).

        Examples
        --------
        >>> v = hess.Vehicle.from_toml_str('base = "sedan"\\nname = "heavy"\\n[vehicle]\\nm_veh_kg = 1890\\n')
        >>> v.name, v.source
        ('heavy', '<string>')
        >>> hess.Vehicle.from_toml_str(hess.Vehicle.preset("bus").to_toml()).name
        'bus'
        """
        return cls(_hess.Vehicle.from_toml_str(text, label, _overrides(overrides, tables)))

    @staticmethod
    def builtin_names() -> List[str]:
        """Names of the built-in presets.

        Returns
        -------
        list of str
            ``["sedan", "suv", "bus", "truck"]``.

        Examples
        --------
        >>> hess.Vehicle.builtin_names()
        ['sedan', 'suv', 'bus', 'truck']
        """
        return _hess.Vehicle.builtin_names()

    @property
    def name(self) -> str:
        """The preset's ``name`` (``<base>-custom`` for an overridden built-in)."""
        return self._v.name

    @property
    def source(self) -> str:
        """The name, path or label (:meth:`from_toml_str`) the preset was loaded from."""
        return self._v.source

    @property
    def description(self) -> str:
        """The preset's one-line ``description``."""
        return self._v.description

    @property
    def default_cycle(self) -> str:
        """The cycle a call without ``cycle`` drives (a built-in name or a CSV path)."""
        return self._v.default_cycle

    def to_dict(self) -> Dict[str, Any]:
        """The resolved preset (``hess presets show --json``).

        Returns
        -------
        dict
            Every table and key after merging and validation, in SI units as the keys name them.

        Examples
        --------
        >>> hess.Vehicle.preset("sedan").to_dict()["name"]
        'sedan'
        """
        return self._v.to_dict()

    def to_toml(self) -> str:
        """The resolved preset as TOML (``hess presets show``).

        Returns
        -------
        str
            A full preset file: :meth:`from_toml_str` of it gives the same preset, bit for bit.

        Examples
        --------
        >>> text = hess.Vehicle.preset("sedan").to_toml()
        >>> hess.Vehicle.from_toml_str(text).to_toml() == text
        True
        """
        return self._v.to_toml()

    def __reduce__(self) -> Tuple[Any, ...]:
        return (Vehicle, (self._v,))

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


def _pandas() -> Any:
    try:
        return importlib.import_module("pandas")
    except ImportError as e:
        raise ImportError(
            "to_pandas() needs pandas, an optional dependency of hess: "
            "pip install 'hess[pandas]' (or pip install pandas)"
        ) from e


def _polars() -> Any:
    try:
        return importlib.import_module("polars")
    except ImportError as e:
        raise ImportError(
            "to_polars() needs polars, an optional dependency of hess: "
            "pip install 'hess[polars]' (or pip install polars)"
        ) from e


class Cycle:
    """A validated 1 Hz driving cycle (``--cycle``): row k is at t = k s.

    Made by :meth:`builtin`, :meth:`load`, :meth:`from_csv` or :meth:`from_arrays`. A cycle
    pickles as its name and arrays, which load back to the same values bit for bit.

    Examples
    --------
    >>> c = hess.Cycle.builtin("cltc_p")
    >>> c.steps, len(c), float(c.speed_kmh.max())
    (1800, 1801, 114.0)
    """

    __slots__ = ("_c",)

    def __init__(self, _c: "_hess.Cycle") -> None:
        self._c = _c

    @classmethod
    def builtin(cls, name: str) -> "Cycle":
        """A built-in cycle.

        Parameters
        ----------
        name : str
            One of :meth:`builtin_names` (``cltc_p``, ...).

        Returns
        -------
        Cycle

        Raises
        ------
        InputError
            Unknown name (the message lists the built-ins).

        Examples
        --------
        >>> hess.Cycle.builtin("cltc_p").name
        'cltc_p'
        """
        return cls(_hess.Cycle.builtin(name))

    @classmethod
    def from_csv(cls, path: PathLike) -> "Cycle":
        """A CSV file ``time_s,speed_kmh[,grade_pct][,payload_kg]``, validated as the CLI does.

        Parameters
        ----------
        path : str or os.PathLike
            The file: ``time_s`` in s (0, 1, 2, ...), ``speed_kmh`` in km/h, ``grade_pct`` in %,
            ``payload_kg`` in kg (an empty cell: the vehicle's default load).

        Returns
        -------
        Cycle
            Named after the file's stem.

        Raises
        ------
        InputError
            Unreadable file or bad row (the message says ``path:line``).

        Examples
        --------
        >>> hess.Cycle.from_csv("my_route.csv").steps  # doctest: +SKIP
        599
        """
        return cls(_hess.Cycle.from_csv(os.fspath(path)))

    @classmethod
    def load(cls, name_or_path: PathLike) -> "Cycle":
        """A built-in name, else a CSV path (exactly as ``--cycle``).

        Parameters
        ----------
        name_or_path : str or os.PathLike
            A built-in cycle name or a CSV file (see :meth:`from_csv`).

        Returns
        -------
        Cycle

        Raises
        ------
        InputError
            Neither a built-in nor a readable, valid CSV file.

        Examples
        --------
        >>> hess.Cycle.load("cltc_p").steps
        1800
        """
        return cls(_hess.Cycle.load(os.fspath(name_or_path)))

    @classmethod
    def from_arrays(
        cls,
        speed_kmh: Any,
        grade_pct: Any = None,
        payload_kg: Any = None,
        name: str = "arrays",
    ) -> "Cycle":
        """From 1 Hz arrays (row k at t = k s), validated as a CSV file.

        Parameters
        ----------
        speed_kmh : array_like of float
            Vehicle speed per row, km/h (≥ 0).
        grade_pct : array_like of float, optional
            Road grade per row, % (default: flat); the same length as ``speed_kmh``.
        payload_kg : array_like of float, optional
            Payload during the step starting at each row, kg; NaN: the vehicle's default load.
        name : str, default ``"arrays"``
            The cycle's name (in results and the sizing store's paths).

        Returns
        -------
        Cycle

        Raises
        ------
        InputError
            A value a CSV file could not have (negative speed, NaN, lengths that differ, not
            1-D, ...): the message says ``name:line`` with line = row + 2, as for a file.

        Examples
        --------
        >>> c = hess.Cycle.from_arrays([0.0, 20.0, 40.0, 20.0, 0.0], grade_pct=[0, 1, 2, 1, 0])
        >>> c.steps, c.name
        (4, 'arrays')
        """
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
        """Names of the built-in cycles.

        Returns
        -------
        list of str

        Examples
        --------
        >>> "cltc_p" in hess.Cycle.builtin_names()
        True
        """
        return _hess.Cycle.builtin_names()

    @property
    def name(self) -> str:
        """The cycle's name (a built-in's, a file's stem, or ``from_arrays(name=...)``)."""
        return self._c.name

    @property
    def steps(self) -> int:
        """Number of steps (rows − 1): the length of every trace array."""
        return self._c.steps

    def __len__(self) -> int:
        return len(self._c)

    @property
    def time_s(self) -> np.ndarray:
        """Time of each row, s (0, 1, 2, ...): a new float64 array."""
        return self._c.time_s

    @property
    def speed_kmh(self) -> np.ndarray:
        """Speed of each row, km/h: a new float64 array."""
        return self._c.speed_kmh

    @property
    def grade_pct(self) -> np.ndarray:
        """Road grade of each row, % (zeros for a cycle without grades): a new float64 array."""
        return self._c.grade_pct

    @property
    def payload_kg(self) -> np.ndarray:
        """Payload of each row, kg, NaN where the vehicle's default load applies."""
        return self._c.payload_kg

    def stats(self) -> Dict[str, Any]:
        """Duration, distance, speeds, stops (``hess cycles show --json``).

        Returns
        -------
        dict
            ``duration_s`` (s), ``distance_km`` (km), ``max_speed_kmh`` and
            ``mean_speed_kmh`` (km/h), ``stop_time_s`` (s), ``stop_count``, ``steps``.

        Examples
        --------
        >>> hess.Cycle.builtin("cltc_p").stats()["stop_count"]
        12
        """
        return self._c.stats()

    def _columns(self) -> Dict[str, np.ndarray]:
        return {
            "time_s": self.time_s,
            "speed_kmh": self.speed_kmh,
            "grade_pct": self.grade_pct,
            "payload_kg": self.payload_kg,
        }

    def to_pandas(self) -> Any:
        """The cycle as a pandas DataFrame, one row per row of the cycle.

        Returns
        -------
        pandas.DataFrame
            Columns ``time_s`` (s), ``speed_kmh`` (km/h), ``grade_pct`` (%), ``payload_kg``
            (kg, NaN: the default load), float64.

        Raises
        ------
        ImportError
            pandas is not installed (the ``hess[pandas]`` extra).

        Examples
        --------
        >>> list(hess.Cycle.builtin("cltc_p").to_pandas().columns)
        ['time_s', 'speed_kmh', 'grade_pct', 'payload_kg']
        """
        return _pandas().DataFrame(self._columns())

    def to_polars(self) -> Any:
        """The cycle as a polars DataFrame (the columns of :meth:`to_pandas`).

        Returns
        -------
        polars.DataFrame
            Columns ``time_s`` (s), ``speed_kmh`` (km/h), ``grade_pct`` (%), ``payload_kg``
            (kg, NaN: the default load), Float64.

        Raises
        ------
        ImportError
            polars is not installed (the ``hess[polars]`` extra).

        Examples
        --------
        >>> hess.Cycle.builtin("cltc_p").to_polars().shape  # doctest: +SKIP
        (1801, 4)
        """
        return _polars().DataFrame(self._columns())

    def __reduce__(self) -> Tuple[Any, ...]:
        return (Cycle, (self._c,))

    def __repr__(self) -> str:
        return f"Cycle({self.name!r}, steps={self.steps})"


class Result:
    """A run: ``summary`` (the CLI's ``--json``) and ``trace`` (one array per quantity).

    Returned by :func:`simulate`, :func:`dp` and :func:`sil`. ``trace`` maps each per-step
    quantity (the CSV trace's columns, units in their names: ``p_d_w`` in W, ``soc_sc`` as a
    fraction, ...) to a float64 array of ``cycle.steps`` values, the flags to bool arrays;
    it is None for a call with ``trace=False``. :func:`sil` adds the controller's ``stats``.
    Results pickle (their fields are dicts and numpy arrays).

    Examples
    --------
    >>> r = hess.simulate("sedan", "cltc_p")
    >>> r.summary["steps"], r.trace["soc_bat"].shape
    (1800, (1800,))
    """

    __slots__ = ("summary", "trace", "stats")

    def __init__(self, summary: Dict[str, Any], trace: Optional[Trace], stats: Optional[Dict[str, Any]] = None):
        self.summary = summary
        self.trace = trace
        self.stats = stats

    def _trace(self) -> Trace:
        if self.trace is None:
            raise ValueError("no trace: the call was made with trace=False")
        return self.trace

    def to_pandas(self) -> Any:
        """The trace as a pandas DataFrame, one row per step, indexed by the step ``k``.

        Returns
        -------
        pandas.DataFrame

        Raises
        ------
        ValueError
            The call was made with ``trace=False``.
        ImportError
            pandas is not installed (the ``hess[pandas]`` extra).

        Examples
        --------
        >>> len(hess.simulate("sedan", "cltc_p").to_pandas())
        1800
        """
        return _pandas().DataFrame(self._trace()).set_index("k")

    def to_polars(self) -> Any:
        """The trace as a polars DataFrame, one row per step (``k`` is a column).

        Returns
        -------
        polars.DataFrame

        Raises
        ------
        ValueError
            The call was made with ``trace=False``.
        ImportError
            polars is not installed (the ``hess[polars]`` extra).

        Examples
        --------
        >>> hess.simulate("sedan", "cltc_p").to_polars()["soc_bat"].len()  # doctest: +SKIP
        1800
        """
        return _polars().DataFrame(self._trace())

    def __repr__(self) -> str:
        s = self.summary
        return f"Result({s.get('vehicle')!r}, {s.get('cycle')!r}, {s.get('strategy')!r}, cost_per_100km={s.get('cost_per_100km')})"


class CompareResult:
    """``hess compare``: ``summary`` (its JSON) and ``trace`` (strategy label → trace).

    Examples
    --------
    >>> c = hess.compare("sedan", sc="109s1p", strategies="battery-only,constant-split=0.3")
    >>> [row["strategy"] for row in c.summary["rows"]]
    ['battery-only', 'constant-split=0.3']
    """

    __slots__ = ("summary", "trace")

    def __init__(self, summary: Dict[str, Any], traces: Optional[List[Trace]]):
        self.summary = summary
        self.trace: Optional[Dict[str, Trace]] = (
            None if traces is None else {row["strategy"]: t for row, t in zip(summary["rows"], traces)}
        )

    def to_pandas(self) -> Any:
        """The comparison table as a pandas DataFrame, one row per strategy (the index).

        Returns
        -------
        pandas.DataFrame

        Raises
        ------
        ImportError
            pandas is not installed (the ``hess[pandas]`` extra).

        Examples
        --------
        >>> c = hess.compare("sedan", sc="109s1p", strategies="battery-only,constant-split=0.3")
        >>> list(c.to_pandas().index)
        ['battery-only', 'constant-split=0.3']
        """
        return _pandas().DataFrame(self.summary["rows"]).set_index("strategy")

    def to_polars(self) -> Any:
        """The comparison table as a polars DataFrame, one row per strategy (a column).

        Returns
        -------
        polars.DataFrame

        Raises
        ------
        ImportError
            polars is not installed (the ``hess[polars]`` extra).

        Examples
        --------
        >>> c = hess.compare("sedan", sc="109s1p", strategies="battery-only,constant-split=0.3")
        >>> c.to_polars()["strategy"].to_list()  # doctest: +SKIP
        ['battery-only', 'constant-split=0.3']
        """
        return _polars().from_dicts(self.summary["rows"], infer_schema_length=None)


class SizeResult:
    """``hess size``: ``summary`` (the scenario object of its JSON list).

    Examples
    --------
    >>> r = hess.size("sedan", out="results/size")  # doctest: +SKIP
    >>> r.summary["candidates_total"]  # doctest: +SKIP
    21
    """

    __slots__ = ("summary",)

    def __init__(self, summary: Dict[str, Any]):
        self.summary = summary

    def to_pandas(self) -> Any:
        """One row per candidate pack, as a pandas DataFrame.

        Returns
        -------
        pandas.DataFrame

        Raises
        ------
        ImportError
            pandas is not installed (the ``hess[pandas]`` extra).

        Examples
        --------
        >>> hess.size("sedan").to_pandas()  # doctest: +SKIP
        """
        return _pandas().DataFrame(self.summary["candidates"])

    def to_polars(self) -> Any:
        """One row per candidate pack, as a polars DataFrame.

        Returns
        -------
        polars.DataFrame

        Raises
        ------
        ImportError
            polars is not installed (the ``hess[polars]`` extra).

        Examples
        --------
        >>> hess.size("sedan").to_polars()  # doctest: +SKIP
        """
        return _polars().from_dicts(self.summary["candidates"], infer_schema_length=None)


class FeasibilityResult:
    """``hess feasibility``: ``summary`` (its JSON).

    Examples
    --------
    >>> r = hess.feasibility("sedan", era="2026")  # doctest: +SKIP
    >>> r.to_pandas()  # doctest: +SKIP
    """

    __slots__ = ("summary",)

    def __init__(self, summary: Dict[str, Any]):
        self.summary = summary

    def to_pandas(self) -> Any:
        """One row per scenario and era (nested scores as dotted columns), as pandas.

        Returns
        -------
        pandas.DataFrame

        Raises
        ------
        ImportError
            pandas is not installed (the ``hess[pandas]`` extra).

        Examples
        --------
        >>> hess.feasibility("sedan", era="2026").to_pandas()  # doctest: +SKIP
        """
        return _pandas().json_normalize(self.summary["rows"])

    def to_polars(self) -> Any:
        """One row per scenario and era (nested scores as dotted columns), as polars.

        Returns
        -------
        polars.DataFrame

        Raises
        ------
        ImportError
            polars is not installed (the ``hess[polars]`` extra).

        Examples
        --------
        >>> hess.feasibility("sedan", era="2026").to_polars()  # doctest: +SKIP
        """
        return _polars().json_normalize(self.summary["rows"], separator=".", infer_schema_length=None)


def _cycle(c: Optional[Union[Cycle, PathLike]]) -> Optional["_hess.Cycle"]:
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


# The parameters most commands share, in their docstrings' words.
_VEHICLE = """vehicle : Vehicle or str
        A :class:`Vehicle`, or a built-in preset name."""
_CYCLE = """cycle : Cycle or str or os.PathLike, optional
        A :class:`Cycle`, a built-in cycle name or a CSV path; default: the vehicle's
        ``default_cycle``."""
_SC = """sc : str, optional
        Supercapacitor pack as ``<series>s<parallel>p`` (``"109s1p"``); default: none
        (battery only)."""
_ERA = """era : str, optional
        Price era (``"2026"``, ``"2030"``, ``"2030+"``); default: the preset's default era."""
_PROGRESS = """progress : callable, optional
        ``progress(done, total)``, called on the calling thread when the count moves; an
        exception from it stops the call and is raised."""


def _deprecated_soc0(soc0: Optional[float], soc_sc0: float) -> float:
    """``soc0=`` (the old name, issue 23: one name per concept) with a DeprecationWarning."""
    if soc0 is None:
        return soc_sc0
    import warnings

    warnings.warn("soc0= is deprecated; use soc_sc0= (the same value)", DeprecationWarning, stacklevel=3)
    return soc0


def simulate(
    vehicle: Union[Vehicle, str],
    cycle: Optional[Union[Cycle, PathLike]] = None,
    sc: Optional[str] = None,
    strategy: str = "battery-only",
    era: Optional[str] = None,
    soc_sc0: float = 0.75,
    trace: bool = True,
    allow_foreign_policy: bool = False,
) -> Result:
    return Result(
        *_hess.simulate(
            _vehicle(vehicle), _cycle(cycle), sc, strategy, era, soc_sc0, trace, allow_foreign_policy
        )
    )


simulate.__doc__ = f"""``hess simulate``: one vehicle on one cycle with an energy-management strategy.

    Parameters
    ----------
    {_VEHICLE}
    {_CYCLE}
    {_SC}
    strategy : str, default ``"battery-only"``
        ``battery-only | constant-split=F | rules=FILE | mpc[=H] | policy=BLOB[:f32|:int] | dp``
        (F: the SC's share of the demand, 0-1; H: horizon, steps of 1 s).
    {_ERA}
    soc_sc0 : float, default 0.75
        Initial SC state of charge, a fraction (0-1).
    trace : bool, default True
        Return the per-step trace (False: the summary only, less memory).
    allow_foreign_policy : bool, default False
        Fly a policy trained for another vehicle, SC pack or DC/DC rating anyway (else
        InputError); ``summary["warnings"]`` then names the mismatch.

    Returns
    -------
    Result
        ``summary``: ``hess simulate --json`` (costs in CNY, ``cost_per_100km`` in CNY/100 km,
        energies in kWh, ...); ``trace``: one array per quantity, or None.

    Raises
    ------
    InputError
        Bad name, strategy, pack, era or value (the CLI's message).
    InfeasibleError
        The vehicle cannot follow the cycle within its limits.

    Examples
    --------
    >>> r = hess.simulate("sedan", "cltc_p", sc="109s1p", strategy="constant-split=0.3")
    >>> r.summary["strategy"], r.trace["soc_sc"].shape
    ('constant-split=0.3', (1800,))
    """


def dp(
    vehicle: Union[Vehicle, str],
    cycle: Optional[Union[Cycle, PathLike]] = None,
    sc: Optional[str] = None,
    era: Optional[str] = None,
    soc_sc0: float = 0.75,
    trace: bool = True,
    progress: Optional[Progress] = None,
    shortfall: str = "auto",
    *,
    soc0: Optional[float] = None,
) -> Result:
    soc_sc0 = _deprecated_soc0(soc0, soc_sc0)
    return Result(*_hess.dp(_vehicle(vehicle), _cycle(cycle), sc, era, soc_sc0, trace, progress, shortfall))


dp.__doc__ = f"""``hess dp``: the dynamic-programming optimum of the SC split, re-simulated.

    Parameters
    ----------
    {_VEHICLE}
    {_CYCLE}
    sc : str
        Supercapacitor pack as ``<series>s<parallel>p`` (``"109s1p"``); required.
    {_ERA}
    soc_sc0 : float, default 0.75
        Initial (and final) SC state of charge, a fraction (0-1).
    trace : bool, default True
        Return the optimum's per-step trace.
    {_PROGRESS}
    shortfall : {{"auto", "off", "on"}}, default ``"auto"``
        ``hess dp --shortfall``: ``"auto"`` minimises the unserved energy where the power
        limits cannot be met, ``"off"`` refuses such a cycle, ``"on"`` always uses that mode.
    soc0 : float, optional
        The old name of ``soc_sc0`` (keyword only), deprecated: a ``DeprecationWarning``, and
        removed in the next release.

    Returns
    -------
    Result
        ``summary``: ``hess dp --json``; ``trace``: the optimum's trace, or None.

    Raises
    ------
    InputError
        No ``sc``, bad name, pack, era, ``shortfall`` or value.
    InfeasibleError
        No feasible trajectory (``shortfall="off"`` and the limits cannot be met).

    Examples
    --------
    >>> r = hess.dp("sedan", "cltc_p", sc="109s1p", trace=False)  # doctest: +SKIP
    >>> r.summary["cost_per_100km"]  # doctest: +SKIP
    """


def compare(
    vehicle: Union[Vehicle, str],
    cycle: Optional[Union[Cycle, PathLike]] = None,
    sc: Optional[str] = None,
    strategies: str = _hess.DEFAULT_STRATEGIES,
    era: Optional[str] = None,
    soc_sc0: float = 0.75,
    trace: bool = True,
    progress: Optional[Progress] = None,
    allow_foreign_policy: bool = False,
    *,
    soc0: Optional[float] = None,
) -> CompareResult:
    soc_sc0 = _deprecated_soc0(soc0, soc_sc0)
    return CompareResult(
        *_hess.compare(
            _vehicle(vehicle),
            _cycle(cycle),
            sc,
            strategies,
            era,
            soc_sc0,
            trace,
            progress,
            allow_foreign_policy,
        )
    )


compare.__doc__ = f"""``hess compare``: strategies on one scenario, with their gaps to the DP optimum.

    Parameters
    ----------
    {_VEHICLE}
    {_CYCLE}
    {_SC}
    strategies : str, default ``{_hess.DEFAULT_STRATEGIES!r}``
        Comma-separated strategies (as ``simulate(strategy=...)``).
    {_ERA}
    soc_sc0 : float, default 0.75
        Initial SC state of charge, a fraction (0-1).
    trace : bool, default True
        Return each strategy's trace.
    {_PROGRESS}
    allow_foreign_policy : bool, default False
        Fly a policy trained for another vehicle, SC pack or DC/DC rating anyway (else
        InputError); ``summary["warnings"]`` then names the mismatch.
    soc0 : float, optional
        The old name of ``soc_sc0`` (keyword only), deprecated: a ``DeprecationWarning``, and
        removed in the next release.

    Returns
    -------
    CompareResult
        ``summary``: ``hess compare --json`` (``rows``, one per strategy); ``trace``: strategy
        label → trace, or None.

    Raises
    ------
    InputError
        Bad strategy list, name, pack, era or value.
    InfeasibleError
        The vehicle cannot follow the cycle.

    Examples
    --------
    >>> c = hess.compare("sedan", sc="109s1p", strategies="battery-only,constant-split=0.3")
    >>> list(c.trace)
    ['battery-only', 'constant-split=0.3']
    """


def sil(
    vehicle: Union[Vehicle, str],
    cycle: Optional[Union[Cycle, PathLike]] = None,
    sc: Optional[str] = None,
    *,
    weights: PathLike,
    era: Optional[str] = None,
    path: str = "f32",
    soc_sc0: float = 0.75,
    trace: bool = True,
    allow_foreign_policy: bool = False,
) -> Result:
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


sil.__doc__ = f"""``hess sil``: the on-board controller (a weights blob) in the loop with the plant.

    Parameters
    ----------
    {_VEHICLE}
    {_CYCLE}
    sc : str, optional
        Supercapacitor pack as ``<series>s<parallel>p``; default: the paper's size for the
        vehicle.
    weights : str or os.PathLike
        The controller's weights blob (keyword only).
    {_ERA}
    path : {{"f32", "int"}}, default ``"f32"``
        The actor's arithmetic: float32 or the integer path of the firmware.
    soc_sc0 : float, default 0.75
        Initial SC state of charge, a fraction (0-1).
    trace : bool, default True
        Return the per-step trace.
    allow_foreign_policy : bool, default False
        Fly a blob trained for another vehicle, SC pack or DC/DC rating anyway (else
        InputError); ``summary["warnings"]`` then names the mismatch.

    Returns
    -------
    Result
        ``summary``: ``hess sil --json; ``trace``; ``stats``: the controller's (steps, time
        per step, ...).

    Raises
    ------
    InputError
        Unreadable or bad weights, bad ``path``, name, pack or era.
    InfeasibleError
        The vehicle cannot follow the cycle.

    Examples
    --------
    >>> r = hess.sil("sedan", weights="firmware-example/weights/placeholder.bin")  # doctest: +SKIP
    >>> r.stats["steps"]  # doctest: +SKIP
    1800
    """


def size(
    vehicle: Union[Vehicle, str],
    cycle: Optional[Union[Cycle, PathLike]] = None,
    out: PathLike = "results/size",
    rule: str = _hess.DEFAULT_RULE,
    era: Optional[str] = None,
    fresh: bool = False,
    progress: Optional[Progress] = None,
) -> SizeResult:
    return SizeResult(
        _hess.size(_vehicle(vehicle), _cycle(cycle), os.fspath(out), rule, era, fresh, progress)
    )


size.__doc__ = f"""``hess size --vehicle``: the DP for every candidate SC pack × initial SoC.

    Each candidate's result is stored under ``out`` as it finishes, so a rerun (after Ctrl-C,
    say) resumes.

    Parameters
    ----------
    {_VEHICLE}
    {_CYCLE}
    out : str or os.PathLike, default ``"results/size"``
        The store directory.
    rule : str, default ``{_hess.DEFAULT_RULE!r}``
        The selection rule (``hess size --rule``).
    {_ERA}
    fresh : bool, default False
        Recompute every candidate instead of resuming.
    progress : callable, optional
        ``progress(done, total)``, counting candidates; an exception from it stops the sweep.

    Returns
    -------
    SizeResult
        ``summary``: the scenario object of ``hess size --json`` (``candidates``, the selected
        pack, ``resumed``, ``computed_now``, ...).

    Raises
    ------
    InputError
        Bad rule, name, era or store directory.
    KeyboardInterrupt
        Ctrl-C (the finished candidates are stored).

    Examples
    --------
    >>> r = hess.size("sedan", out="/tmp/size", progress=lambda d, t: print(d, t))  # doctest: +SKIP
    """


def feasibility(
    vehicle: Union[Vehicle, str],
    cycle: Optional[Union[Cycle, PathLike]] = None,
    sc: Optional[str] = None,
    era: str = "all",
    ems: Optional[str] = None,
    policies: Optional[PathLike] = None,
    sizes: str = "paper",
    size_dir: PathLike = "results/size",
    progress: Optional[Progress] = None,
    allow_foreign_policy: bool = False,
) -> FeasibilityResult:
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


feasibility.__doc__ = f"""``hess feasibility --vehicle``: the five scores per era, payback, break-even, verdicts.

    Parameters
    ----------
    {_VEHICLE}
    {_CYCLE}
    {_SC}
    era : str, default ``"all"``
        A price era, or ``"all"``.
    ems : str, optional
        The energy management scored (``hess feasibility --ems``); default: the CLI's.
    policies : str or os.PathLike, optional
        Policy directory for a learned EMS (``--policies``).
    sizes : {{"paper", "selected"}}, default ``"paper"``
        The paper's pack sizes, or the ones :func:`size` selected (read from ``size_dir``).
    size_dir : str or os.PathLike, default ``"results/size"``
        The sizing store for ``sizes="selected"``.
    {_PROGRESS}
    allow_foreign_policy : bool, default False
        Score an EMS policy trained for another vehicle, SC pack or DC/DC rating anyway (else
        InputError); ``summary["warnings"]`` and the row's ``ems_note`` then name it.

    Returns
    -------
    FeasibilityResult
        ``summary``: ``hess feasibility --json``.

    Raises
    ------
    InputError
        Bad ``ems``, ``sizes``, era, name or policy directory.
    InfeasibleError
        A scenario that cannot be driven.

    Examples
    --------
    >>> hess.feasibility("sedan", era="2026").to_pandas()  # doctest: +SKIP
    """


def study_run(
    file: PathLike,
    out: PathLike,
    shard: Optional[str] = None,
    shards: Optional[int] = None,
    progress: Optional[Progress] = None,
) -> Dict[str, Any]:
    """``hess study run FILE --out DIR [--shard K/N]``: one shard's units into a study directory.

    Parameters
    ----------
    file : str or os.PathLike
        The study file (TOML).
    out : str or os.PathLike
        The shared study directory.
    shard : str, optional
        ``"K/N"``: the K-th of N shards (1-based); default: from SLURM_ARRAY_TASK_* or
        JOB_COMPLETION_INDEX, else every unit.
    shards : int, optional
        N, when ``shard`` is taken from the environment.
    progress : callable, optional
        ``progress(done, total)``, counting units.

    Returns
    -------
    dict
        The run report (``hess study run --json``).

    Raises
    ------
    InputError
        Bad study file, shard or directory.
    KeyboardInterrupt
        Ctrl-C (the finished units are stored).

    Examples
    --------
    >>> hess.study_run("studies/x.toml", "/tmp/x", shard="1/4")  # doctest: +SKIP
    """
    return _hess.study_run(os.fspath(file), os.fspath(out), shard, shards, progress)


def study_merge(dir: PathLike, out: Optional[PathLike] = None, shards: Optional[int] = None) -> Dict[str, Any]:
    """``hess study merge DIR``: check every unit of a study directory, write the report.

    Parameters
    ----------
    dir : str or os.PathLike
        The study directory :func:`study_run` wrote.
    out : str or os.PathLike, optional
        The report's path (default ``DIR/report``).
    shards : int, optional
        The number of shards expected.

    Returns
    -------
    dict
        The merged report (``hess study merge --json``).

    Raises
    ------
    InputError
        Missing or inconsistent units, bad directory.

    Examples
    --------
    >>> hess.study_merge("/tmp/x")  # doctest: +SKIP
    """
    return _hess.study_merge(os.fspath(dir), None if out is None else os.fspath(out), shards)
