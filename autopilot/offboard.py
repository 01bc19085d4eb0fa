"""The guidance-side controller: a field velocity → the content of MAVLink SET_ATTITUDE_TARGET.

Per step (the paper's Sec. IV.B): heading ψ_d of the field's horizontal velocity (ENU in, NED
heading out), roll from the coordinated-turn law (37), pitch and thrust from TECS (38) with
``ḣ_d = χ̂[3]`` (up) and ``v_d = ‖χ̂^ph‖``, then ``q = euler_to_quat(φ_d, θ_d, ψ_d)``.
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
             altitude_sp: float | None = None) -> AttitudeTarget:
        """``v_d_enu``: the field's physical velocity (m/s, ENU); ``heading``: NED yaw (rad);
        altitude and height rate up-positive (m, m/s)."""
        # every argument is checked before either stepper changes state, so a refused step leaves
        # the controller as it was
        dt = check_dt(dt)
        ve, vn, vu = finite3("v_d_enu", v_d_enu)
        heading = finite("heading", heading)
        speed = math.sqrt(ve * ve + vn * vn + vu * vu)
        psi_d = heading_from_velocity_enu(ve, vn, heading)
        out = self.tecs.step(dt, altitude=altitude, height_rate=height_rate, airspeed=airspeed,
                             airspeed_sp=speed, altitude_sp=altitude_sp, height_rate_sp=vu, roll=roll)
        phi = self.turn.step(dt, speed, psi_d, heading)
        theta = out.pitch_sp
        return AttitudeTarget(euler_to_quat(phi, theta, psi_d), out.throttle_sp, phi, theta, psi_d, out.mode)
