# Type stub of the Rust extension module; checked against it by `mypy.stubtest` in `make lint`.
from typing import Any, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Self

__all__ = [
    "CONVERGED_QUADRATURE_POINTS",
    "FAST_QUADRATURE_POINTS",
    "Env",
    "Policy",
    "VecEnv",
    "__version__",
    "builtin_scenarios",
    "controller_json",
    "controller_names",
    "evaluate",
    "rollout",
    "scenario_json",
    "soil_parameters_json",
    "soil_presets",
    "solve_sinkage",
    "validate_scenario_json",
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
def soil_parameters_json(soil_json: str) -> str: ...
def scenario_json(name: str, overrides_json: str = "{}") -> str: ...
def validate_scenario_json(text: str) -> str: ...
def builtin_scenarios() -> list[str]: ...

@final
class Env:
    def __new__(cls, scenario_json: str, base_controller_json: str | None = None) -> Self: ...
    def reset(self, seed: int | None = None) -> tuple[npt.NDArray[np.float32], dict[str, Any]]: ...
    def step(
        self, action: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]: ...
    def observation_spec(self) -> list[dict[str, Any]]: ...
    def action_spec(self) -> list[dict[str, Any]]: ...
    def scenario_json(self) -> str: ...
    def episode_scenario_json(self) -> str: ...
    @property
    def control_dt(self) -> float: ...
    def terrain_heights(self, xs: list[float]) -> list[float]: ...
    def axle_positions(self) -> list[list[float]]: ...

@final
class VecEnv:
    def __new__(
        cls,
        scenario_json: str,
        num_envs: int,
        num_threads: int = 0,
        autoreset_mode: str = "next-step",
        base_controller_json: str | None = None,
    ) -> Self: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def num_threads(self) -> int: ...
    def reset(
        self, seed: int | None = None, mask: npt.NDArray[np.bool_] | None = None
    ) -> npt.NDArray[np.float32]: ...
    def step(
        self, actions: npt.NDArray[np.float64]
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
    ]: ...
    def observations(self) -> npt.NDArray[np.float32]: ...
    def infos(self) -> dict[str, Any]: ...
    def observation_spec(self) -> list[dict[str, Any]]: ...
    def action_spec(self) -> list[dict[str, Any]]: ...
    @property
    def control_dt(self) -> float: ...

def controller_json(spec: str) -> str: ...
def controller_names() -> list[str]: ...
def rollout(
    scenario_json: str, controller_json: str, seed: int
) -> tuple[dict[str, npt.NDArray[np.float64]], dict[str, Any]]: ...
def evaluate(
    scenario_json: str, controller_json: str, seeds: list[int], num_threads: int = 0
) -> list[dict[str, Any]]: ...

@final
class Policy:
    def __new__(cls, controller_json: str) -> Self: ...
    def config_json(self) -> str: ...
    def reset(self) -> None: ...
    def act(self, env: Env, observation: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]: ...
    def act_batch(
        self, env: VecEnv, observations: npt.NDArray[np.float32]
    ) -> npt.NDArray[np.float64]: ...
