"""The Wong–Reece rigid-wheel-on-soil model, vectorised over numpy arrays.

Two functions, both broadcasting their array arguments against each other like a numpy ufunc
(scalars in give ``numpy.float64`` scalars out):

- :func:`wheel_forces` — normal force, drawbar pull and soil torque of a wheel at a given sinkage
  and slip ratio (the dynamic problem's contact law);
- :func:`solve_sinkage` — the static single-wheel problem: the sinkage that carries a load at a
  slip.

Conventions (the docs' Physics page, "Wheel–soil model"): slip λ = (rω − v)/(rω) when driving
(λ ∈ [0, 1]) and (rω − v)/v when braking (λ ∈ [−1, 0]); angles from the downward normal at the
axle, positive forward; the normal force along the contact normal, the drawbar pull along the
direction of travel, the soil torque positive when it opposes a forward spin. SI units
throughout.

The ``soil`` argument is a preset name (see :func:`soil_presets`) or a mapping with an optional
``"preset"`` and per-field overrides (see :func:`soil_parameters` for the fields and their units),
e.g. ``{"preset": "regolith-simulant", "cohesion_pa": 600.0}``.

The evaluation runs in Rust with the GIL released, in parallel over the elements.

Example::

    >>> import numpy as np
    >>> from bekker import terramechanics as tm
    >>> sol = tm.solve_sinkage(32.0, np.array([0.1, 0.3]), radius_m=0.1, width_m=0.1)
    >>> np.round(sol.sinkage_m * 1e3, 2)
    array([14.92, 15.03])
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any, NamedTuple, Union

import numpy as np
import numpy.typing as npt

from bekker import _native
from bekker.errors import ConfigError, InputError

__all__ = [
    "CONVERGED_QUADRATURE_POINTS",
    "FAST_QUADRATURE_POINTS",
    "StaticSolution",
    "WheelForces",
    "soil_parameters",
    "soil_presets",
    "solve_sinkage",
    "wheel_forces",
]

#: Gauss–Legendre points per contact segment of the simulator's fast path (the default here).
FAST_QUADRATURE_POINTS: int = _native.FAST_QUADRATURE_POINTS
#: Points per segment of the converged reference evaluation.
CONVERGED_QUADRATURE_POINTS: int = _native.CONVERGED_QUADRATURE_POINTS

SoilLike = Union[str, Mapping[str, Any]]
ArrayLike = npt.ArrayLike
# A result field: an array of the broadcast shape, or a numpy scalar when every input was a scalar.
Field = Union[npt.NDArray[np.float64], np.float64]


class WheelForces(NamedTuple):
    """Forces and contact angles of a wheel on the soil (arrays of the broadcast shape)."""

    normal_force_n: Field
    """Normal load W carried by the soil, along the contact normal (N)."""
    drawbar_pull_n: Field
    """Drawbar pull DP along the direction of travel (N)."""
    soil_torque_nm: Field
    """Soil torque T about the axle, positive opposing a forward spin (N·m)."""
    entry_angle_rad: Field
    """Entry angle θ1 = acos(1 − z/r) (rad)."""
    exit_angle_rad: Field
    """Exit angle θ2 ≤ 0 (rad); 0 unless the soil's ``rebound_ratio`` is set."""
    peak_stress_angle_rad: Field
    """Angle of peak normal stress θm = (a0 + a1 λ) θ1 (rad)."""


class StaticSolution(NamedTuple):
    """The sinkage that carries a load at a slip, and the forces there."""

    sinkage_m: Field
    """Sinkage z below the undeformed surface (m)."""
    normal_force_n: Field
    """Normal load carried, equal to the requested load to solver tolerance (N)."""
    drawbar_pull_n: Field
    """Drawbar pull DP (N)."""
    soil_torque_nm: Field
    """Soil torque T, positive opposing a forward spin (N·m)."""
    entry_angle_rad: Field
    """Entry angle θ1 (rad)."""
    exit_angle_rad: Field
    """Exit angle θ2 (rad)."""
    peak_stress_angle_rad: Field
    """Angle of peak normal stress θm (rad)."""


def soil_presets() -> tuple[str, ...]:
    """The names of the built-in soil presets; the first is the default."""
    return tuple(_native.soil_presets())


def soil_parameters(soil: SoilLike = "lunar-nominal") -> dict[str, float]:
    """The resolved, validated parameters of ``soil``.

    Fields: ``sinkage_exponent`` n (–), ``k_c`` (N/m^(n+1)), ``k_phi`` (N/m^(n+2)),
    ``cohesion_pa`` (Pa), ``friction_angle_deg`` (deg), ``shear_modulus_m`` K (m), ``a0``, ``a1``
    (–), ``rebound_ratio`` κ (–), ``reload_stiffness_pa_m`` k_e (Pa/m; used only with
    ``rover.ruts`` and slip-sinkage), ``slip_sinkage_exponent`` n₁ (–; the exponent at slip λ
    is n + n₁|λ|, 0 is off).

    Raises:
        ConfigError: an unknown preset or field, or a value out of its range.
    """
    params: dict[str, float] = json.loads(_native.soil_parameters_json(_soil_json(soil)))
    return params


