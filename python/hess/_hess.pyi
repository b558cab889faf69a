# Type stub of the Rust extension (python/src/lib.rs); the public API is hess/__init__.py.
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str
DEFAULT_RULE: str
DEFAULT_STRATEGIES: str
BUILTIN_POLICIES: List[str]

Trace = Dict[str, npt.NDArray[Any]]
Progress = Optional[Callable[[int, int], Any]]

class HessError(Exception): ...
class InputError(HessError): ...
class InfeasibleError(HessError): ...

class Vehicle:
    @staticmethod
    def load(name_or_path: str, overrides: Optional[Dict[str, Any]] = None) -> Vehicle: ...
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

class Cycle:
    @staticmethod
    def load(name_or_path: str) -> Cycle: ...
    @staticmethod
    def builtin(name: str) -> Cycle: ...
    @staticmethod
    def from_csv(path: str) -> Cycle: ...
    @staticmethod
    def from_arrays(
        speed_kmh: npt.NDArray[np.float64],
        grade_pct: Optional[npt.NDArray[np.float64]] = None,
        payload_kg: Optional[npt.NDArray[np.float64]] = None,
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
    def time_s(self) -> npt.NDArray[np.float64]: ...
    @property
    def speed_kmh(self) -> npt.NDArray[np.float64]: ...
    @property
    def grade_pct(self) -> npt.NDArray[np.float64]: ...
    @property
    def payload_kg(self) -> npt.NDArray[np.float64]: ...
    def stats(self) -> Dict[str, Any]: ...

def simulate(
    vehicle: Vehicle,
    cycle: Optional[Cycle] = None,
    sc: Optional[str] = None,
    strategy: str = "battery-only",
    era: Optional[str] = None,
    soc_sc0: float = 0.75,
    trace: bool = True,
    allow_foreign_policy: bool = False,
) -> Tuple[Dict[str, Any], Optional[Trace]]: ...
def dp(
    vehicle: Vehicle,
    cycle: Optional[Cycle] = None,
    sc: Optional[str] = None,
    era: Optional[str] = None,
    soc0: float = 0.75,
    trace: bool = True,
    progress: Progress = None,
    shortfall: str = "auto",
) -> Tuple[Dict[str, Any], Optional[Trace]]: ...
def compare(
    vehicle: Vehicle,
    cycle: Optional[Cycle] = None,
    sc: Optional[str] = None,
    strategies: str = ...,
    era: Optional[str] = None,
    soc0: float = 0.75,
    trace: bool = True,
    progress: Progress = None,
    allow_foreign_policy: bool = False,
) -> Tuple[Dict[str, Any], Optional[List[Trace]]]: ...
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
) -> Tuple[Dict[str, Any], Optional[Trace], Dict[str, Any]]: ...
def size(
    vehicle: Vehicle,
    cycle: Optional[Cycle] = None,
    out: str = "results/size",
    rule: str = ...,
    era: Optional[str] = None,
    fresh: bool = False,
    progress: Progress = None,
) -> Dict[str, Any]: ...
def feasibility(
    vehicle: Vehicle,
    cycle: Optional[Cycle] = None,
    sc: Optional[str] = None,
    era: str = "all",
    ems: Optional[str] = None,
    policies: Optional[str] = None,
    sizes: str = "paper",
    size_dir: str = "results/size",
    progress: Progress = None,
    allow_foreign_policy: bool = False,
) -> Dict[str, Any]: ...
def study_run(
    file: str,
    out: str,
    shard: Optional[str] = None,
    shards: Optional[int] = None,
    progress: Progress = None,
) -> Dict[str, Any]: ...
def study_merge(dir: str, out: Optional[str] = None, shards: Optional[int] = None) -> Dict[str, Any]: ...
def _bench_simulate_rust(vehicle: Vehicle, cycle: Cycle, n: int, trace: bool = True) -> float: ...
