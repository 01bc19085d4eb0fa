"""The simulated VTOL in multicopter flight in a 10 m/s wind, from 8 directions (issue 14): it
weathervanes (nose into the wind), hovers, takes off, transitions both ways and lands.

The air: a steady wind, alone or with JSBSim's MIL-F-8785C turbulence. JSBSim keys that model's
low-altitude branch on the height above *sea level*, so these worlds put the origin at sea level:
at 80 m the intensities are then the specification's for the wind at 20 ft, W20 = 15 kt (light)
or 30 kt (moderate): σ_w = 0.1·W20, σ_u = σ_v = σ_w/(0.177 + 0.000823·h_ft)^0.4 (docs/sim.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.modes import Mode, VtolState
from sim.vehicle import Vehicle
from sim.world import GeodeticOrigin, Turbulence, World, WorldConfig

KT = 0.514444  # [m/s]
LIGHT = Turbulence("milspec", 15 * KT, 3)
MODERATE = Turbulence("milspec", 30 * KT, 4)
DIRECTIONS = range(0, 360, 45)  # [deg] where the wind blows to
WIND = 10.0  # [m/s]


def _world(to_deg: float, turbulence: Turbulence | None, seed: int = 0) -> World:
    a = math.radians(to_deg)
    return World(WorldConfig(wind_ned_m_s=(WIND * math.cos(a), WIND * math.sin(a), 0.0),
                             turbulence=turbulence, seed=seed, origin=GeodeticOrigin(alt_m=0.0)))


def _into_wind_error_deg(yaw: float, to_deg: float) -> float:
    """How far the nose is from pointing where the wind comes from."""
    return abs(math.degrees(math.remainder(yaw - math.radians(to_deg + 180.0), 2 * math.pi)))


def _taken_off(to_deg: float, turbulence: Turbulence | None) -> tuple[World, Vehicle]:
    """A world with the wind blowing to ``to_deg`` and its vehicle armed and taken off to 80 m."""
    w = _world(to_deg, turbulence)
    v = w.vehicle(0)
    assert w.arm(0).accepted and w.takeoff(0, 80.0).accepted
    while v.mode is not Mode.HOLD:
        w.run_for(0.1)
        assert w.time_s < 60.0, "take-off did not reach 80 m within 60 s"
    return w, v


def _hover(to_deg: float, turbulence: Turbulence | None, hold_s: float = 60.0):
    """Take off to 80 m, then hover ``hold_s``: (position errors (N, 3) m, |roll|, |pitch| (deg), yaws)."""
    w, v = _taken_off(to_deg, turbulence)
    w.run_for(5.0)  # the hold point settles: the take-off hands over within 0.5 m of 80 m
    ref = np.array(v.navigator.hold_position)
    err, att, yaws = [], [], []
    for _ in range(round(hold_s / 0.02)):
        w.run_for(0.02)
        s = v.state()
        err.append(np.array(s.position_ned_m) - ref)
        att.append(np.degrees(np.abs(s.euler_rad[:2])))
        yaws.append(s.euler_rad[2])
    return np.array(err), np.array(att), np.array(yaws)


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt((e**2).sum(axis=1).mean()))


@pytest.mark.parametrize("to_deg", DIRECTIONS)
def test_hovers_in_a_steady_10_m_s_wind_nose_into_it(to_deg: float) -> None:
    err, att, yaws = _hover(to_deg, None)
    assert _rms(err) <= 2.0  # the bound (measured ≤ 0.12 m)
    assert att.max() <= 15.0  # the bound (measured ≤ 3.1°)
    # weathervane: the residual roll within WV_ROLL_MIN = 1° leaves the nose a few degrees off
    # (a 1° lean holds the side force of a ~4° sideslip at 10 m/s; measured ≤ 2°); 15° is clear of it
    assert _into_wind_error_deg(float(yaws[-1]), to_deg) <= 15.0


@pytest.mark.parametrize("to_deg", DIRECTIONS)
def test_hovers_within_2_m_and_15_degrees_in_light_turbulence(to_deg: float) -> None:
    err, att, _ = _hover(to_deg, LIGHT)
    assert _rms(err) <= 2.0  # measured ≤ 0.33 m over seeds 0-2
    assert att.max() <= 15.0  # measured ≤ 7.6°


@pytest.mark.parametrize("to_deg", DIRECTIONS)
def test_holds_attitude_and_horizontal_position_in_moderate_turbulence(to_deg: float) -> None:
    # horizontally only: vertically the wing's gust lift (±0.6 g per σ_w at 10 m/s) saturates the
    # lift rotors at times and the height wanders, up to 2.75 m rms (docs/sim.md)
    err, att, _ = _hover(to_deg, MODERATE)
    assert _rms(err[:, :2]) <= 2.0  # measured ≤ 0.27 m over seeds 0-2
    assert att.max() <= 15.0  # measured ≤ 8.1° (the surfaces help the rotors, VT_ELEV_MC_LOCK = 0)


def _cycle(to_deg: float, turbulence: Turbulence | None) -> None:
    """Take off, hover, transition to FW, loiter, LAND (back transition, descent), disarm."""
    w, v = _taken_off(to_deg, turbulence)
    w.run_for(10.0)
    yaw0 = v.state().euler_rad[2]
    assert w.transition(0, True).accepted
    while v.vtol_state is not VtolState.FW:
        w.run_for(0.1)
        assert v.vtol_state is not VtolState.MC, f"front transition failed: {v.events[-3:]}"
    assert _into_wind_error_deg(yaw0, to_deg) <= 20.0  # the front transition starts into the wind
    assert abs(-v.position_ned[2] - 80.0) < 5.0
    w.run_for(30.0)
    assert w.set_mode(0, Mode.LAND).accepted
    while v.armed:
        w.run_for(0.1)
        assert w.time_s < 400.0, f"not landed: {v!r}"
    texts = [e.text for e in v.events]
    assert "VTOL mc_reached" in texts and texts[-1].endswith("landed")


@pytest.mark.slow
@pytest.mark.parametrize("to_deg", DIRECTIONS)
def test_takes_off_transitions_both_ways_and_lands_in_a_10_m_s_wind(to_deg: float) -> None:
    _cycle(to_deg, None)


@pytest.mark.slow
@pytest.mark.parametrize("to_deg", DIRECTIONS)
def test_takes_off_transitions_both_ways_and_lands_in_10_m_s_with_light_turbulence(to_deg: float) -> None:
    _cycle(to_deg, LIGHT)


def test_the_model_s_lateral_aerodynamics_are_stable() -> None:
    """Wind from the right of a fixed-wing at 15 m/s (sideslip β > 0): the fin yaws the nose into it
    (Cn > 0), the dihedral rolls away from it (Cl < 0), the side force pushes left (CY < 0)."""
    from sim.aircraft import Aircraft, InitialConditions

    ac = Aircraft(ic=InitialConditions(alt_agl_m=100.0, airspeed_m_s=15.0, heading_deg=0.0))
    ac.set_wind_ned(0.0, -5.0, 0.0)  # air moving west: it comes from the east, the right
    ac.step()
    assert ac.get_property("aero/beta-rad") > 0.0
    assert ac.get_property("aero/moment/Cn_beta") > 0.0
    assert ac.get_property("aero/moment/Cl_beta") < 0.0
    assert ac.get_property("aero/force/CY_beta") < 0.0
