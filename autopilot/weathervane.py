"""Weathervane (PX4's ``WeatherVane`` of the multicopter auto modes): the yaw rate that turns a
hovering VTOL's nose into the relative wind.

To hold a position in wind a multicopter tilts its thrust into the wind, so the thrust setpoint
shows where the wind comes from without a wind estimate. Seen in the heading frame (NED rotated by
the vehicle's yaw), the roll part of that tilt is the crosswind: the law yaws toward it at
``WV_GAIN · (roll − WV_ROLL_MIN)`` within ±WV_YRATE_MAX, and stops when the nose points into the
wind (roll ≈ 0, tilt forward). A tail-into-wind hover (tilt straight back, roll 0) is an
equilibrium of this law, but an unstable one: any crosswind component turns the nose away from
it, and the fin's weathercock moment does the same (docs/sim.md).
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
    roll = math.asin(max(-1.0, min(1.0, right / mag)))
    lim = math.radians(p.wv_roll_min)
    excess = roll - lim if roll > lim else (roll + lim if roll < -lim else 0.0)
    rmax = math.radians(p.wv_yrate_max)
    return max(-rmax, min(rmax, p.wv_gain * excess))
