"""What the runner hands the log at each sample besides telemetry: the setpoint sent and the
guidance terms of a tick."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Setpoint", "TickSample"]


@dataclass(frozen=True, slots=True)
class Setpoint:
    """The attitude target last sent to a vehicle."""

    q_wxyz: tuple[float, float, float, float]
    thrust: float

    def euler_rad(self) -> tuple[float, float, float]:
        w, x, y, z = self.q_wxyz
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return roll, pitch, yaw


@dataclass(frozen=True, slots=True)
class TickSample:
    """Guidance terms of one vehicle at a guidance tick (field frame, ENU)."""

    position_enu_m: tuple[float, float, float]
    tau: tuple[float, float]
    e_s: tuple[float, float, float]
    e_c: tuple[float, float]
    velocity_cmd_enu: tuple[float, float, float]
    # the wind the vehicle was flown with (NED, m/s) and its source ("vehicle" or "client"); None and
    # "" when the plan is not wind-aware
    wind_ned: tuple[float, float, float] | None = None
    wind_source: str = ""

    @property
    def e_s_norm(self) -> float:
        """‖e_s‖ (m)."""
        return math.sqrt(sum(x * x for x in self.e_s))
