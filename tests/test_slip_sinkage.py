"""Slip-sinkage from Python (docs/physics.md, "Slip-sinkage"): a single-wheel law for now. Its
config errors name the field, the single-wheel law reproduces the fit to Ding et al.'s smooth
wheel (docs/validation.md), and a rover env on a soil with it is refused, naming the field."""

from __future__ import annotations

from typing import Any

import pytest

import bekker
from bekker import RoverEnv
from bekker import terramechanics as tm


@pytest.mark.parametrize(
    ("soil", "message"),
    [
        ({"slip_sinkage_exponent": -0.1}, r"slip_sinkage_exponent"),
        ({"slip_sinkage_exponent": 1.5, "sinkage_exponent": 1.2}, r"slip_sinkage_exponent.*2\.5"),
    ],
)
def test_a_bad_slip_sinkage_field_is_a_config_error_naming_it(
    soil: dict[str, Any], message: str
) -> None:
    with pytest.raises(bekker.ConfigError, match=message):
        tm.soil_parameters(soil)


def test_the_single_wheel_law_reproduces_the_fit_to_the_smooth_wheel() -> None:
    # docs/validation.md, "Slip-sinkage": the default wheel under 32.4 N on lunar-nominal, with
    # n1 = 0.78, sinks 3.49 times deeper at a slip of 0.6 than at rest (3.50 with the table's
    # converged quadrature; Ding et al. 2011's smooth wheel, digitised: 3.5); without it 1.04.
    soil = {"preset": "lunar-nominal", "slip_sinkage_exponent": 0.78}
    z0 = float(tm.solve_sinkage(32.4, 0.0, soil=soil).sinkage_m)
    z6 = float(tm.solve_sinkage(32.4, 0.6, soil=soil).sinkage_m)
    plain = float(tm.solve_sinkage(32.4, 0.6).sinkage_m) / float(
        tm.solve_sinkage(32.4, 0.0).sinkage_m
    )
    assert z6 / z0 == pytest.approx(3.50, abs=0.02)
    assert plain == pytest.approx(1.04, abs=0.01)
    # Held at a slip of 1 the static model sinks 6.3 times deeper.
    z1 = float(tm.solve_sinkage(32.4, 1.0, soil=soil).sinkage_m)
    assert z1 / z0 == pytest.approx(6.32, abs=0.01)
    assert tm.soil_parameters(soil)["slip_sinkage_exponent"] == 0.78


@pytest.mark.parametrize(
    ("terrain", "field"),
    [
        ({"soil": {"slip_sinkage_exponent": 0.78}}, r"terrain\.soil\.slip_sinkage_exponent"),
        (
            {
                "patches": [
                    {"x_start_m": 1.0, "x_end_m": 2.0, "soil": {"slip_sinkage_exponent": 0.5}}
                ]
            },
            r"terrain\.patches\[0\]\.soil\.slip_sinkage_exponent",
        ),
    ],
)
def test_a_rover_on_a_soil_with_slip_sinkage_is_refused(
    terrain: dict[str, Any], field: str
) -> None:
    with pytest.raises(bekker.ConfigError, match=field):
        RoverEnv("flat", terrain=terrain)
