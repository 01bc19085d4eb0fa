"""The navigator of a simulated vehicle (PX4's ``navigator`` module): the setpoints of the automatic
modes — hold, take-off, loiter, return, land — and where a transition holds altitude and heading.
It turns the active mode into setpoints; it flies nothing.

The one law ``autopilot/`` lacks, the fixed-wing loiter/return navigation, is :func:`loiter_roll`
(a circular vector field plus the coordinated-turn roll of (37)).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from autopilot import wrap_pi
from autopilot.lateral import G
from autopilot.modes import Mode, VtolState
from autopilot.weathervane import weathervane_yaw_rate
from sim.aircraft import AircraftState
from sim.vehicle.records import Vec3, VehicleParams

__all__ = ["McSetpoint", "Navigator", "loiter_roll"]

_ZERO3 = (0.0, 0.0, 0.0)
WV_LEAD_RAD = 0.5  # [rad] how far the weathervane heading setpoint may lead the heading


def loiter_roll(north: float, east: float, v_north: float, v_east: float, center: tuple[float, float],
                radius: float, k: float, k_psi: float, roll_lim: float) -> float:
    """Roll setpoint (rad) that flies a clockwise circle (seen from above) about ``center`` (NED m).

    The desired course is the circle's tangent turned toward the circle by ``atan(k·(r − R))`` (a
    circular vector field: far away it points at the centre, so the same law flies home); the roll is
    (37) on the course error plus the circle's coordinated-turn feed-forward ``V²/R``, which fades
    out away from the circle. Courses come from the ground velocity, so wind is handled.
    """
    dn, de = north - center[0], east - center[1]
    r = math.hypot(dn, de)
    vg = math.hypot(v_north, v_east)
    if r < 1e-6 or vg < 1.0:
        return 0.0
    err = r - radius
    course_t = math.atan2(dn, -de)  # clockwise tangent (-de, dn)/r, as atan2(east, north)
    course_d = course_t + math.atan(k * err)
    fade = max(0.0, 1.0 - abs(err) / radius)
    turn_rate = vg / radius * fade + k_psi * wrap_pi(course_d - math.atan2(v_east, v_north))
    phi = math.atan(vg * turn_rate / G)
    return max(-roll_lim, min(roll_lim, phi))


class McSetpoint(NamedTuple):
    """A multicopter position-loop setpoint (NED, m, m/s, rad) and the mode the navigator hands over
    to when the active mode has done its job (None while it has not)."""

    position: Vec3
    velocity_ff: Vec3
    yaw: float
    takeoff: bool
    next_mode: Mode | None = None
    why: str = ""


class Navigator:
    """Targets of one vehicle, in the team's local NED frame: home, the hold point and heading, the
    take-off height, the loiter circle, and the height and heading a transition holds.

    ``position`` and ``alt_agl_m`` at construction fix home and the terrain under it.
    """

    def __init__(self, params: VehicleParams, position: Vec3, alt_agl_m: float, yaw: float) -> None:
        self.params = params
        self.home = position
        self.ground_down = position[2] + alt_agl_m  # down of the terrain under home
        self.hold_position = position
        self.hold_yaw = wrap_pi(yaw)
        self.takeoff_down = position[2]
        self.loiter_center = (position[0], position[1])
        self.loiter_alt = -position[2]
        self.transition_down = position[2]
        self.transition_yaw = self.hold_yaw
        self._roll_lim = math.radians(params.lateral.fw_r_lim)

    # ----------------------------------------------------------------- mode activations
    def hold_here(self, position: Vec3, yaw: float) -> None:
        self.hold_position = position
        self.hold_yaw = wrap_pi(yaw)

    def start_loiter(self, position: Vec3, v_ne: tuple[float, float], alt: float, yaw: float) -> None:
        """Loiter clockwise with the circle tangent to the current course (centre to the right); the
        course is ``yaw`` when slower than 1 m/s over ground."""
        course = math.atan2(v_ne[1], v_ne[0]) if math.hypot(*v_ne) > 1.0 else yaw
        r = self.params.nav_loiter_rad
        self.loiter_center = (position[0] - r * math.sin(course), position[1] + r * math.cos(course))
        self.loiter_alt = alt

    def start_hold(self, vtol_state: VtolState, position: Vec3, s: AircraftState) -> None:
        """Fixed-wing: loiter here at this altitude; otherwise hover here."""
        if vtol_state is VtolState.FW:
            self.start_loiter(position, (s.vel_ned_m_s[0], s.vel_ned_m_s[1]), -position[2], s.euler_rad[2])
        else:
            self.hold_here(position, s.euler_rad[2])

    def start_takeoff(self, altitude_m: float, on_ground: bool, position: Vec3) -> None:
        """Climb to ``altitude_m`` above home's terrain, over home from the ground, else over here."""
        self.takeoff_down = self.ground_down - float(altitude_m)
        self.hold_position = (self.home[0], self.home[1], self.takeoff_down) if on_ground else \
            (position[0], position[1], self.takeoff_down)

    def start_transition(self, vtol_state: VtolState, position: Vec3, yaw: float) -> None:
        """Hold this height (a back transition: the loiter's) and heading through the transition."""
        self.transition_down = position[2] if vtol_state is VtolState.MC else -self.loiter_alt
        self.transition_yaw = wrap_pi(yaw)

    def start_rtl(self, vtol_state: VtolState, position: Vec3, yaw: float) -> None:
        """Return at RTL_RETURN_ALT above home at least: fixed-wing loiters over home, MC climbs here
        first (:meth:`mc_setpoint` then flies it home)."""
        home_alt = -self.ground_down + self.params.rtl_return_alt
        alt = max(-position[2], home_alt)
        if vtol_state is VtolState.FW:
            self.loiter_center = (self.home[0], self.home[1])
            self.loiter_alt = alt
        else:
            self.hold_position = (position[0], position[1], -alt)
            self.hold_yaw = wrap_pi(yaw)

    def start_land(self, vtol_state: VtolState, position: Vec3, yaw: float) -> None:
        """Descend here; not yet MC: hold this height and heading through the back transition first."""
        self.hold_here(position, yaw)
        if vtol_state is not VtolState.MC:
            self.transition_down = position[2]
            self.transition_yaw = self.hold_yaw

    def transition_ended_in_mc(self, position: Vec3, yaw: float) -> None:
        """Hover where the (back, timed-out or aborted) transition left the vehicle, at its height."""
        self.hold_position = (position[0], position[1], self.transition_down)
        self.hold_yaw = wrap_pi(yaw)

    # ----------------------------------------------------------------- setpoints (position-loop rate)
    def mc_setpoint(self, mode: Mode, position: Vec3) -> McSetpoint:
        """The multicopter setpoint of ``mode`` (HOLD, TAKEOFF, RTL, LAND; any other mode holds)."""
        pos = position
        sp, yaw = self.hold_position, self.hold_yaw
        if mode is Mode.TAKEOFF:
            if abs(pos[2] - self.takeoff_down) < 0.5:
                return McSetpoint(sp, _ZERO3, yaw, True, Mode.HOLD, "takeoff altitude reached")
            return McSetpoint(sp, _ZERO3, yaw, True)
        if mode is Mode.RTL:
            home = self.home
            if abs(pos[2] - sp[2]) < 1.0:  # at the return height: fly home
                self.hold_position = sp = (home[0], home[1], sp[2])
            if math.hypot(pos[0] - home[0], pos[1] - home[1]) < 1.0:
                return McSetpoint(sp, _ZERO3, yaw, False, Mode.LAND, "home reached")
            return McSetpoint(sp, _ZERO3, yaw, False)
        if mode is Mode.LAND:
            return McSetpoint((sp[0], sp[1], pos[2]), (0.0, 0.0, self.params.mpc_land_speed), yaw, False)
        return McSetpoint(sp, _ZERO3, yaw, False)

    def weathervane(self, dt: float, thrust_ned: Vec3, yaw: float) -> float:
        """Turn the hover heading by the weathervane yaw rate over ``dt`` (s), from the last thrust
        setpoint and the vehicle's ``yaw``; returns the new heading setpoint (rad)."""
        rate = weathervane_yaw_rate(thrust_ned, yaw, self.params.weathervane)
        if rate:
            # a heading the rotors cannot follow is not run ahead of: at most WV_LEAD_RAD from yaw
            lead = wrap_pi(self.hold_yaw + rate * dt - yaw)
            self.hold_yaw = wrap_pi(yaw + max(-WV_LEAD_RAD, min(WV_LEAD_RAD, lead)))
        return self.hold_yaw

    def loiter_roll(self, position: Vec3, velocity: Vec3) -> float:
        """The roll setpoint (rad) that flies the loiter circle (NAV_LOITER_RAD), within FW_R_LIM."""
        p = self.params
        return loiter_roll(position[0], position[1], velocity[0], velocity[1], self.loiter_center,
                           p.nav_loiter_rad, p.loiter_k, p.lateral.k_psi, self._roll_lim)
