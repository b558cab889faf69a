# Type stub of the Rust extension (python/src/lib.rs); the public API is hess/__init__.py
# (implemented in hess/_api.py). Checked against the built extension by mypy.stubtest
# (python/tests/test_pythonic.py; what stubtest cannot see: python/tests/stubtest-allowlist.txt).
from typing import Any, Callable, Dict, List, Optional, Tuple, final

import numpy as np
import numpy.typing as npt

# pyo3 lists what the module adds
__all__ = [
    "HessError",
    "InputError",
    "InfeasibleError",
    "__version__",
    "DEFAULT_RULE",
    "DEFAULT_STRATEGIES",
    "BUILTIN_POLICIES",
    "Vehicle",
    "Cycle",
    "simulate",
    "dp",
    "compare",
    "sil",
    "size",
    "feasibility",
    "study_run",
    "study_merge",
    "_bench_simulate_rust",
    "_vehicle_from_state",
    "_cycle_from_state",
]

__version__: str
DEFAULT_RULE: str
DEFAULT_STRATEGIES: str
BUILTIN_POLICIES: List[str]

_Trace = Dict[str, npt.NDArray[Any]]
_Progress = Optional[Callable[[int, int], Any]]
_F64 = npt.NDArray[np.float64]

class HessError(Exception): ...
class InputError(HessError): ...
class InfeasibleError(HessError): ...

# pyo3 classes without the `subclass` option cannot be subclassed

@final
class Vehicle:
    @staticmethod
    def load(name_or_path: str, overrides: Optional[Dict[str, Any]] = None) -> Vehicle: ...
    @staticmethod
    def from_toml_str(
        text: str, label: str = "<string>", overrides: Optional[Dict[str, Any]] = None
    ) -> Vehicle: ...
    @staticmethod
    def builtin_names() -> List[str]: ...
    @property
    def name(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def default_cycle(self) -> str: ...
    def to_dict(self) -> Dict[str, Any]: ...
    def to_toml(self) -> str: ...
    def __reduce__(self) -> Tuple[Callable[[str, str], Vehicle], Tuple[str, str]]: ...

@final
class Cycle:
    @staticmethod
    def load(name_or_path: str) -> Cycle: ...
    @staticmethod
    def builtin(name: str) -> Cycle: ...
    @staticmethod
    def from_csv(path: str) -> Cycle: ...
    @staticmethod
    def from_arrays(
        speed_kmh: _F64,
        grade_pct: Optional[_F64] = None,
        payload_kg: Optional[_F64] = None,
        name: str = "arrays",
    ) -> Cycle: ...
    @staticmethod
    def builtin_names() -> List[str]: ...
    @property
    def name(self) -> str: ...
    @property
    def steps(self) -> int: ...
    def __len__(self) -> int: ...
    @property
    def time_s(self) -> _F64: ...
    @property
    def speed_kmh(self) -> _F64: ...
    @property
    def grade_pct(self) -> _F64: ...
    @property
    def payload_kg(self) -> _F64: ...
    def stats(self) -> Dict[str, Any]: ...
    def __reduce__(self) -> Tuple[Callable[..., Cycle], Tuple[Any, ...]]: ...

def simulate(
    vehicle: Vehicle,
    cycle: Optional[Cycle] = None,
    sc: Optional[str] = None,
    strategy: str = "battery-only",
    era: Optional[str] = None,
    soc_sc0: float = 0.75,
    trace: bool = True,
    allow_foreign_policy: bool = False,
) -> Tuple[Dict[str, Any], Optional[_Trace]]: ...
def dp(
    vehicle: Vehicle,
    cycle: Optional[Cycle] = None,
    sc: Optional[str] = None,
    era: Optional[str] = None,
    soc_sc0: float = 0.75,
    trace: bool = True,
    progress: _Progress = None,
    shortfall: str = "auto",
) -> Tuple[Dict[str, Any], Optional[_Trace]]: ...
def compare(
    vehicle: Vehicle,
    cycle: Optional[Cycle] = None,
    sc: Optional[str] = None,
    strategies: str = ...,
    era: Optional[str] = None,
    soc_sc0: float = 0.75,
    trace: bool = True,
    progress: _Progress = None,
    allow_foreign_policy: bool = False,
) -> Tuple[Dict[str, Any], Optional[List[_Trace]]]: ...
def sil(
    vehicle: Vehicle,
    weights: str,
    cycle: Optional[Cycle] = None,
    sc: Optional[str] = None,
    era: Optional[str] = None,
    path: str = "f32",
    soc_sc0: float = 0.75,
    trace: bool = True,
    allow_foreign_policy: bool = False,
) -> Tuple[Dict[str, Any], Optional[_Trace], Dict[str, Any]]: ...
def size(
    vehicle: Vehicle,
    cycle: Optional[Cycle] = None,
    out: str = ...,  # "results/size": pyo3 shows a default it cannot print as `...`
    rule: str = ...,
    era: Optional[str] = None,
    fresh: bool = False,
    progress: _Progress = None,
) -> Dict[str, Any]: ...
def feasibility(
    vehicle: Vehicle,
    cycle: Optional[Cycle] = None,
    sc: Optional[str] = None,
    era: str = "all",
    ems: Optional[str] = None,
    policies: Optional[str] = None,
    sizes: str = "paper",
    size_dir: str = ...,  # "results/size" (as `out` of size)
    progress: _Progress = None,
    allow_foreign_policy: bool = False,
) -> Dict[str, Any]: ...
def study_run(
    file: str,
    out: str,
    shard: Optional[str] = None,
    shards: Optional[int] = None,
    progress: _Progress = None,
) -> Dict[str, Any]: ...
def study_merge(dir: str, out: Optional[str] = None, shards: Optional[int] = None) -> Dict[str, Any]: ...
def _bench_simulate_rust(vehicle: Vehicle, cycle: Cycle, n: int, trace: bool = True) -> float: ...
def _vehicle_from_state(text: str, source: str) -> Vehicle: ...
def _cycle_from_state(
    name: str,
    speed_kmh: _F64,
    grade_pct: _F64,
    payload_kg: _F64,
    kind: str = "generated",
    path: Optional[str] = None,
) -> Cycle: ...
