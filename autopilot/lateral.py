"""Heading setpoint and the coordinated-turn roll law (37) of the paper's Sec. IV.B.

Frames: the field's velocity comes in ENU (x east, y north, z up). The paper's
``ψ_d = atan2(ẏ_d, ẋ_d)`` is an ENU angle; we return headings in NED (from north, clockwise) as
MAVLink and PX4 do, so a positive heading error asks for a positive (right-wing-down) roll::

    ψ_d = atan2(v_east, v_north)                                  (NED heading of the field)
    φ_d = atan(‖v_d‖ · k_ψ · wrap(ψ_d − ψ) / g),  |φ_d| ≤ FW_R_LIM              (37)

``wrap`` takes the short way round across ±π. :class:`CoordinatedTurn` adds the roll setpoint
rate limit FW_PN_R_SLEW_MAX.
"""

from __future__ import annotations

import math

from .errors import ParameterError
from .frames import wrap_pi
from .params import LateralParams
from .validation import check_dt, checked_params, finite

G = 9.80665  # standard gravity [m/s²]
_MIN_HORIZONTAL_SPEED = 1e-6  # [m/s] below this the field gives no direction


def heading_from_velocity_enu(v_east: float, v_north: float, fallback: float) -> float:
    """NED heading (rad) of a horizontal ENU velocity; ``fallback`` when the velocity is ~zero.

    Non-finite arguments raise :class:`~autopilot.errors.NonFiniteError`."""
    v_east, v_north = finite("v_east", v_east), finite("v_north", v_north)
    fallback = finite("fallback", fallback)
    if math.hypot(v_east, v_north) < _MIN_HORIZONTAL_SPEED:
        return fallback
    return math.atan2(v_east, v_north)


def coordinated_turn_roll(speed: float, heading_sp: float, heading: float, k_psi: float,
                          roll_lim: float) -> float:
    """Roll setpoint (rad) of (37), clipped to ``±roll_lim`` (rad); headings in rad (NED).

    Non-finite arguments raise :class:`~autopilot.errors.NonFiniteError` (a NaN would otherwise clip
    to the roll limit)."""
    return _roll_37(finite("speed", speed), finite("heading_sp", heading_sp), finite("heading", heading),
                    finite("k_psi", k_psi), finite("roll_lim", roll_lim))


def _roll_37(speed: float, heading_sp: float, heading: float, k_psi: float, roll_lim: float) -> float:
    phi = math.atan(speed * k_psi * wrap_pi(heading_sp - heading) / G)
    return max(-roll_lim, min(roll_lim, phi))


class CoordinatedTurn:
    """Stepper for (37) with the roll-rate limit; ``step`` returns the roll setpoint (rad)."""

    def __init__(self, params: LateralParams | None = None) -> None:
        self.params = p = checked_params(params, LateralParams)
        self._roll_lim = math.radians(p.fw_r_lim)
        self._slew = math.radians(p.fw_pn_r_slew_max)
        self.reset()

    def reset(self, roll: float = 0.0) -> None:
        """Start again from ``roll`` (rad), e.g. the measured roll when fixed-wing flight begins."""
        self._roll_sp = max(-self._roll_lim, min(self._roll_lim, finite("roll", roll)))

    def step(self, dt: float, speed: float, heading_sp: float, heading: float) -> float:
        dt = check_dt(dt)
        speed = finite("speed", speed)
        if speed < 0.0:
            raise ParameterError(f"speed must be >= 0, got {speed!r}")
        target = _roll_37(speed, finite("heading_sp", heading_sp), finite("heading", heading),
                          self.params.k_psi, self._roll_lim)
        if self._slew > 0.0:
            step = self._slew * dt
            target = max(self._roll_sp - step, min(self._roll_sp + step, target))
        self._roll_sp = target
        return target
