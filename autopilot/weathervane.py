"""Weathervane (PX4's ``WeatherVane`` of the multicopter auto modes): the yaw rate that turns a
hovering VTOL's nose into the relative wind.

To hold a position in wind a multicopter tilts its thrust into the wind, so the thrust setpoint
shows where the wind comes from without a wind estimate. Seen in the heading frame (NED rotated by
the vehicle's yaw), the roll part of that tilt is the crosswind: the law yaws toward it at
``WV_GAIN · (roll − WV_ROLL_MIN)`` within ±WV_YRATE_MAX, and stops when the nose points into the
wind (roll ≈ 0, tilt forward).

One departure from PX4: PX4's law has a second equilibrium, the tail into the wind (tilt straight
back, roll 0). It is unstable, but in a steady wind with the control surfaces helping the yaw
(VT_ELEV_MC_LOCK = 0) the simulated vehicle holds it exactly. So when the thrust leans back, the
whole tilt angle (not its roll part) is the roll, signed by the side it leans to (right when it
leans straight back): the nose turns round at the rate of a crosswind of the same tilt. The two
agree where the lean is straight sideways, so the law stays continuous.
"""

from __future__ import annotations

import math

from .params import WeathervaneParams
from .validation import checked_params, finite, finite3

__all__ = ["weathervane_yaw_rate"]

Vec3 = tuple[float, float, float]


def weathervane_yaw_rate(thrust_ned: Vec3, yaw: float, params: WeathervaneParams | None = None) -> float:
    """Yaw-rate setpoint (rad/s, NED: positive turns the nose right) from the normalised thrust
    setpoint ``thrust_ned`` (NED, pointing up: z < 0) and the vehicle's ``yaw`` (rad).

    Zero when WV_EN is 0 or the thrust vector is ~0. Non-finite arguments raise
    :class:`~autopilot.errors.NonFiniteError`."""
    p = checked_params(params, WeathervaneParams)
    tx, ty, tz = finite3("thrust_ned", thrust_ned)
    psi = finite("yaw", yaw)
    mag = math.sqrt(tx * tx + ty * ty + tz * tz)
    if not p.wv_en or mag < 1e-9:
        return 0.0
    # the thrust's rightward component in the heading frame gives the roll setpoint
    right = -math.sin(psi) * tx + math.cos(psi) * ty
    forward = math.cos(psi) * tx + math.sin(psi) * ty
    if forward >= 0.0:
        roll = math.asin(max(-1.0, min(1.0, right / mag)))
    else:  # leaning back (wind from behind): the whole tilt, toward the side it leans (right if none)
        roll = math.copysign(math.asin(min(1.0, math.hypot(right, forward) / mag)), right)
    lim = math.radians(p.wv_roll_min)
    excess = roll - lim if roll > lim else (roll + lim if roll < -lim else 0.0)
    rmax = math.radians(p.wv_yrate_max)
    return max(-rmax, min(rmax, p.wv_gain * excess))
