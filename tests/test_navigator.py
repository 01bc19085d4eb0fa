"""The navigator on its own (no aircraft): the setpoints of take-off, hold, loiter, RTL and land,
checked against values worked out by hand from the parameters."""

from __future__ import annotations

import math

import pytest

from autopilot import G
from autopilot.modes import Mode, VtolState
from sim.vehicle.navigator import Navigator, loiter_roll
from sim.vehicle.records import VehicleParams

# home 420 m MSL over flat terrain: the vehicle rests 0.2 m above the terrain (skids), down = -0.2 m
HOME = (0.0, 0.0, -0.2)
P = VehicleParams(rtl_return_alt=60.0, nav_loiter_rad=80.0, mpc_land_speed=0.7)


def _nav(params: VehicleParams = P) -> Navigator:
    return Navigator(params, HOME, 0.2, 0.3)


def test_starts_holding_home() -> None:
    n = _nav()
    assert n.home == HOME and n.ground_down == pytest.approx(0.0)
    sp = n.mc_setpoint(Mode.HOLD, HOME)
    assert (sp.position, sp.velocity_ff, sp.takeoff, sp.next_mode) == (HOME, (0, 0, 0), False, None)
    assert sp.yaw == pytest.approx(0.3)


def test_takeoff_climbs_over_home_then_holds() -> None:
    n = _nav()
    n.start_takeoff(30.0, on_ground=True, position=(0.4, -0.3, -0.2))
    sp = n.mc_setpoint(Mode.TAKEOFF, (0.4, -0.3, -10.0))
    assert sp.position == (0.0, 0.0, -30.0) and sp.takeoff and sp.next_mode is None
    done = n.mc_setpoint(Mode.TAKEOFF, (0.1, 0.0, -29.6))
    assert done.takeoff and (done.next_mode, done.why) == (Mode.HOLD, "takeoff altitude reached")
    n.start_takeoff(50.0, on_ground=False, position=(5.0, 6.0, -30.0))  # in the air: climb where it is
    assert n.mc_setpoint(Mode.TAKEOFF, (5.0, 6.0, -30.0)).position == (5.0, 6.0, -50.0)


def test_mc_rtl_climbs_then_returns_then_lands() -> None:
    n = _nav()
    pos = (120.0, -50.0, -30.0)
    n.start_rtl(VtolState.MC, pos, 1.0)
    # below RTL_RETURN_ALT: climb where it is to 60 m above home's terrain
    climb = n.mc_setpoint(Mode.RTL, pos)
    assert climb.position == (120.0, -50.0, -60.0) and climb.next_mode is None
    assert climb.yaw == pytest.approx(1.0)
    # within 1 m of the return height: fly home at that height
    back = n.mc_setpoint(Mode.RTL, (120.0, -50.0, -59.2))
    assert back.position == (0.0, 0.0, -60.0) and back.next_mode is None
    assert n.hold_position == (0.0, 0.0, -60.0)  # held from now on
    assert n.mc_setpoint(Mode.RTL, (60.0, -25.0, -57.0)).position == (0.0, 0.0, -60.0)
    # over home: land
    home = n.mc_setpoint(Mode.RTL, (0.6, 0.5, -60.0))
    assert (home.next_mode, home.why) == (Mode.LAND, "home reached")


def test_rtl_above_the_return_altitude_keeps_its_altitude() -> None:
    n = _nav()
    n.start_rtl(VtolState.MC, (10.0, 10.0, -100.0), 0.0)
    assert n.hold_position == (10.0, 10.0, -100.0)
    fw = _nav()
    fw.start_rtl(VtolState.FW, (300.0, 0.0, -40.0), 0.0)  # FW: loiter over home at >= 60 m
    assert fw.loiter_center == (0.0, 0.0) and fw.loiter_alt == pytest.approx(60.0)


def test_land_descends_where_it_is_at_mpc_land_speed() -> None:
    n = _nav()
    n.start_land(VtolState.MC, (7.0, 8.0, -20.0), 0.5)
    sp = n.mc_setpoint(Mode.LAND, (7.2, 8.1, -15.0))
    assert sp.position == (7.0, 8.0, -15.0) and sp.velocity_ff == (0.0, 0.0, 0.7)
    assert sp.yaw == pytest.approx(0.5) and sp.next_mode is None
    fw = _nav()
    fw.start_land(VtolState.FW, (7.0, 8.0, -40.0), 4.0)  # FW: back transition at this height first
    assert fw.transition_down == -40.0 and fw.transition_yaw == pytest.approx(4.0 - 2 * math.pi)


