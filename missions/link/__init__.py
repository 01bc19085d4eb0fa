"""One interface to a team of vehicles: telemetry in, setpoints and commands out.

Two implementations behind :class:`Link`, and whatever runs above it never knows which one it has:

* :class:`InProcessLink` wraps a :class:`sim.world.World` in lockstep: ``advance(dt)`` steps the world.
* :class:`MavlinkLink` talks MAVLink 2 over UDP to any PX4-speaking vehicles (PX4 SITL, ``dngvf sim``,
  an aircraft), one UDP port per vehicle as PX4's instances use them; ``advance(dt)`` waits real time
  (``dt / time_scale`` wall seconds, for a simulator running at ``time_scale`` × real time).

Telemetry of every vehicle is in the mission's one local NED frame: PX4 instances each keep their own
local origin, so positions come from the global position (GLOBAL_POSITION_INT) through
:class:`autopilot.LocalTangentPlane` about the mission origin. A vehicle whose position has not been
heard for ``stale_after_s`` is stale (:meth:`Link.is_stale`).

Both links keep an offboard setpoint stream per vehicle alive: once :meth:`Link.set_attitude_target`
has been called, the latest setpoint is re-sent at ``stream_hz`` (PX4 wants > 2 Hz, and commands may
block while waiting for their COMMAND_ACK) until :meth:`Link.stop_stream`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from missions.link.base import (
    PX4_DISTINCT_API_PORTS,
    PX4_SITL_HOME,
    Link,
    LinkAck,
    LinkError,
    Telemetry,
    px4_api_port,
)
from missions.link.mavlink import MavlinkLink

if TYPE_CHECKING:
    from missions.link.inprocess import InProcessLink

__all__ = [
    "PX4_DISTINCT_API_PORTS",
    "PX4_SITL_HOME",
    "InProcessLink",
    "Link",
    "LinkAck",
    "LinkError",
    "MavlinkLink",
    "Telemetry",
    "px4_api_port",
]


def __getattr__(name: str) -> Any:
    """Re-export :class:`InProcessLink` on first use, so that importing the package loads no simulator."""
    if name == "InProcessLink":
        from missions.link.inprocess import InProcessLink

        return InProcessLink
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
