"""The guidance-side controller: a field velocity → the content of MAVLink SET_ATTITUDE_TARGET.

Per step (the paper's Sec. IV.B): heading ψ_d of the field's horizontal velocity (ENU in, NED
heading out), roll from the coordinated-turn law (37), pitch and thrust from TECS (38) with
``ḣ_d = χ̂[3]`` (up) and ``v_d = ‖χ̂^ph‖``, then ``q = euler_to_quat(φ_d, θ_d, ψ_d)``.

In wind. The field's velocity is over the ground; with a wind estimate w the air must move at
``v_a = χ̂^ph − w``. Its heading is flown (the crab angle follows) and its magnitude is TECS's
airspeed setpoint, clipped to [FW_AIRSPD_MIN, FW_AIRSPD_MAX] by TECS. The roll law (37) acts on the
error of the heading, i.e. of the air-relative velocity's direction, not on the course: the heading
is what the vehicle measures without lag (the course of a 15 m/s aircraft is the ground track's
derivative, noisy in gusts), and with ψ_d taken from ``v_a`` the course follows the field's when the
heading error is zero. Without a wind estimate (``wind_ned`` None or zero) it is the paper's law.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .frames import Quat, euler_to_quat
from .lateral import CoordinatedTurn, heading_from_velocity_enu
from .params import LateralParams, TecsParams
from .tecs import Tecs, TecsMode
from .validation import check_dt, finite, finite3


class AttitudeTarget(NamedTuple):
    """What SET_ATTITUDE_TARGET carries (attitude quaternion + normalised thrust), with the Euler
    angles beside it for logs."""

    q: Quat  # (w, x, y, z), body → NED
    thrust: float  # [0-1]
    roll: float  # [rad]
    pitch: float  # [rad]
    yaw: float  # [rad] NED heading setpoint
    tecs_mode: TecsMode
    airspeed_sp: float = 0.0  # [m/s] ‖v_a‖ asked of TECS, before its clipping to the envelope
    feasible: bool = True  # ‖v_a‖ within [FW_AIRSPD_MIN, FW_AIRSPD_MAX]: the ground velocity can be flown


class FwVelocityController:
    """Heading + (37) + TECS (38) for one fixed-wing vehicle."""

    def __init__(self, lateral: LateralParams | None = None, tecs: TecsParams | None = None) -> None:
        self.turn = CoordinatedTurn(lateral)
        self.tecs = Tecs(tecs)

    def reset(self, roll: float = 0.0) -> None:
        self.turn.reset(roll)
        self.tecs.reset()

    def step(self, dt: float, v_d_enu: tuple[float, float, float], *, heading: float, roll: float,
             airspeed: float, altitude: float, height_rate: float,
             altitude_sp: float | None = None,
             wind_ned: tuple[float, float, float] | None = None) -> AttitudeTarget:
        """``v_d_enu``: the field's physical velocity over the ground (m/s, ENU); ``heading``: NED yaw
        (rad); altitude and height rate up-positive (m, m/s); ``wind_ned``: the wind estimate (m/s,
        NED; None: still air)."""
        # every argument is checked before either stepper changes state, so a refused step leaves
        # the controller as it was
        dt = check_dt(dt)
        ve, vn, vu = finite3("v_d_enu", v_d_enu)
        heading = finite("heading", heading)
        if wind_ned is not None:
            wn, we, wd = finite3("wind_ned", wind_ned)
            ve, vn, vu = ve - we, vn - wn, vu + wd  # the air-relative velocity, ENU
        speed = math.sqrt(ve * ve + vn * vn + vu * vu)
        psi_d = heading_from_velocity_enu(ve, vn, heading)
        out = self.tecs.step(dt, altitude=altitude, height_rate=height_rate, airspeed=airspeed,
                             airspeed_sp=speed, altitude_sp=altitude_sp, height_rate_sp=vu, roll=roll)
        phi = self.turn.step(dt, speed, psi_d, heading)
        theta = out.pitch_sp
        a = self.tecs.params.airspeed
        feasible = a.fw_airspd_min <= speed <= a.fw_airspd_max
        return AttitudeTarget(euler_to_quat(phi, theta, psi_d), out.throttle_sp, phi, theta, psi_d, out.mode,
                              speed, feasible)
