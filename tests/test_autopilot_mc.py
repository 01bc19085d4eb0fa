"""Multicopter position/attitude/rate control and the quad-X mixer on point-mass and rigid-body plants."""

import math

import numpy as np
import pytest

from autopilot import (
    G,
    McAttitudeControl,
    McPositionControl,
    McPositionParams,
    NonFiniteError,
    ParameterError,
    ShapeError,
    TimeStepError,
    euler_to_quat,
    mix_quad_x,
    quat_rotate,
    thrust_to_attitude,
)

DT = 0.02


class PointMass3D:
    """Point mass whose attitude follows the setpoint with a 0.1 s lag; hover at thrust 0.55."""

    def __init__(self, hover=0.55, tau=0.1):
        self.pos = np.zeros(3)
        self.vel = np.zeros(3)
        self.att = np.zeros(3)  # roll, pitch, yaw
        self.thrust = 0.0
        self.hover, self.tau = hover, tau

    def step(self, dt, sp):
        self.att += (np.array([sp.roll, sp.pitch, sp.yaw]) - self.att) / self.tau * dt
        self.thrust += (sp.thrust - self.thrust) / self.tau * dt
        f = quat_rotate(euler_to_quat(*self.att), (0.0, 0.0, -self.thrust * G / self.hover))
        acc = np.array(f) + np.array((0.0, 0.0, G))
        if self.pos[2] >= 0.0 and acc[2] > 0.0:  # on the ground
            acc[:] = 0.0
            self.vel[:] = 0.0
        self.vel += acc * dt
        self.pos += self.vel * dt


def takeoff(seconds=60.0, target=(0.0, 0.0, -80.0)):
    ctl, plant = McPositionControl(), PointMass3D()
    rows = []
    for i in range(int(seconds / DT)):
        sp = ctl.step(DT, position=tuple(plant.pos), velocity=tuple(plant.vel), position_sp=target,
                      yaw_sp=0.3, takeoff=True)
        plant.step(DT, sp)
        rows.append((i * DT, *plant.pos, *plant.vel, sp.thrust, sp.roll, sp.pitch))
    return np.array(rows)


def test_climb_to_80m_within_35s_and_hold():
    rows = takeoff()
    t, alt, climb = rows[:, 0], -rows[:, 3], -rows[:, 6]
    reached = t[np.nonzero(np.abs(alt - 80.0) > 0.5)[0][-1]] + DT
    assert reached < 35.0  # measured 27.5 s
    assert np.max(np.abs(alt[t > reached] - 80.0)) < 0.5
    assert np.max(climb) <= McPositionParams().mpc_tko_speed + 0.1  # climbs at the set rate
    assert np.max(np.abs(rows[:, 1:3])) < 0.05  # stays over the takeoff point
    p = McPositionParams()
    assert np.all((rows[:, 7] >= p.mpc_thr_min - 1e-12) & (rows[:, 7] <= p.mpc_thr_max + 1e-12))


def test_horizontal_move_respects_tilt_and_speed_limits():
    ctl, plant = McPositionControl(), PointMass3D()
    plant.pos[:] = (0.0, 0.0, -50.0)
    p = McPositionParams()
    tilt = []
    for _ in range(int(40 / DT)):
        sp = ctl.step(DT, position=tuple(plant.pos), velocity=tuple(plant.vel),
                      position_sp=(200.0, -100.0, -50.0), yaw_sp=0.0)
        plant.step(DT, sp)
        tilt.append(math.acos(math.cos(sp.roll) * math.cos(sp.pitch)))
        assert math.hypot(*sp.velocity_sp[:2]) <= p.mpc_xy_vel_max + 1e-9
    assert max(tilt) <= math.radians(p.mpc_tiltmax_air) + 1e-9
    np.testing.assert_allclose(plant.pos, (200.0, -100.0, -50.0), atol=1.0)


def test_thrust_to_attitude_known_values():
    assert thrust_to_attitude((0.0, 0.0, -0.5), 0.0) == pytest.approx((0.0, 0.0, 0.5))
    # accelerate north: nose down
    roll, pitch, _ = thrust_to_attitude((0.2, 0.0, -0.5), 0.0)
    assert roll == pytest.approx(0.0, abs=1e-12) and pitch == pytest.approx(-math.atan(0.4))
    # accelerate east with yaw 0: roll right
    roll, pitch, _ = thrust_to_attitude((0.0, 0.2, -0.5), 0.0)
    assert roll > 0.0 and pitch == pytest.approx(0.0, abs=1e-12)
    # the attitude reproduces the thrust direction, for any yaw
    for yaw in (0.0, 1.0, -2.5):
        t = (0.1, -0.3, -0.6)
        r, p, mag = thrust_to_attitude(t, yaw)
        body = quat_rotate(euler_to_quat(r, p, yaw), (0.0, 0.0, -mag))
        np.testing.assert_allclose(body, t, atol=1e-12)
    assert thrust_to_attitude((0.0, 0.0, 0.0), 1.0) == (0.0, 0.0, 0.0)


