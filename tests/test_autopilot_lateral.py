"""Heading and the coordinated-turn roll law (37) on a kinematic coordinated-turn plant."""

import math

import numpy as np
import pytest

from autopilot import (
    CoordinatedTurn,
    G,
    LateralParams,
    NonFiniteError,
    ParameterError,
    TimeStepError,
    coordinated_turn_roll,
    heading_from_velocity_enu,
    wrap_pi,
)

DT = 0.02
LIM = math.radians(LateralParams().fw_r_lim)


def fly_turn(psi0, psi_d, seconds=40.0, speed=15.0, tau_roll=0.4, params=None):
    """ψ̇ = g tan φ / V, roll following the setpoint with the attitude loop's lag FW_R_TC."""
    law = CoordinatedTurn(params)
    psi, phi = psi0, 0.0
    rows = []
    for i in range(int(seconds / DT)):
        phi_sp = law.step(DT, speed, psi_d, psi)
        phi += (phi_sp - phi) / tau_roll * DT
        psi = wrap_pi(psi + G * math.tan(phi) / speed * DT)
        rows.append((i * DT, psi, phi_sp, phi))
    return np.array(rows)


def test_heading_of_the_field_velocity_is_ned():
    assert heading_from_velocity_enu(0.0, 10.0, 9.0) == pytest.approx(0.0)  # north
    assert heading_from_velocity_enu(10.0, 0.0, 9.0) == pytest.approx(math.pi / 2)  # east
    assert heading_from_velocity_enu(-10.0, 0.0, 9.0) == pytest.approx(-math.pi / 2)  # west
    assert heading_from_velocity_enu(0.0, 0.0, 0.7) == 0.7  # no direction: keep the fallback


def test_roll_law_values_and_limit():
    # (37): atan(V k e / g)
    assert coordinated_turn_roll(15.0, 0.2, 0.0, 0.5, 1.0) == pytest.approx(math.atan(15 * 0.5 * 0.2 / G))
    assert coordinated_turn_roll(15.0, 3.0, 0.0, 0.5, LIM) == pytest.approx(LIM)
    assert coordinated_turn_roll(15.0, -3.0, 0.0, 0.5, LIM) == pytest.approx(-LIM)
    assert coordinated_turn_roll(15.0, 1.0, 1.0, 0.5, LIM) == 0.0


@pytest.mark.parametrize("step_deg", [30.0, 90.0, -90.0, 170.0])
def test_heading_step_converges_without_overshoot(step_deg):
    target = math.radians(step_deg)
    rows = fly_turn(0.0, target)
    err = np.array([wrap_pi(target - p) for p in rows[:, 1]])
    assert abs(err[-1]) < math.radians(0.5)
    # no overshoot past the target: the error never changes sign beyond 0.5°
    assert np.all(np.sign(target) * err > -math.radians(0.5))
    assert np.max(np.abs(rows[:, 2])) <= LIM + 1e-12
    t_settle = rows[np.nonzero(np.abs(err) > math.radians(2.0))[0][-1], 0]
    assert t_settle < {30.0: 10.0, 90.0: 14.0, -90.0: 14.0, 170.0: 20.0}[step_deg]


def test_wraparound_takes_the_short_way():
    # from 170° to -170°: 20° to the right through 180°, not 340° to the left
    rows = fly_turn(math.radians(170.0), math.radians(-170.0), seconds=15.0)
    assert rows[0, 2] > 0.0  # first roll command is to the right
    assert np.all(rows[:, 2] >= -1e-9)
    assert abs(wrap_pi(rows[-1, 1] - math.radians(-170.0))) < math.radians(0.5)


def test_roll_rate_limit():
    law = CoordinatedTurn()
    slew = math.radians(LateralParams().fw_pn_r_slew_max)
    prev = 0.0
    for _ in range(50):
        phi = law.step(DT, 15.0, math.pi / 2, 0.0)
        assert abs(phi - prev) <= slew * DT + 1e-12
        prev = phi
    assert prev == pytest.approx(LIM)


def test_lateral_bad_input():
    law = CoordinatedTurn()
    with pytest.raises(TimeStepError):
        law.step(0.0, 15.0, 0.0, 0.0)
    with pytest.raises(NonFiniteError, match=r"^heading must be finite"):
        law.step(DT, 15.0, 0.0, math.nan)
    with pytest.raises(NonFiniteError, match=r"^heading_sp must be finite"):
        law.step(DT, 15.0, math.inf, 0.0)
    with pytest.raises(ParameterError, match=r"speed must be >= 0"):
        law.step(DT, -1.0, 0.0, 0.0)
    with pytest.raises(ParameterError, match=r"LateralParams.fw_r_lim must be <= 85"):
        LateralParams(fw_r_lim=90.0)
    with pytest.raises(ParameterError, match=r"LateralParams.k_psi must be > 0"):
        LateralParams(k_psi=0.0)
    with pytest.raises(ParameterError, match=r"params must be LateralParams"):
        CoordinatedTurn(object())  # type: ignore[arg-type]


@pytest.mark.parametrize("args", [(math.nan, 0.2, 0.0, 0.5, LIM), (15.0, math.nan, 0.0, 0.5, LIM),
                                  (15.0, 0.2, math.inf, 0.5, LIM), (15.0, 0.2, 0.0, math.nan, LIM)])
def test_pure_roll_law_refuses_non_finite_input(args):
    # a NaN heading error would otherwise clip to +FW_R_LIM: a full-bank command from no information
    with pytest.raises(NonFiniteError, match=r"must be finite"):
        coordinated_turn_roll(*args)


def test_pure_heading_refuses_non_finite_input():
    with pytest.raises(NonFiniteError, match=r"^v_east must be finite"):
        heading_from_velocity_enu(math.nan, 10.0, 0.0)
    with pytest.raises(NonFiniteError, match=r"^fallback must be finite"):
        heading_from_velocity_enu(0.0, 0.0, math.inf)