def wheel_forces(
    sinkage_m: ArrayLike,
    slip: ArrayLike,
    *,
    radius_m: float = 0.15,
    width_m: float = 0.15,
    soil: SoilLike = "lunar-nominal",
    quadrature_points: int = FAST_QUADRATURE_POINTS,
) -> WheelForces:
    """Wong–Reece forces of a rigid wheel at sinkage ``sinkage_m`` and slip ratio ``slip``.

    Args:
        sinkage_m: sinkage z (m), in [0, radius_m].
        slip: slip ratio λ, in [−1, 1].
        radius_m: wheel radius r (m); default 0.15.
        width_m: wheel width b (m); default 0.15.
        soil: a preset name or a mapping of a preset and overrides; default ``"lunar-nominal"``.
        quadrature_points: Gauss–Legendre points on each side of θm; default 8 (the simulator's
            fast path, within 1% of :data:`CONVERGED_QUADRATURE_POINTS`).

    Returns:
        :class:`WheelForces` with arrays of the broadcast shape of ``sinkage_m`` and ``slip``.

    Raises:
        InputError: arguments that do not broadcast, are not real numbers, are NaN or inf, or lie
            outside the model's domain (the message names the argument and the flat index).
        ConfigError: a bad wheel dimension, soil, or ``quadrature_points``.
    """
    (z, s), shape = _broadcast(("sinkage_m", sinkage_m), ("slip", slip))
    columns = _native.wheel_forces(
        z,
        s,
        _float("radius_m", radius_m),
        _float("width_m", width_m),
        _soil_json(soil),
        _points(quadrature_points),
    )
    return WheelForces(*(_shaped(c, shape) for c in columns))


def solve_sinkage(
    load_n: ArrayLike,
    slip: ArrayLike,
    *,
    radius_m: float = 0.15,
    width_m: float = 0.15,
    soil: SoilLike = "lunar-nominal",
    quadrature_points: int = FAST_QUADRATURE_POINTS,
    on_error: str = "raise",
) -> StaticSolution:
    """Solves the static single-wheel problem: the sinkage that carries ``load_n`` at ``slip``.

    A bracketed root find (Brent) on [0, r]. When no sinkage below the wheel radius carries the load
    (the soil gives out before the axle reaches the surface), ``on_error="raise"`` raises
    :class:`~bekker.errors.NoSolutionError` naming the element, and ``on_error="nan"`` returns NaN
    for that element.

    Args:
        load_n: vertical load W (N), ≥ 0.
        slip: slip ratio λ, in [−1, 1].
        radius_m, width_m, soil, quadrature_points: as in :func:`wheel_forces`.
        on_error: ``"raise"`` (default) or ``"nan"``.

    Returns:
        :class:`StaticSolution` with arrays of the broadcast shape of ``load_n`` and ``slip``.

    Raises:
        InputError: as in :func:`wheel_forces`; a negative load.
        NoSolutionError: a load above the soil's capacity, with ``on_error="raise"``.
        ConfigError: a bad wheel dimension, soil, or ``quadrature_points``.
    """
    if on_error not in ("raise", "nan"):
        raise InputError(f"`on_error` must be 'raise' or 'nan', not {on_error!r}")
    (w, s), shape = _broadcast(("load_n", load_n), ("slip", slip))
    sinkage, columns = _native.solve_sinkage(
        w,
        s,
        _float("radius_m", radius_m),
        _float("width_m", width_m),
        _soil_json(soil),
        _points(quadrature_points),
        on_error == "nan",
    )
    return StaticSolution(_shaped(sinkage, shape), *(_shaped(c, shape) for c in columns))


def _as_float64(name: str, value: ArrayLike) -> npt.NDArray[np.float64]:
    if np.iscomplexobj(value):
        raise InputError(f"`{name}` must be real, got a complex value")
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"`{name}` must be real numbers convertible to float64: {exc}") from None
    return array


def _broadcast(
    *named: tuple[str, ArrayLike],
) -> tuple[list[npt.NDArray[np.float64]], tuple[int, ...]]:
    arrays = [_as_float64(name, value) for name, value in named]
    try:
        shape = np.broadcast_shapes(*(a.shape for a in arrays))
    except ValueError:
        pairs = zip(named, arrays, strict=True)
        shapes = " and ".join(f"`{name}` of shape {a.shape}" for (name, _), a in pairs)
        raise InputError(f"{shapes} do not broadcast together") from None
    flat = [np.ascontiguousarray(np.broadcast_to(a, shape)).reshape(-1) for a in arrays]
    return flat, shape


def _shaped(column: npt.NDArray[np.float64], shape: tuple[int, ...]) -> Field:
    out = column.reshape(shape)
    return out[()] if shape == () else out


def _float(name: str, value: float) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(f"`{name}` must be a real number, got {value!r}") from None


def _points(value: int) -> int:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, np.integer))
        or not 1 <= value <= 4096
    ):
        raise InputError(f"`quadrature_points` must be an integer in [1, 4096], got {value!r}")
    return int(value)


def _soil_json(soil: SoilLike) -> str:
    if isinstance(soil, str):
        return json.dumps(soil)
    if isinstance(soil, Mapping):
        try:
            return json.dumps(dict(soil), allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"`soil` must map field names to finite numbers: {exc}") from None
    raise InputError(f"`soil` must be a preset name or a mapping, got {type(soil).__name__}")
