"""The simulated firmware on the JSBSim quadplane: FW level flight and turns under the inner loops,
takeoff → transition → cruise, offboard entry and setpoint-loss failsafes, RTL/LAND, bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from autopilot import FwVelocityController, Tecs, euler_to_quat, quat_to_euler
from autopilot.modes import LandedState, Mode, Result, VtolState
from sim.errors import SetpointError, VehicleParamError
from sim.vehicle import FailsafeAction, VehicleParams, VehicleState
from sim.world import Placement, World, WorldConfig

P = VehicleParams()
CRUISE = Placement(alt_agl_m=100.0, airspeed_m_s=15.0, pitch_deg=3.4)


def _cruise_world(**kw: object) -> World:
    return World(WorldConfig(placements=(CRUISE,), **kw))  # type: ignore[arg-type]


def _alt(s: VehicleState) -> float:
    return -s.position_ned_m[2]


class _Guidance:
    """The guidance side at its own rate: field velocity → SET_ATTITUDE_TARGET (autopilot's law)."""

    def __init__(self, world: World, hz: float, v_enu: tuple[float, float, float], alt_sp: float) -> None:
        self.w, self.dt, self.v, self.alt_sp = world, 1.0 / hz, v_enu, alt_sp
        self.ctl = FwVelocityController(tecs=P.tecs)

    def tick(self, i: int = 0) -> VehicleState:
        s = self.w.state(i)
        out = self.ctl.step(self.dt, self.v, heading=s.euler_rad[2], roll=s.euler_rad[0],
                            airspeed=s.airspeed_m_s, altitude=_alt(s), height_rate=-s.velocity_ned_m_s[2],
                            altitude_sp=self.alt_sp)
        self.w.set_attitude_target(i, out.q, out.thrust)
        self.w.run_for(self.dt)
        return s

    def fly(self, seconds: float) -> list[VehicleState]:
        return [self.tick() for _ in range(round(seconds / self.dt))]

    def enter_offboard(self) -> None:
        self.fly(P.of_stream_min_t + 0.1)
        assert self.w.set_mode(0, Mode.OFFBOARD).accepted


@pytest.mark.parametrize("hz", [50.0, 5.0])
def test_trimmed_level_flight_60s(hz: float) -> None:
    w = _cruise_world()
    alt0 = _alt(w.state(0))
    g = _Guidance(w, hz, (0.0, 15.0, 0.0), alt0)  # north at 15 m/s, hold the start altitude
    g.enter_offboard()
    log = g.fly(60.0)
    alt_err = np.array([_alt(s) - alt0 for s in log])
    v = np.array([s.airspeed_m_s for s in log])
    print(f"level flight @ {hz:g} Hz guidance: altitude {alt_err.min():+.2f}..{alt_err.max():+.2f} m, "
          f"airspeed {v.min():.2f}..{v.max():.2f} m/s")
    assert all(s.mode is Mode.OFFBOARD and s.vtol_state is VtolState.FW for s in log)
    assert np.abs(alt_err).max() <= 2.0
    assert np.abs(v - 15.0).max() <= 1.0


def test_bank_30deg_turn_holds_altitude() -> None:
    w = _cruise_world()
    alt0 = _alt(w.state(0))
    tecs, dt = Tecs(P.tecs), 1 / 50
    log = []
    for k in range(round(70 / dt)):  # 70 s: more than two full circles at ~11 s per 90°
        s = w.state(0)
        o = tecs.step(dt, altitude=_alt(s), height_rate=-s.velocity_ned_m_s[2], airspeed=s.airspeed_m_s,
                      airspeed_sp=15.0, altitude_sp=alt0, roll=s.euler_rad[0])
        w.set_attitude_target(0, euler_to_quat(math.radians(30.0), o.pitch_sp, s.euler_rad[2]), o.throttle_sp)
        if k == 30:
            assert w.set_mode(0, Mode.OFFBOARD).accepted
        w.run_for(dt)
        log.append(s)
    tail = [s for s in log if s.time_s > 5.0]
    err = np.array([_alt(s) - alt0 for s in tail])
    roll = np.degrees([s.euler_rad[0] for s in tail])
    yaw_turned = np.unwrap([s.euler_rad[2] for s in tail])
    print(f"30° bank: altitude {err.min():+.2f}..{err.max():+.2f} m, "
          f"roll {roll.min():.1f}..{roll.max():.1f}°, "
          f"turned {math.degrees(yaw_turned[-1] - yaw_turned[0]):.0f}°")
    assert np.abs(err).max() <= 5.0
    assert np.abs(roll - 30.0).max() < 3.0
    assert yaw_turned[-1] - yaw_turned[0] > 2 * 2 * math.pi  # a steady right turn


def test_takeoff_transition_cruise() -> None:
    w = World(WorldConfig())
    v = w.vehicle(0)
    ground_up = -v.home_ned[2]  # CG height of the vehicle at rest (local up)
    assert w.state(0).landed_state is LandedState.ON_GROUND and not w.state(0).armed
    assert w.arm(0).accepted
    assert w.takeoff(0, 80.0).accepted
    assert w.state(0).landed_state is LandedState.TAKEOFF
    # the CG climbs to 80 m above the ground it rested on (CG 0.195 m above it at rest)
    target = ground_up - 0.195 + 80.0
    t_reach = None
    while w.time_s < 45.0:
        w.run_for(0.1)
        s = w.state(0)
        if t_reach is None and abs(_alt(s) - target) <= 0.5:
            t_reach = s.time_s
    assert t_reach is not None
    hold = []
    for _ in range(50):  # 5 s of hold
        w.run_for(0.1)
        hold.append(_alt(w.state(0)) - target)
    s = w.state(0)
    assert s.mode is Mode.HOLD and s.vtol_state is VtolState.MC and s.landed_state is LandedState.IN_AIR
    assert w.transition(0, True).accepted
    t0, z0 = w.time_s, _alt(s)
    lowest, t_fw = z0, None
    g = _Guidance(w, 10.0, (0.0, 15.0, 0.0), z0)
    while w.time_s < t0 + P.vtol.vt_trans_timeout + 5.0:
        w.run_for(0.1)
        s = w.state(0)
        lowest = min(lowest, _alt(s))
        if t_fw is None and s.vtol_state is VtolState.FW:
            t_fw = s.time_s - t0
    assert s.mode is Mode.HOLD  # loitering after the transition
    g.enter_offboard()
    log = g.fly(40.0)
    v_tail = np.array([s.airspeed_m_s for s in log[-100:]])
    alt_tail = np.array([_alt(s) - z0 for s in log[-100:]])
    print(f"takeoff: 80 m ± 0.5 reached at {t_reach:.1f} s, hold {min(hold):+.2f}..{max(hold):+.2f} m; "
          f"front transition {t_fw:.1f} s, lowest {z0 - lowest:.2f} m below start; cruise airspeed "
          f"{v_tail.min():.2f}..{v_tail.max():.2f} m/s, "
          f"altitude {alt_tail.min():+.2f}..{alt_tail.max():+.2f} m")
    assert 25.0 <= t_reach <= 35.0
    assert max(abs(h) for h in hold) <= 0.5
    assert t_fw is not None and t_fw <= P.vtol.vt_trans_timeout
    assert z0 - lowest <= 10.0
    assert np.abs(v_tail - 15.0).max() <= 1.0
    assert log[-1].vtol_state is VtolState.FW and log[-1].mode is Mode.OFFBOARD


def _loss_time(w: World, i: int = 0) -> float:
    for e in reversed(w.vehicle(i).events):
        if e.text.startswith("failsafe"):
            return e.time_s
    raise AssertionError("no failsafe")


def test_setpoint_loss_in_fw_offboard_triggers_rtl() -> None:
    w = _cruise_world()
    g = _Guidance(w, 20.0, (0.0, 15.0, 0.0), _alt(w.state(0)))
    g.enter_offboard()
    g.fly(5.0)
    t_stop = w.time_s - g.dt  # the last setpoint went out one guidance tick ago
    w.run_for(P.com_of_loss_t - 0.1)
    assert w.state(0).mode is Mode.OFFBOARD  # not before the timeout
    w.run_for(0.6)
    t_fs = _loss_time(w)
    print(f"FW setpoint loss: failsafe {t_fs - t_stop:.3f} s after the last setpoint")
    assert w.state(0).mode is Mode.RTL
    assert P.com_of_loss_t <= t_fs - t_stop <= P.com_of_loss_t + 0.5
    # RTL in FW: fly home and loiter there at RTL_RETURN_ALT or higher
    w.run_for(90.0)
    s = w.state(0)
    home = w.vehicle(0).home_ned
    r = math.hypot(s.position_ned_m[0] - home[0], s.position_ned_m[1] - home[1])
    assert s.mode is Mode.RTL and s.vtol_state is VtolState.FW
    assert abs(r - P.nav_loiter_rad) < 10.0


def test_setpoint_loss_in_mc_offboard_and_hold_choice() -> None:
    params = dataclasses.replace(P, com_obl_rc_act=FailsafeAction.HOLD)
    w = World(WorldConfig(placements=(Placement(alt_agl_m=30.0),), params=params))
    w.run_for(3.0)  # rotors spin up, HOLD catches the drop
    assert w.state(0).vtol_state is VtolState.MC
    for _ in range(10):
        w.set_position_target(0, velocity_ned=(2.0, 0.0, 0.0))
        w.run_for(0.1)
    assert w.set_mode(0, Mode.OFFBOARD).accepted
    for _ in range(50):
        w.set_position_target(0, velocity_ned=(2.0, 0.0, 0.0))
        w.run_for(0.1)
    s = w.state(0)
    assert s.velocity_ned_m_s[0] == pytest.approx(2.0, abs=0.2)
    t_stop = w.time_s - 0.1
    w.run_for(P.com_of_loss_t + 0.5)
    t_fs = _loss_time(w)
    print(f"MC setpoint loss: failsafe (HOLD) {t_fs - t_stop:.3f} s after the last setpoint")
    assert w.state(0).mode is Mode.HOLD
    assert P.com_of_loss_t <= t_fs - t_stop <= P.com_of_loss_t + 0.5


def test_offboard_entry_needs_a_stream() -> None:
    w = _cruise_world()
    ack = w.set_mode(0, Mode.OFFBOARD)
    assert ack.result is Result.DENIED and "no offboard setpoint stream" in ack.reason
    w.set_attitude_target(0, euler_to_quat(0.0, 0.0, 0.0), 0.6)
    ack = w.set_mode(0, Mode.OFFBOARD)
    assert ack.result is Result.DENIED and "younger" in ack.reason
    # velocity setpoints are not followed in FW flight: they do not open OFFBOARD there
    w2 = _cruise_world()
    for _ in range(10):
        w2.set_position_target(0, velocity_ned=(15.0, 0.0, 0.0))
        w2.run_for(0.1)
    assert w2.set_mode(0, Mode.OFFBOARD).result is Result.DENIED
    g = _Guidance(w, 10.0, (0.0, 15.0, 0.0), _alt(w.state(0)))
    g.enter_offboard()


def test_mc_rtl_returns_and_lands_then_disarms() -> None:
    w = World(WorldConfig())
    assert w.arm(0).accepted and w.takeoff(0, 15.0).accepted
    w.run_for(10.0)
    for _ in range(10):
        w.set_position_target(0, position_ned=(20.0, 10.0, -25.0))
        w.run_for(0.1)
    assert w.set_mode(0, Mode.OFFBOARD).accepted
    for _ in range(150):
        w.set_position_target(0, position_ned=(20.0, 10.0, -25.0))
        w.run_for(0.1)
    s = w.state(0)
    assert s.position_ned_m == pytest.approx((20.0, 10.0, -25.0), abs=0.5)
    assert w.set_mode(0, Mode.RTL).accepted
    modes = set()
    while w.time_s < 200.0 and w.state(0).armed:
        w.run_for(0.5)
        modes.add(w.state(0).mode)
    s = w.state(0)
    assert Mode.LAND in modes and not s.armed and s.mode is Mode.DISARMED
    assert s.landed_state is LandedState.ON_GROUND
    assert math.hypot(*s.position_ned_m[:2]) < 1.5


def test_land_from_fw_back_transitions_first() -> None:
    w = World(WorldConfig(placements=(Placement(alt_agl_m=40.0, airspeed_m_s=15.0, pitch_deg=3.4),)))
    w.run_for(2.0)
    assert w.set_mode(0, Mode.LAND).accepted
    seen = set()
    lowest = math.inf
    while w.time_s < 120.0 and w.state(0).armed:
        w.run_for(0.2)
        s = w.state(0)
        seen.add(s.vtol_state)
        if s.vtol_state is VtolState.TRANSITION_TO_MC:
            lowest = min(lowest, s.alt_agl_m)
    assert VtolState.TRANSITION_TO_MC in seen and not w.state(0).armed
    assert lowest > 25.0  # the back transition keeps most of its altitude


def test_hold_after_transition_is_a_loiter_circle() -> None:
    w = _cruise_world()
    v = w.vehicle(0)
    alt0 = _alt(w.state(0))
    w.run_for(60.0)
    c = v.navigator.loiter_center
    radii = []
    for _ in range(100):
        w.run_for(0.2)
        s = w.state(0)
        radii.append(math.hypot(s.position_ned_m[0] - c[0], s.position_ned_m[1] - c[1]))
        assert abs(_alt(s) - alt0) < 2.0
    print(f"loiter radius {min(radii):.1f}..{max(radii):.1f} m (NAV_LOITER_RAD {P.nav_loiter_rad:g})")
    assert abs(np.mean(radii) - P.nav_loiter_rad) < 5.0 and np.ptp(radii) < 10.0


# ------------------------------------------------------------------ bad input


def test_commands_in_the_wrong_mode_are_denied_and_the_sim_runs_on() -> None:
    w = World(WorldConfig())
    cases = [
        (w.transition(0, True), "disarmed"),
        (w.takeoff(0, 50.0), "arm first"),
        (w.set_mode(0, Mode.OFFBOARD), "arm first"),
        (w.set_mode(0, Mode.HOLD), "arm first"),
    ]
    assert w.arm(0).accepted
    cases += [
        (w.transition(0, True), "landed"),
        (w.set_mode(0, Mode.RTL), "landed"),
        (w.takeoff(0, math.nan), "finite"),
        (w.takeoff(0, -5.0), "> 0"),
        (w.set_mode(0, "HOLD"), "must be a Mode"),  # type: ignore[arg-type]
        (w.set_mode(0, Mode.TRANSITION), "transition()"),
        (w.set_mode(0, Mode.DISARMED), "disarm()"),
    ]
    assert w.takeoff(0, 30.0).accepted
    w.run_for(3.0)
    cases += [(w.transition(0, True), "takeoff climb in progress"),
              (w.disarm(0), "in the air"),
              (w.arm(0), "already armed")]
    for ack, why in cases:
        assert why in ack.reason, ack
    assert all(a.result in (Result.DENIED, Result.ACCEPTED) for a, _ in cases)
    assert [a.result for a, _ in cases][-1] is Result.ACCEPTED  # arm when armed: accepted, noted
    w.run_for(2.0)
    s = w.state(0)
    assert s.mode is Mode.TAKEOFF and s.armed and all(math.isfinite(x) for x in s.position_ned_m)
    assert any("DENIED" in e.text for e in w.vehicle(0).events)


@pytest.mark.parametrize(("q", "thrust", "msg"), [
    ((math.nan, 0.0, 0.0, 0.0), 0.5, "finite"),
    ((1.0, 0.0, 0.0, 0.0), math.nan, "thrust"),
    ((1.0, 0.0, 0.0, 0.0), 1.2, "within [0, 1]"),
    ((1.0, 0.0, 0.0, 0.0), -0.1, "within [0, 1]"),
    ((2.0, 0.0, 0.0, 0.0), 0.5, "unit quaternion"),
    ((1.0, 0.0, 0.0), 0.5, "4 values"),
    ("wxyz", 0.5, "sequence"),
    ((1.0, 0.0, 0.0, 0.0), "0.5", "thrust"),
])
def test_bad_attitude_setpoints_are_refused(q: object, thrust: object, msg: str) -> None:
    w = _cruise_world()
    w.set_attitude_target(0, (1.0, 0.0, 0.0, 0.0), 0.6)
    with pytest.raises(SetpointError, match=msg.replace("[", r"\[").replace("]", r"\]")):
        w.set_attitude_target(0, q, thrust)  # type: ignore[arg-type]
    assert w.vehicle(0).offboard.attitude == (0.0, 0.0, 0.0, 0.6)  # the last good setpoint stands
    w.run_for(1.0)
    assert math.isfinite(w.state(0).airspeed_m_s)


@pytest.mark.parametrize("kw", [
    {}, {"position_ned": (0.0, math.nan, -10.0)}, {"velocity_ned": (math.inf, 0.0, 0.0)},
    {"position_ned": (0.0, 0.0)}, {"velocity_ned": (1.0, 0.0, 0.0), "yaw": math.nan},
])
def test_bad_position_setpoints_are_refused(kw: dict[str, object]) -> None:
    w = World(WorldConfig())
    with pytest.raises(SetpointError):
        w.set_position_target(0, **kw)  # type: ignore[arg-type]
    assert w.vehicle(0).offboard.position is None
    w.step()


def test_bad_vehicle_params() -> None:
    with pytest.raises(VehicleParamError, match="com_of_loss_t"):
        VehicleParams(com_of_loss_t=0.0)
    with pytest.raises(VehicleParamError, match="nav_loiter_rad"):
        VehicleParams(nav_loiter_rad=math.nan)
    with pytest.raises(VehicleParamError, match="com_obl_rc_act"):
        VehicleParams(com_obl_rc_act="RTL")  # type: ignore[arg-type]
    assert isinstance(VehicleParamError("x"), ValueError)


# ------------------------------------------------------------------ state out


def test_state_is_frozen_and_consistent() -> None:
    w = _cruise_world()
    w.run_for(3.0)
    s = w.state(0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.armed = False  # type: ignore[misc]
    assert quat_to_euler(s.quat_wxyz) == pytest.approx(s.euler_rad, abs=1e-9)
    assert -math.pi < s.euler_rad[2] <= math.pi
    assert w.ltp.to_ned(s.lat_deg, s.lon_deg, s.alt_msl_m) == pytest.approx(s.position_ned_m)
    assert s.landed_state is LandedState.IN_AIR and s.armed and s.mode is Mode.HOLD
    assert s.vtol_state is VtolState.FW and 0.0 <= s.throttle <= 1.0


def test_disarm_force_must_be_a_bool() -> None:
    w = _cruise_world()
    ack = w.disarm(0, "yes")  # type: ignore[arg-type]
    assert ack.result is Result.DENIED and "force must be a bool" in ack.reason
    w.run_for(0.5)
    assert w.state(0).armed and w.state(0).mode is Mode.HOLD


def test_numpy_setpoints_are_accepted() -> None:
    w = _cruise_world()
    w.set_attitude_target(0, np.array(euler_to_quat(0.0, 0.05, 0.0), dtype=np.float32).astype(np.float64),
                          np.float32(0.6))
    att = w.vehicle(0).offboard.attitude
    assert att is not None and att[3] == pytest.approx(0.6)
    w.set_position_target(0, velocity_ned=np.array([1.0, 0.0, 0.0], dtype=np.float32), yaw=np.float32(0.1))
    assert w.vehicle(0).offboard.position[1] == (1.0, 0.0, 0.0)


def test_a_non_finite_aircraft_state_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    from sim.errors import SimDivergedError

    w = _cruise_world()
    w.run_for(0.1)
    ac = w.vehicle(0).aircraft
    real = ac.attitude_rates
    monkeypatch.setattr(ac, "attitude_rates", lambda: (math.nan, *real()[1:]))
    with pytest.raises(SimDivergedError, match=r"quadplane at t = .* non-finite state \(roll must be finite"):
        w.run_for(0.1)


def test_new_parameters_reach_every_part() -> None:
    v = World(WorldConfig()).vehicle(0)
    v.params = dataclasses.replace(v.params, com_of_loss_t=2.5, rtl_return_alt=40.0, idle_thr=0.1)
    assert v.commander.params is v.navigator.params is v.controllers.params is v.params
    assert v.params.com_of_loss_t == 2.5


def test_firmware_defaults_are_the_airframe_set() -> None:
    """The simulated firmware flies autopilot.AirframeParams' trims, the set the flight client uses."""
    from autopilot import AirframeParams

    a, v = AirframeParams(), VehicleParams()
    assert (v.tecs, v.fw_attitude, v.mc_position) == (a.tecs, a.fw_attitude, a.mc_position)
