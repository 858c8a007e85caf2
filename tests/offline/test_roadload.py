"""Road load against the paper's Table 1, Table 5 and the Section II A claim."""

from __future__ import annotations

import math

import pytest

from hil_ecu.plant.params import VehicleParams
from hil_ecu.plant.vehicle import TABLE5_SPEEDS_KMH, aero_force_n, axle_loads, road_load, table5

GOLF = VehicleParams()

# Table 5 "Calculations" rows as printed (kW).
PRINTED = {
    "0 deg, 100 %": (2.08, 4.19, 7.38, 9.52, 12.09, 15.15, 27.79),
    "0 deg, 85 %": (2.39, 4.82, 8.49, 10.95, 13.91, 17.42, 31.96),
    "+0.5 deg, 85 %": (3.62, 6.87, 11.36, 14.23, 17.6, 21.95, 37.29),
    "-0.5 deg, 85 %": (1.16, 2.77, 5.62, 7.67, 10.21, 13.67, 26.63),
}


def test_table1_forces_and_power_at_100kmh():
    rl = road_load(GOLF, 100.0, convention="paper")
    assert rl.f_roll_n == pytest.approx(220.72, abs=0.01)
    assert rl.f_aero_n == pytest.approx(324.86, abs=0.02)
    assert rl.f_total_n == pytest.approx(545.58, abs=0.02)
    assert math.floor(rl.p_wheel_kw * 100) / 100 == 15.15
    assert 15.15 <= rl.p_engine_kw < 15.16


def test_grade_force_of_half_a_degree():
    assert road_load(GOLF, 100.0, grade_deg=0.5).f_grade_n == pytest.approx(128.41, abs=0.01)


@pytest.mark.parametrize("row", table5(GOLF, "paper"), ids=lambda r: r["row"])
def test_every_table5_calculation_cell_in_paper_convention(row):
    printed = PRINTED[row["row"]]
    for speed, value in zip(TABLE5_SPEEDS_KMH, printed, strict=True):
        computed = row["p_engine_kw"][str(speed)]
        assert value <= computed < value + 0.01, (row["row"], speed, computed, value)


def test_physical_convention_divides_by_efficiency():
    # paper-figures.md: divided by 0.85 the 0 deg row is 2.45 ... 32.70
    expected = (2.45, 4.93, 8.69, 11.21, 14.23, 17.83, 32.70)
    for speed, value in zip(TABLE5_SPEEDS_KMH, expected, strict=True):
        p = road_load(GOLF, speed, 0.0, 0.0, 0.85, "physical").p_engine_kw
        assert p == pytest.approx(value, abs=0.006)


def test_uphill_headwind_case_is_23_11_kw_physically():
    rl = road_load(GOLF, 100.0, grade_deg=0.5, headwind_kmh=5.0, driveline_eff=0.85, convention="physical")
    assert round(rl.p_engine_kw, 2) == 23.11
    # the x1.15 rule gives 22.59 kW; neither is the printed 23.72 kW
    paper = road_load(GOLF, 100.0, grade_deg=0.5, headwind_kmh=5.0, driveline_eff=0.85, convention="paper")
    assert round(paper.p_engine_kw, 2) == 22.59


def test_the_printed_23_72_needs_aero_power_with_airspeed_cubed():
    """What 23.72 kW would require: aero *power* 1/2·rho·cW·A·(v+vw)^3, divided by 0.85 -> 23.70 kW."""
    v, vw = 100 / 3.6, 5 / 3.6
    rl = road_load(GOLF, 100.0, grade_deg=0.5, convention="physical")
    p_aero_cubed = aero_force_n(GOLF, v, vw) * (v + vw)
    p_kw = ((rl.f_roll_n + rl.f_grade_n) * v + p_aero_cubed) / 1000 / 0.85
    assert round(p_kw, 2) == 23.70


def test_axle_loads_static_split_and_sum():
    loads = axle_loads(GOLF, 0.0, 0.0, 0.0)
    total = GOLF.mass_kg * GOLF.g_mps2
    assert loads.front_n / total == pytest.approx(0.593, abs=0.001)  # Table 4 weight distribution
    assert loads.front_n + loads.rear_n == pytest.approx(total)  # eq. (11)
    accel = axle_loads(GOLF, 300.0, 0.0, 2.0)
    assert accel.front_n < loads.front_n and accel.rear_n > loads.rear_n  # load moves rearwards


def test_body_uses_eqs_9_10_for_its_grip_limit_and_eqs_1_3_for_resistance():
    from hil_ecu.plant.vehicle import VehicleBody, grade_force_n, rolling_force_n

    body = VehicleBody(GOLF)
    body.state.accel_mps2 = 1.5
    grade = 0.02
    v = 20.0
    loads = axle_loads(GOLF, aero_force_n(GOLF, v), grade, 1.5)
    assert body.grip_limit_n(v, grade) == pytest.approx(GOLF.tyre_peak_mu * loads.front_n, rel=1e-12)
    expected = aero_force_n(GOLF, v) + grade_force_n(GOLF, grade) + rolling_force_n(GOLF, grade)
    assert body.resistance_n(v, grade) == pytest.approx(expected, rel=1e-12)
    assert body.resistance_n(0.0, 0.0) == 0.0  # no rolling resistance at rest
