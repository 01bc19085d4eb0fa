"""Offboard setpoints as a vehicle receives them (SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED):
checked on receipt, then held with the times of their streams, which the commander watches
(COM_OF_LOSS_T) and the controllers follow."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Literal, overload

from autopilot import quat_to_euler
from autopilot.validation import is_finite_number, is_number
from sim.errors import SetpointError
from sim.vehicle.records import Quat, Vec3

__all__ = ["OffboardSetpoints", "finite_tuple"]


@overload
def finite_tuple(name: str, value: Iterable[object], n: Literal[3]) -> Vec3: ...
@overload
def finite_tuple(name: str, value: Iterable[object], n: Literal[4]) -> Quat: ...
def finite_tuple(name: str, value: Iterable[object], n: int) -> tuple[float, ...]:
    """``value`` as ``n`` finite floats (the length is checked, so the overloads' tuples hold)."""
    if isinstance(value, str | bytes):
        raise SetpointError(f"{name} must be a sequence of {n} numbers, got {type(value).__name__}")
    try:
        items = tuple(value)
    except TypeError:
        raise SetpointError(f"{name} must be a sequence of {n} numbers, got {type(value).__name__}") from None
    if len(items) != n:
        raise SetpointError(f"{name} must hold {n} values, got {len(items)}")
    out = []
    for i, x in enumerate(items):
        if not is_number(x):
            raise SetpointError(f"{name}[{i}] must be a number, got {type(x).__name__}")
        if not is_finite_number(x):
            raise SetpointError(f"{name}[{i}] must be finite, got {x!r}")
        out.append(float(x))
    return tuple(out)


class OffboardSetpoints:
    """The latest attitude and position/velocity setpoints and when each stream last arrived and began.

    A stream begins again when it resumes after more than ``loss_t`` seconds of silence. A bad
    setpoint raises :class:`~sim.errors.SetpointError` and leaves what is held unchanged.
    """

    def __init__(self) -> None:
        self.attitude: tuple[float, float, float, float] | None = None  # roll, pitch, yaw [rad], thrust
        self.position: tuple[Vec3 | None, Vec3 | None, float | None] | None = None  # position, velocity, yaw
        self.attitude_last = self.position_last = -math.inf  # [s] last receipt
        self.attitude_start = self.position_start = -math.inf  # [s] start of the unbroken stream
        self.position_latest = False  # the most recent setpoint was position/velocity

    def set_attitude_target(self, t: float, loss_t: float, q_wxyz: Quat, thrust: float) -> None:
        """Attitude (Hamilton, body → NED, w first) and normalized thrust [0, 1], received at ``t``."""
        q = finite_tuple("q_wxyz", q_wxyz, 4)
        norm = math.sqrt(sum(x * x for x in q))
        if abs(norm - 1.0) > 1e-3:
            raise SetpointError(f"q_wxyz must be a unit quaternion, got norm {norm:.6g}")
        if not is_number(thrust) or not 0.0 <= thrust <= 1.0:
            raise SetpointError(f"thrust must be a finite number within [0, 1], got {thrust!r}")
        roll, pitch, yaw = quat_to_euler(q)
        if t - self.attitude_last > loss_t:
            self.attitude_start = t
        self.attitude_last = t
        self.attitude = (roll, pitch, yaw, float(thrust))
        self.position_latest = False

    def set_position_target(self, t: float, loss_t: float, position_ned: Vec3 | None,
                            velocity_ned: Vec3 | None, yaw: float | None) -> None:
        """Position and/or velocity (NED, m, m/s) and an optional yaw (rad), received at ``t``."""
        if position_ned is None and velocity_ned is None:
            raise SetpointError("a position target needs position_ned and/or velocity_ned")
        pos = None if position_ned is None else finite_tuple("position_ned", position_ned, 3)
        vel = None if velocity_ned is None else finite_tuple("velocity_ned", velocity_ned, 3)
        if yaw is not None and not is_finite_number(yaw):
            raise SetpointError(f"yaw must be a finite number or None, got {yaw!r}")
        if t - self.position_last > loss_t:
            self.position_start = t
        self.position_last = t
        self.position = (pos, vel, None if yaw is None else float(yaw))
        self.position_latest = True

    def followed(self, fixed_wing: bool) -> tuple[float, float]:
        """(last receipt, start of the unbroken stream) of the setpoints the current flight follows:
        attitude in fixed-wing flight (PX4 ignores velocity-only setpoints there), any in MC."""
        if fixed_wing or (not self.position_latest and self.attitude_last >= self.position_last):
            return self.attitude_last, self.attitude_start
        return self.position_last, self.position_start