def test_mixer_signs_and_saturation():
    # motors: 1 front-right, 2 rear-left, 3 front-left, 4 rear-right
    assert mix_quad_x(0.5, 0.0, 0.0, 0.0) == (0.5, 0.5, 0.5, 0.5)
    m = mix_quad_x(0.5, 0.1, 0.0, 0.0)  # roll right: left motors up
    assert m[1] > m[0] and m[2] > m[3]
    m = mix_quad_x(0.5, 0.0, 0.1, 0.0)  # nose up: front motors up
    assert m[0] > m[1] and m[2] > m[3]
    m = mix_quad_x(0.5, 0.0, 0.0, 0.1)  # yaw right: CCW motors (1, 2) up
    assert m[0] > m[2] and m[1] > m[3]
    # saturated: roll kept by moving the collective, yaw only with headroom, all in [0, 1]
    m = mix_quad_x(0.95, 0.2, 0.0, 0.5)
    assert all(0.0 <= x <= 1.0 for x in m)
    assert (m[1] - m[0]) == pytest.approx(0.4, abs=1e-12)
    m = mix_quad_x(0.5, 2.0, 2.0, 2.0)
    assert all(0.0 <= x <= 1.0 for x in m)


def test_attitude_and_rate_loops_on_a_rigid_body():
    # rotational plant: ω̇ = 150 · torque (rad/s² per unit torque, a 4-5 kg quad), small drag
    ctl = McAttitudeControl()
    att = np.zeros(3)
    w = np.zeros(3)
    sp = (math.radians(20.0), math.radians(-10.0), 0.5)
    hist = []
    for _ in range(int(3.0 / 0.004)):
        out = ctl.step(0.004, roll_sp=sp[0], pitch_sp=sp[1], yaw_sp=sp[2], thrust=0.5, roll=att[0],
                       pitch=att[1], yaw=att[2], rates=tuple(w))
        w += (150.0 * np.array(out.torque) - 0.5 * w) * 0.004
        att += w * 0.004  # small angles: Euler rates ≈ body rates
        hist.append(att.copy())
        assert all(0.0 <= m <= 1.0 for m in out.motors)
    hist = np.array(hist)
    np.testing.assert_allclose(hist[-1], sp, atol=math.radians(1.0))
    overshoot = np.max(hist[:, 0]) / sp[0] - 1.0
    assert overshoot < 0.15  # measured 10 %, 5 % settling 0.62 s


def test_mc_bad_input():
    ctl = McPositionControl()
    kw = dict(position=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0), position_sp=(0.0, 0.0, -10.0), yaw_sp=0.0)
    with pytest.raises(TimeStepError):
        ctl.step(-1.0, **kw)
    with pytest.raises(NonFiniteError, match=r"^position\[2\] must be finite"):
        ctl.step(DT, **{**kw, "position": (0.0, 0.0, math.nan)})
    with pytest.raises(ShapeError, match=r"velocity must have length 3"):
        ctl.step(DT, **{**kw, "velocity": (0.0, 0.0)})
    with pytest.raises(ParameterError, match=r"mpc_thr_min .* must be < mpc_thr_hover"):
        McPositionParams(mpc_thr_min=0.6, mpc_thr_hover=0.5)
    with pytest.raises(ParameterError, match=r"mpc_tiltmax_air must be <= 89"):
        McPositionParams(mpc_tiltmax_air=95.0)
    att = McAttitudeControl()
    with pytest.raises(NonFiniteError, match=r"^thrust must be finite"):
        att.step(DT, roll_sp=0, pitch_sp=0, yaw_sp=0, thrust=math.inf, roll=0, pitch=0, yaw=0,
                 rates=(0, 0, 0))
    # a huge dt resets the memory and still gives finite, limited output
    out = ctl.step(100.0, **kw)
    assert all(math.isfinite(x) for x in (out.roll, out.pitch, out.thrust))


@pytest.mark.parametrize("args", [(math.nan, 0.0, 0.0, 0.0), (0.5, math.nan, 0.0, 0.0),
                                  (0.5, 0.0, math.inf, 0.0), (0.5, 0.0, 0.0, -math.inf)])
def test_mixer_refuses_non_finite_input(args):
    # without the check a NaN collective clips to four zero motor commands that look valid
    with pytest.raises(NonFiniteError, match=r"must be finite"):
        mix_quad_x(*args)


def test_thrust_to_attitude_refuses_non_finite_input():
    with pytest.raises(NonFiniteError, match=r"^thrust_ned\[0\] must be finite"):
        thrust_to_attitude((math.nan, 0.0, -0.5), 0.0)
    with pytest.raises(NonFiniteError, match=r"^yaw must be finite"):
        thrust_to_attitude((0.0, 0.0, -0.5), math.inf)
    with pytest.raises(ShapeError, match=r"thrust_ned must have length 3"):
        thrust_to_attitude((0.0, -0.5), 0.0)  # type: ignore[arg-type]


