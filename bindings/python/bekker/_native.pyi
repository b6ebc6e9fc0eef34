# Type stub of the Rust extension module; checked against it by `mypy.stubtest` in `make lint`.
import numpy as np
import numpy.typing as npt

__all__ = [
    "CONVERGED_QUADRATURE_POINTS",
    "FAST_QUADRATURE_POINTS",
    "__version__",
    "soil_parameters",
    "soil_presets",
    "solve_sinkage",
    "wheel_forces",
]
__version__: str
FAST_QUADRATURE_POINTS: int
CONVERGED_QUADRATURE_POINTS: int

_F64 = npt.NDArray[np.float64]
_Columns = list[_F64]

def wheel_forces(
    sinkage_m: _F64,
    slip: _F64,
    radius_m: float,
    width_m: float,
    soil_json: str,
    quadrature_points: int,
) -> _Columns: ...
def solve_sinkage(
    load_n: _F64,
    slip: _F64,
    radius_m: float,
    width_m: float,
    soil_json: str,
    quadrature_points: int,
    nan_on_failure: bool,
) -> tuple[_F64, _Columns]: ...
def soil_presets() -> list[str]: ...
def soil_parameters(soil_json: str) -> dict[str, float]: ...
