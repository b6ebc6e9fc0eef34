"""bekker.terramechanics from Python: the reference table, broadcasting, errors, invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bekker
from bekker import terramechanics as tm
from conftest import REFERENCE_TABLE

REF_WHEEL = {"radius_m": 0.1, "width_m": 0.1}


@pytest.mark.parametrize("points", [tm.FAST_QUADRATURE_POINTS, tm.CONVERGED_QUADRATURE_POINTS])
def test_spec_reference_table_within_half_a_percent(points: int) -> None:
    slips = np.array([row[0] for row in REFERENCE_TABLE])
    sol = tm.solve_sinkage(32.0, slips, quadrature_points=points, **REF_WHEEL)
    for i, (_, z_mm, dp, torque) in enumerate(REFERENCE_TABLE):
        assert sol.sinkage_m[i] * 1e3 == pytest.approx(z_mm, rel=0.005)
        assert sol.drawbar_pull_n[i] == pytest.approx(dp, rel=0.005)
        assert sol.soil_torque_nm[i] == pytest.approx(torque, rel=0.005)
    np.testing.assert_allclose(sol.normal_force_n, 32.0, rtol=1e-10)


def test_forces_at_the_solved_sinkage_agree_with_the_static_solution() -> None:
    sol = tm.solve_sinkage(32.0, 0.3, **REF_WHEEL)
    forces = tm.wheel_forces(sol.sinkage_m, 0.3, **REF_WHEEL)
    assert forces.normal_force_n == pytest.approx(32.0, rel=1e-10)
    assert forces.drawbar_pull_n == pytest.approx(sol.drawbar_pull_n, rel=1e-12)
    # theta1 = acos(1 - z/r) by definition.
    assert forces.entry_angle_rad == pytest.approx(math.acos(1 - sol.sinkage_m / 0.1), rel=1e-12)


def test_broadcasting_follows_numpy() -> None:
    z = np.linspace(0.001, 0.03, 3).reshape(3, 1)
    slip = np.array([-0.5, 0.0, 0.2, 0.9])
    out = tm.wheel_forces(z, slip)
    assert out.normal_force_n.shape == (3, 4)
    assert out.normal_force_n.dtype == np.float64
    # Element (i, j) equals the scalar call.
    one = tm.wheel_forces(float(z[2, 0]), float(slip[1]))
    assert isinstance(one.normal_force_n, np.float64)
    assert out.soil_torque_nm[2, 1] == one.soil_torque_nm
    # Lists and ints are accepted; the outputs are fresh arrays.
    listed = tm.wheel_forces([0.01, 0.02], 0)
    assert listed.drawbar_pull_n.shape == (2,)
    assert tm.wheel_forces(np.empty((0, 2)), 0.1).normal_force_n.shape == (0, 2)


def test_exit_angle_option_adds_rear_contact() -> None:
    plain = tm.wheel_forces(0.02, 0.2)
    rebound = tm.wheel_forces(0.02, 0.2, soil={"rebound_ratio": 0.9})
    assert plain.exit_angle_rad == 0.0
    # theta2 = -acos(1 - kappa z / r)
    assert rebound.exit_angle_rad == pytest.approx(-math.acos(1 - 0.9 * 0.02 / 0.15), rel=1e-12)
    assert rebound.normal_force_n > plain.normal_force_n


def test_soil_presets_and_overrides() -> None:
    assert tm.soil_presets() == ("lunar-nominal", "regolith-simulant")
    params = tm.soil_parameters({"preset": "regolith-simulant", "cohesion_pa": 600})
    assert params["cohesion_pa"] == 600.0
    assert params["friction_angle_deg"] == pytest.approx(37.2)
    assert tm.soil_parameters()["k_phi"] == 820_000.0
    # A locked wheel (slip -1) mobilises the full shear strength c + sigma tan(phi), whatever K is:
    # the simulant's higher c and phi resist more. (At moderate slip its doubled K can make it the
    # weaker of the two.)
    stronger = tm.wheel_forces(0.01, -1.0, soil="regolith-simulant")
    nominal = tm.wheel_forces(0.01, -1.0)
    assert stronger.soil_torque_nm < nominal.soil_torque_nm < 0


def test_on_error_nan_marks_only_the_infeasible_elements() -> None:
    sol = tm.solve_sinkage([30.0, 1e7, 10.0], 0.2, on_error="nan")
    assert np.isnan(sol.sinkage_m[1])
    assert np.isnan(sol.drawbar_pull_n[1])
    assert np.isfinite(sol.sinkage_m[[0, 2]]).all()


def test_zero_load_gives_zero_sinkage() -> None:
    sol = tm.solve_sinkage(0.0, 0.5)
    assert sol.sinkage_m == 0.0
    assert sol.soil_torque_nm == 0.0


# --- bad input: precise exceptions, and the next valid call still works -------------------------


@pytest.mark.parametrize(
    ("call", "exc", "words"),
    [
        (
            lambda: tm.wheel_forces([0.01, 0.02], [0.1, 0.2, 0.3]),
            bekker.InputError,
            ["`sinkage_m` of shape (2,)", "`slip` of shape (3,)", "broadcast"],
        ),
        (
            lambda: tm.wheel_forces([0.01, np.nan], 0.1),
            bekker.InputError,
            ["element 1", "`sinkage`", "finite"],
        ),
        (lambda: tm.wheel_forces(0.01, np.inf), bekker.InputError, ["`slip`"]),
        (lambda: tm.wheel_forces(0.2, 0.1), bekker.InputError, ["`sinkage`", "[0, r]"]),
        (lambda: tm.wheel_forces(0.01, 1.2), bekker.InputError, ["`slip`", "[-1, 1]"]),
        (lambda: tm.wheel_forces("deep", 0.1), bekker.InputError, ["`sinkage_m`", "float64"]),
        (lambda: tm.wheel_forces(0.01, 0.1 + 1j), bekker.InputError, ["`slip`", "complex"]),
        (lambda: tm.solve_sinkage(-3.0, 0.1), bekker.InputError, ["`load`", "non-negative"]),
        (
            lambda: tm.solve_sinkage([1.0, 2.0, 1e7], 0.1),
            bekker.NoSolutionError,
            ["element 2", "10000000", "z = r"],
        ),
        (lambda: tm.solve_sinkage(1.0, 0.1, on_error="ignore"), bekker.InputError, ["on_error"]),
        (
            lambda: tm.wheel_forces(0.01, 0.1, width_m=-0.1),
            bekker.ConfigError,
            ["`wheel.width_m`", "[0.02, 2]"],
        ),
        (
            lambda: tm.wheel_forces(0.01, 0.1, radius_m=math.nan),
            bekker.ConfigError,
            ["`wheel.radius_m`"],
        ),
        (
            lambda: tm.wheel_forces(0.01, 0.1, soil={"friction_angle_deg": 90}),
            bekker.ConfigError,
            ["`soil.friction_angle_deg`", "[0, 50]"],
        ),
        (
            lambda: tm.wheel_forces(0.01, 0.1, soil="mars"),
            bekker.ConfigError,
            ["unknown soil preset", "lunar-nominal"],
        ),
        (
            lambda: tm.wheel_forces(0.01, 0.1, soil={"cohesion": 1.0}),
            bekker.ConfigError,
            ["unknown field `cohesion`"],
        ),
        (
            lambda: tm.wheel_forces(0.01, 0.1, soil={"k_c": math.nan}),
            bekker.ConfigError,
            ["finite"],
        ),
        (
            lambda: tm.wheel_forces(0.01, 0.1, quadrature_points=2000),
            bekker.ConfigError,
            ["quadrature_points"],
        ),
        (
            lambda: tm.wheel_forces(0.01, 0.1, quadrature_points=2.5),
            bekker.InputError,
            ["quadrature_points"],
        ),
    ],
)
def test_bad_input_raises_a_precise_error(call, exc, words) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(exc) as info:
        call()
    assert isinstance(info.value, ValueError)
    for word in words:
        assert word in str(info.value), str(info.value)
    # Nothing is left broken: a valid call right after works.
    assert tm.wheel_forces(0.01, 0.1).normal_force_n > 0


# --- invariants over the operating box (the Rust proptests cover them more densely) -------------

box = {
    "radius_m": st.floats(0.05, 0.5),
    "width_m": st.floats(0.05, 0.5),
    "soil": st.sampled_from(["lunar-nominal", "regolith-simulant"]),
}


@settings(max_examples=60, deadline=None)
@given(
    z_frac=st.lists(st.floats(0.0, 0.5), min_size=1, max_size=20),
    slip=st.floats(-0.9, 0.99),
    **box,
)
def test_outputs_finite_and_load_grows_with_sinkage(
    z_frac: list[float], slip: float, radius_m: float, width_m: float, soil: str
) -> None:
    z = np.sort(np.asarray(z_frac)) * radius_m
    out = tm.wheel_forces(z, slip, radius_m=radius_m, width_m=width_m, soil=soil)
    for field in out:
        assert np.isfinite(field).all()
    w = out.normal_force_n
    distinct = np.diff(z) > 1e-9 * radius_m
    assert (np.diff(w)[distinct] > 0).all()


@settings(max_examples=60, deadline=None)
@given(z_frac=st.floats(0.001, 0.5), extra=st.floats(0.0, 1.0), **box)
def test_braking_beyond_minus_z_over_r_gives_negative_torque(
    z_frac: float, extra: float, radius_m: float, width_m: float, soil: str
) -> None:
    # For lambda < -z/r the shear displacement is <= 0 over the whole contact (see the Rust
    # property test of the same name for the derivation).
    slip = -z_frac - extra * max(0.9 - z_frac, 0.0)
    out = tm.wheel_forces(z_frac * radius_m, slip, radius_m=radius_m, width_m=width_m, soil=soil)
    assert out.soil_torque_nm < 0


def test_batch_call_matches_elementwise_calls_and_is_deterministic() -> None:
    rng = np.random.default_rng(7)
    z = rng.uniform(0, 0.075, 5000)
    slip = rng.uniform(-0.9, 0.99, 5000)
    batch = tm.wheel_forces(z, slip)
    again = tm.wheel_forces(z, slip)
    np.testing.assert_array_equal(batch.drawbar_pull_n, again.drawbar_pull_n)
    for i in (0, 1234, 4999):
        one = tm.wheel_forces(z[i], slip[i])
        assert one.drawbar_pull_n == batch.drawbar_pull_n[i]