def test_takeoff_flag_must_be_a_bool():
    from autopilot import AutopilotTypeError

    with pytest.raises(AutopilotTypeError, match=r"takeoff must be a bool"):
        McPositionControl().step(DT, position=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0),
                                 position_sp=(0.0, 0.0, -10.0), yaw_sp=0.0, takeoff="yes")  # type: ignore[arg-type]


def _reference_mix(thrust, roll, pitch, yaw):
    """The mixer as a loop over QUAD_X_MIX (the form it is written out from)."""
    from autopilot.mc_control import QUAD_X_MIX as mix

    rp = [thrust + c[0] * roll + c[1] * pitch for c in mix]
    lo, hi = min(rp), max(rp)
    if hi - lo > 1.0:
        k = 1.0 / (hi - lo)
        rp = [thrust + k * (m - thrust) for m in rp]
        lo, hi = min(rp), max(rp)
    shift = (1.0 - hi) if hi > 1.0 else ((-lo) if lo < 0.0 else 0.0)
    rp = [m + shift for m in rp]
    y_hi, y_lo = math.inf, -math.inf
    for m, c in zip(rp, mix, strict=True):
        if c[2] > 0.0:
            y_hi, y_lo = min(y_hi, 1.0 - m), max(y_lo, -m)
        else:
            y_hi, y_lo = min(y_hi, m), max(y_lo, m - 1.0)
    y = max(y_lo, min(y_hi, yaw)) if y_lo <= y_hi else 0.0
    return tuple(min(1.0, max(0.0, m + c[2] * y)) for m, c in zip(rp, mix, strict=True))


def test_mixer_matches_the_coefficient_table_exactly():
    rng = np.random.default_rng(3)
    for scale in (0.05, 0.5, 2.0):  # inside the range, partly and fully saturated
        for row in rng.uniform(-1.0, 1.0, size=(3000, 4)):
            args = (0.5 + 0.7 * row[0], scale * row[1], scale * row[2], scale * row[3])
            assert mix_quad_x(*args) == _reference_mix(*args)


# -- in wind: the wing carries weight, gusts saturate the thrust (PX4's decoupled attitude, the
# horizontal thrust margin and the tracking anti-windup) ------------------------------------------

def _first_step(ctl: McPositionControl, north_err: float, down_err: float):
    """One step from rest (integrators empty, no derivative) with these position errors (m)."""
    return ctl.step(DT, position=(0.0, 0.0, -80.0), velocity=(0.0, 0.0, 0.0),
                    position_sp=(north_err, 0.0, -80.0 + down_err), yaw_sp=0.0)


def test_the_tilt_comes_from_the_horizontal_acceleration_against_g_even_at_minimum_thrust():
    # far above the setpoint (a wing lifting the vehicle): the collective is at MPC_THR_MIN, and the
    # tilt must still be the one of the horizontal acceleration alone, atan(a_x / g)
    p = McPositionParams(mpc_z_vel_p_acc=20.0)  # the 1.5 m/s descent then asks 30 m/s² down
    sp = _first_step(McPositionControl(p), north_err=1.0, down_err=50.0)
    a_x = p.mpc_xy_vel_p_acc * p.mpc_xy_p * 1.0  # PID on a zero velocity, first step
    assert sp.pitch == pytest.approx(-math.atan(a_x / G), abs=1e-12)
    assert math.hypot(*sp.thrust_vector) == pytest.approx(p.mpc_thr_min, abs=1e-12)


def test_a_saturated_climb_keeps_mpc_thr_xy_marg_of_horizontal_thrust():
    # far below the setpoint and 5 m off: the climb alone asks more than MPC_THR_MAX
    for marg in (0.0, 0.3):
        p = McPositionParams(mpc_z_vel_p_acc=20.0, mpc_thr_xy_marg=marg)
        t = _first_step(McPositionControl(p), north_err=5.0, down_err=-50.0).thrust_vector
        a_x = p.mpc_xy_vel_p_acc * p.mpc_xy_p * 5.0
        wanted_h = math.sin(math.atan(a_x / G)) * p.mpc_thr_max  # more than either margin here
        th = math.hypot(t[0], t[1])
        assert math.sqrt(t[0] ** 2 + t[1] ** 2 + t[2] ** 2) == pytest.approx(p.mpc_thr_max, abs=1e-12)
        assert th == pytest.approx(min(wanted_h, marg), abs=1e-12)


def test_horizontal_integrators_do_not_wind_up_on_acceleration_the_thrust_cannot_give():
    # held wing-borne (collective at MPC_THR_MIN) with a steady 1 m error for 20 s: without the
    # anti-windup the integrator would add MPC_XY_VEL_I_ACC·0.95 m/s·20 s = 7.6 m/s² and tilt past
    # 40°; with it the tilt never exceeds the proportional term's
    p = McPositionParams()
    ctl = McPositionControl(p)
    a_p = p.mpc_xy_vel_p_acc * p.mpc_xy_p * 1.0
    for _ in range(int(20.0 / DT)):
        sp = _first_step(ctl, north_err=1.0, down_err=50.0)
        assert -sp.pitch <= math.atan(a_p / G) + 1e-12