def test_loiter_circle_is_tangent_to_the_course_with_its_centre_to_the_right() -> None:
    n = _nav()
    n.start_loiter((100.0, 0.0, -50.0), (15.0, 0.0), 50.0, 2.0)  # flying north
    assert n.loiter_center == pytest.approx((100.0, 80.0)) and n.loiter_alt == 50.0
    n.start_loiter((0.0, 0.0, -50.0), (0.0, -15.0), 50.0, 2.0)  # flying west: centre to the north
    assert n.loiter_center == pytest.approx((80.0, 0.0))
    n.start_loiter((0.0, 0.0, -50.0), (0.5, 0.0), 50.0, math.pi / 2)  # slow: the heading (east) is the course
    assert n.loiter_center == pytest.approx((-80.0, 0.0))


def test_hold_is_a_hover_or_a_loiter() -> None:
    from types import SimpleNamespace

    s = SimpleNamespace(vel_ned_m_s=(0.0, 15.0, 0.0), euler_rad=(0.0, 0.0, 1.5))
    n = _nav()
    n.start_hold(VtolState.MC, (3.0, 4.0, -20.0), s)  # type: ignore[arg-type]
    assert n.hold_position == (3.0, 4.0, -20.0) and n.hold_yaw == pytest.approx(1.5)
    n.start_hold(VtolState.FW, (3.0, 4.0, -20.0), s)  # type: ignore[arg-type]
    assert n.loiter_center == pytest.approx((-77.0, 4.0)) and n.loiter_alt == 20.0  # east: centre south


def test_transition_holds_its_height_and_heading() -> None:
    n = _nav()
    n.start_transition(VtolState.MC, (0.0, 0.0, -40.0), 0.2)
    assert n.transition_down == -40.0 and n.transition_yaw == pytest.approx(0.2)
    n.loiter_alt = 70.0
    n.start_transition(VtolState.FW, (0.0, 0.0, -65.0), 0.2)  # back: at the loiter's height
    assert n.transition_down == -70.0
    n.transition_ended_in_mc((5.0, 6.0, -66.0), 0.1)
    assert n.hold_position == (5.0, 6.0, -70.0) and n.hold_yaw == pytest.approx(0.1)


def test_loiter_roll_on_the_circle_is_the_coordinated_turn() -> None:
    v, r = 15.0, 80.0
    # on the circle east of the centre, flying its clockwise tangent (south)
    phi = loiter_roll(0.0, r, -v, 0.0, (0.0, 0.0), r, 0.03, 1.0, math.radians(40))
    assert phi == pytest.approx(math.atan(v * v / (r * G)))
    n = _nav()
    n.loiter_center = (0.0, 0.0)
    assert n.loiter_roll((0.0, 80.0, -50.0), (-15.0, 0.0, 0.0)) == pytest.approx(phi)
    # far outside, flying away: the roll saturates at FW_R_LIM, turning back
    roll_lim = math.radians(P.lateral.fw_r_lim)
    assert n.loiter_roll((0.0, 1000.0, -50.0), (0.0, 15.0, 0.0)) == pytest.approx(roll_lim)
    assert loiter_roll(0.0, 0.0, 15.0, 0.0, (0.0, 0.0), r, 0.03, 1.0, 0.7) == 0.0  # at the centre: level


def test_loiter_roll_law() -> None:
    lim = math.radians(40.0)
    # on the circle north of the centre, flying the clockwise tangent (east): the circle's own bank
    r = loiter_roll(80.0, 0.0, 0.0, 15.0, (0.0, 0.0), 80.0, 0.03, 0.5, lim)
    assert r == pytest.approx(math.atan(15.0**2 / (9.80665 * 80.0)), abs=1e-6)
    # far away, flying away from the centre: turn hard (limited)
    assert abs(loiter_roll(2000.0, 0.0, 15.0, 0.0, (0.0, 0.0), 80.0, 0.03, 0.5, lim)) == pytest.approx(lim)
    assert loiter_roll(0.0, 0.0, 0.0, 0.0, (0.0, 0.0), 80.0, 0.03, 0.5, lim) == 0.0  # no ground speed: level


def test_new_parameters_reach_the_navigator() -> None:
    n = _nav()
    n.params = VehicleParams(mpc_land_speed=1.5, rtl_return_alt=30.0)
    assert n.mc_setpoint(Mode.LAND, (0.0, 0.0, -10.0)).velocity_ff == (0.0, 0.0, 1.5)
    n.start_rtl(VtolState.MC, (0.0, 0.0, -10.0), 0.0)
    assert n.hold_position == (0.0, 0.0, -30.0)
