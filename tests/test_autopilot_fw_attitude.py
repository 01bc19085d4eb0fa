"""Fixed-wing attitude and rate loops on a rigid-body plant whose surface authority scales with V²."""

import math

import numpy as np
import pytest

from autopilot import (
    FwAttitudeControl,
    FwAttitudeParams,
    G,
    NonFiniteError,
    ParameterError,
    TimeStepError,
    body_rates_to_euler_rates,
)

DT = 0.004  # 250 Hz, as a PX4 rate loop
V_TRIM = 15.0


def fly(roll_sp, pitch_sp, airspeed, seconds=6.0, pitch_moment_bias=0.0):
    """ω̇ = k (V/V_trim)² u − c (V/V_trim) ω (+ a nose-down moment bias to trim out), Euler kinematics."""
    ctl = FwAttitudeControl()
    att = np.zeros(3)
    w = np.zeros(3)
    # damping/authority = FW_*R_FF, so the feed-forward alone holds a steady rate
    k, c = np.array([16.0, 16.0, 8.0]), np.array([8.0, 8.0, 2.4])
    rows = []
    for i in range(int(seconds / DT)):
        out = ctl.step(DT, roll_sp=roll_sp, pitch_sp=pitch_sp, roll=att[0], pitch=att[1], rates=tuple(w),
                       airspeed=airspeed)
        q = airspeed / V_TRIM
        u = np.array([out.aileron, out.elevator, out.rudder])
        wdot = k * q * q * u - c * q * w
        wdot[1] += pitch_moment_bias * q * q
        w += wdot * DT
        att += np.array(body_rates_to_euler_rates(att[0], att[1], *w)) * DT
        rows.append((i * DT, *att, *w, *u))
    return np.array(rows)


@pytest.mark.parametrize("airspeed", [12.5, 15.0, 20.0])
def test_roll_and_pitch_steps_settle_at_every_airspeed(airspeed):
    roll_sp, pitch_sp = math.radians(30.0), math.radians(5.0)
    rows = fly(roll_sp, pitch_sp, airspeed)
    t, roll, pitch = rows[:, 0], rows[:, 1], rows[:, 2]
    assert abs(roll[-1] - roll_sp) < math.radians(1.0)
    assert abs(pitch[-1] - pitch_sp) < math.radians(0.5)
    assert np.max(roll) < roll_sp * 1.10  # overshoot < 10 %
    settle = t[np.nonzero(np.abs(roll - roll_sp) > math.radians(3.0))[0][-1]]
    assert settle < 2.0
    assert np.all(np.abs(rows[:, 7:10]) <= 1.0)


def test_rate_integrator_trims_out_a_pitch_moment():
    rows = fly(0.0, math.radians(5.0), V_TRIM, seconds=30.0, pitch_moment_bias=-1.0)
    assert abs(rows[-1, 2] - math.radians(5.0)) < math.radians(0.5)
    assert FwAttitudeParams().fw_pr_imax >= 1.0 / 16.0  # the trim the plant needs fits in FW_PR_IMAX


def test_turn_coordination_yaw_rate():
    rows = fly(math.radians(30.0), 0.0, V_TRIM, seconds=6.0)
    roll, pitch = rows[-1, 1], rows[-1, 2]
    psi_dot = body_rates_to_euler_rates(roll, pitch, *rows[-1, 4:7])[2]
    assert psi_dot == pytest.approx(G * math.tan(roll) / V_TRIM, rel=0.1)


def test_airspeed_scaling_reduces_surface_at_high_speed():
    slow, fast = FwAttitudeControl(), FwAttitudeControl()
    kw = dict(roll_sp=0.3, pitch_sp=0.0, roll=0.0, pitch=0.0, rates=(0.0, 0.0, 0.0))
    a_slow = slow.step(DT, airspeed=12.5, **kw).aileron
    a_fast = fast.step(DT, airspeed=20.0, **kw).aileron
    assert 0.0 < a_fast < a_slow
    # no airspeed sensor: the trim airspeed is used
    assert FwAttitudeControl().step(DT, airspeed=None, **kw).aileron == pytest.approx(
        FwAttitudeControl().step(DT, airspeed=V_TRIM, **kw).aileron)


def test_rate_limits():
    p = FwAttitudeParams()
    out = FwAttitudeControl().step(DT, roll_sp=1.5, pitch_sp=-1.0, roll=-1.5, pitch=0.5, rates=(0, 0, 0),
                                   airspeed=15.0)
    assert abs(out.rate_sp[0]) <= math.radians(p.fw_r_rmax) + 1e-12
    assert out.rate_sp[1] >= -math.radians(p.fw_p_rmax_neg) - 1e-12
    assert abs(out.rate_sp[2]) <= math.radians(p.fw_y_rmax) + 1e-12


def test_fw_attitude_bad_input():
    ctl = FwAttitudeControl()
    kw = dict(roll_sp=0.0, pitch_sp=0.0, roll=0.0, pitch=0.0, rates=(0.0, 0.0, 0.0), airspeed=15.0)
    with pytest.raises(TimeStepError):
        ctl.step(math.inf, **kw)
    with pytest.raises(NonFiniteError, match=r"^rates\[1\] must be finite"):
        ctl.step(DT, **{**kw, "rates": (0.0, math.nan, 0.0)})
    with pytest.raises(NonFiniteError, match=r"^airspeed must be finite"):
        ctl.step(DT, **{**kw, "airspeed": math.nan})
    with pytest.raises(ParameterError, match=r"FwAttitudeParams.fw_r_tc must be > 0"):
        FwAttitudeParams(fw_r_tc=0.0)
    with pytest.raises(ParameterError, match=r"FwAttitudeParams.fw_rr_p must be >= 0"):
        FwAttitudeParams(fw_rr_p=-0.1)
    # near-zero airspeed (on the ground) and a long dt still give bounded, finite surfaces
    out = ctl.step(2.0, **{**kw, "airspeed": 0.0, "roll_sp": 1.0})
    assert all(math.isfinite(x) and abs(x) <= 1.0 for x in out[:3])


def test_fw_attitude_rates_must_be_three_numbers():
    from autopilot import AutopilotTypeError, ShapeError

    ctl = FwAttitudeControl()
    kw = dict(roll_sp=0.0, pitch_sp=0.0, roll=0.0, pitch=0.0, airspeed=15.0)
    with pytest.raises(ShapeError, match=r"^rates must have length 3, got 2"):
        ctl.step(DT, rates=(0.0, 0.0), **kw)  # type: ignore[arg-type]
    with pytest.raises(AutopilotTypeError, match=r"^rates must be a length-3 sequence"):
        ctl.step(DT, rates=0.0, **kw)  # type: ignore[arg-type]
