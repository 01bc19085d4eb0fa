"""The one interface to a team of vehicles: telemetry in, setpoints and commands out.

:class:`Link` is what the flight client and the runner see; :mod:`missions.link.inprocess` and
:mod:`missions.link.mavlink` implement it (see :mod:`missions.link`). Telemetry is in the mission's one
local NED frame; a vehicle not heard for ``stale_after_s`` is stale (:meth:`Link.is_stale`). Once
:meth:`Link.set_attitude_target` has been called, the latest setpoint is re-sent at ``stream_hz``
(PX4 wants > 2 Hz) until :meth:`Link.stop_stream`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from autopilot.modes import LandedState, Mode, Result, VtolState
from autopilot.validation import is_finite_number, is_positive_number

if TYPE_CHECKING:
    from missions.link.faults import LinkFaults

__all__ = [
    "PX4_DISTINCT_API_PORTS",
    "PX4_SITL_HOME",
    "Link",
    "LinkAck",
    "LinkError",
    "LinkObserver",
    "Quat",
    "Telemetry",
    "Vec3",
    "param_names",
    "px4_api_port",
]

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

# PX4 SITL's default home; the default mission-frame origin (as sim.world.GeodeticOrigin)
PX4_SITL_HOME = (47.397742, 8.545594, 488.0)


class LinkError(ValueError):
    """A link was built or used with invalid arguments (bad index, port, value)."""


# PX4 SITL instances 0..9 send to base + i; every instance from 9 on sends to base + 9
PX4_DISTINCT_API_PORTS = 10


def param_names(names: Sequence[str]) -> tuple[str, ...]:
    """``names`` as a tuple, refused (:class:`LinkError`) unless each is a PX4 parameter name of 1 to
    16 characters (PARAM_REQUEST_READ's ``param_id``)."""
    out = tuple(names)
    for name in out:
        if not isinstance(name, str) or not 0 < len(name) <= 16:
            raise LinkError(f"a PX4 parameter name is a string of 1 to 16 characters, got {name!r}")
    return out


def px4_api_port(i: int, base: int = 14540) -> int:
    """The UDP port PX4 SITL instance ``i`` sends its offboard/API link to (base + i; base + 9 past 9)."""
    return base + min(i, PX4_DISTINCT_API_PORTS - 1)


@dataclass(frozen=True, slots=True)
class Telemetry:
    """One vehicle's latest state in the mission frame (NED about the mission origin)."""

    time_s: float  # link clock when the position was received
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    euler_rad: Vec3  # roll, pitch, yaw (NED heading)
    airspeed_m_s: float
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vtol_state: VtolState
    landed_state: LandedState
    mode: Mode | None  # None: a PX4 mode with no counterpart here (POSCTL, MISSION …)
    armed: bool
    # link clock when ``mode`` was heard (the HEARTBEAT over MAVLink); None: with the position
    mode_time_s: float | None = None
    # the vehicle's own pre-arm verdict (SYS_STATUS's pre-arm-check health bit); None: not reported
    ready_to_arm: bool | None = None
    # the vehicle's own wind estimate (NED, m/s: where the air moves to; WIND_COV over MAVLink); None
    # when the vehicle sends none (not yet, or not lately: see the links)
    wind_ned_m_s: Vec3 | None = None

    @property
    def mode_heard_s(self) -> float:
        """Link time of the information ``mode`` comes from."""
        return self.time_s if self.mode_time_s is None else self.mode_time_s

    @property
    def altitude_m(self) -> float:
        """Up-positive height above the mission origin."""
        return -self.position_ned_m[2]


@dataclass(frozen=True, slots=True)
class LinkAck:
    """A command's outcome; ``result`` None when no COMMAND_ACK came back in time."""

    command: str
    result: Result | None
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.result is Result.ACCEPTED

    @property
    def timed_out(self) -> bool:
        return self.result is None


class LinkObserver:
    """What a link tells whoever watches it (the runner's recorder): every hook is optional.

    A link calls :meth:`on_advance` at each instant :meth:`Link.advance` stops at (its start, each
    instant an observer asked for with :meth:`next_instant_s`, its end), so an observer samples a
    team at its own period without wrapping the link; the other hooks follow what is sent.
    """

    def next_instant_s(self) -> float:
        """The next link time (s) this observer wants an advance to stop at; inf for none."""
        return math.inf

    def on_advance(self, time_s: float) -> None:
        """The link's clock stands at ``time_s`` (s), one of an advance's stops."""

    def on_setpoint(self, i: int, q_wxyz: Quat, thrust: float) -> None:
        """Vehicle ``i`` was sent a new attitude target (unit quaternion body → NED, thrust 0-1)."""

    def on_stream_stopped(self, i: int) -> None:
        """Vehicle ``i``'s setpoint stream was stopped."""

    def on_command(self, i: int, ack: LinkAck) -> None:
        """Vehicle ``i`` answered a command (or did not: ``ack.result`` None)."""

    def on_wire(self, i: int, frame: bytes, sent: bool) -> None:
        """One MAVLink frame to (``sent``) or from vehicle ``i``'s port, as it went over the wire
        (links with :attr:`Link.carries_wire` only)."""


class Link(ABC):
    """A team of ``n`` vehicles (see the module docstring).

    Implementations provide the clock (:attr:`time_s`, :meth:`_step`), the telemetry, the five
    commands (``_arm`` … ``_set_mode``) and :meth:`_send_attitude`; the public methods here check the
    vehicle index, keep the setpoint streams and tell the observers (:meth:`add_observer`).
    """

    hears_heartbeats = False  # True when HEARTBEATs are heard apart from positions (MAVLink)
    carries_wire = False  # True when observers are told every frame sent and received (on_wire)
    faults: LinkFaults | None = None  # the faults this link applies (missions.link.faults); None: none

    def __init__(self, n: int, *, stream_hz: float, stale_after_s: float) -> None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise LinkError(f"a link needs n >= 1 vehicles, got {n!r}")
        for name, v in (("stream_hz", stream_hz), ("stale_after_s", stale_after_s)):
            if not is_positive_number(v):
                raise LinkError(f"{name} must be a finite number > 0, got {v!r}")
        self._n = n
        self._stream_dt = 1.0 / stream_hz
        self._stale_after = float(stale_after_s)
        self._sp: list[tuple[Quat, float] | None] = [None] * n
        self._sp_next = [0.0] * n
        self._observers: list[LinkObserver] = []

    @property
    def n(self) -> int:
        return self._n

    def __len__(self) -> int:
        return self._n

    def _check(self, i: int) -> int:
        if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < self._n:
            raise LinkError(f"no vehicle {i!r} on this link (it has {self._n})")
        return i

    # --------------------------------------------------------------- observers
    def add_observer(self, observer: LinkObserver) -> None:
        """Tell ``observer`` of every advance stop, setpoint, stream stop and command from now on."""
        if not isinstance(observer, LinkObserver):
            raise LinkError(f"an observer must be a LinkObserver, got {type(observer).__name__}")
        self._observers.append(observer)

    def remove_observer(self, observer: LinkObserver) -> None:
        """Stop telling ``observer`` (no error if it was not added)."""
        if observer in self._observers:
            self._observers.remove(observer)

    # --------------------------------------------------------------- clock
    @property
    @abstractmethod
    def time_s(self) -> float:
        """The link clock (s): simulated time in-process, scaled wall time over MAVLink."""

    def advance(self, dt: float) -> None:
        """Let ``dt`` seconds of link time pass (stepping the world, or waiting), streams kept alive.

        With observers, the advance stops at its start, at every instant one of them asks for and at
        its end, and calls each observer's :meth:`LinkObserver.on_advance` there.
        """
        if not is_finite_number(dt) or dt < 0:
            raise LinkError(f"dt must be a finite number >= 0, got {dt!r}")
        if not self._observers:
            self._step(dt)
            return
        end = self.time_s + dt
        while True:
            now = self.time_s
            for obs in tuple(self._observers):
                obs.on_advance(now)
            if now >= end - 1e-9:
                return
            stop = min([end, *(t for o in self._observers if (t := o.next_instant_s()) > now)])
            self._step(stop - now)

    @abstractmethod
    def _step(self, dt: float) -> None:
        """Let ``dt`` >= 0 seconds of link time pass in one go (no observer stops)."""

    # --------------------------------------------------------------- telemetry
    @abstractmethod
    def telemetry(self, i: int) -> Telemetry | None:
        """Latest telemetry of vehicle ``i`` (None until its position has been heard)."""

    def telemetry_all(self) -> tuple[Telemetry | None, ...]:
        return tuple(self.telemetry(i) for i in range(self._n))

    def is_stale(self, i: int) -> bool:
        t = self.telemetry(self._check(i))
        return t is None or self.time_s - t.time_s > self._stale_after

    def fresh(self) -> tuple[int, ...]:
        """Indices of the vehicles whose telemetry is not stale."""
        return tuple(i for i in range(self._n) if not self.is_stale(i))

    def heard(self, i: int) -> bool:
        """Vehicle ``i`` has been heard from (its telemetry exists; over MAVLink a HEARTBEAT as well)."""
        return self.telemetry(self._check(i)) is not None

    def heartbeat_heard(self, i: int) -> bool:
        """Vehicle ``i`` has sent a HEARTBEAT; :meth:`heard` on a link without them (``hears_heartbeats``)."""
        return self.heard(i)

    # --------------------------------------------------------------- parameters and status texts
    def read_params(self, i: int, names: Sequence[str]) -> dict[str, float]:
        """Vehicle ``i``'s values of the PX4 parameters ``names`` (PARAM_REQUEST_READ over MAVLink);
        a name the vehicle did not answer for is absent from the result."""
        self._check(i)
        names = param_names(names)
        return self._read_params(i, names) if names else {}

    def _read_params(self, i: int, names: tuple[str, ...]) -> dict[str, float]:
        return {}  # a link without parameters: every name unanswered

    def read_params_of(self, vehicles: Sequence[int], names: Sequence[str]) -> dict[int, dict[str, float]]:
        """:meth:`read_params` for several vehicles (over MAVLink all at once, not one after another)."""
        return {i: self.read_params(i, names) for i in vehicles}

    def configure(self, vehicles: Sequence[int]) -> list[str]:
        """Ask ``vehicles`` for the telemetry this link needs, at the rates it needs (over MAVLink:
        SET_MESSAGE_INTERVAL); what could not be set, one line each (nothing in-process)."""
        for i in vehicles:
            self._check(i)
        return []

    def status_texts(self, i: int) -> list[tuple[float, int, str]]:
        """The STATUSTEXTs vehicle ``i`` sent since the last call: (link time, MAV_SEVERITY, text)."""
        self._check(i)
        return []

    # --------------------------------------------------------------- commands
    def arm(self, i: int) -> LinkAck:
        """Arm vehicle ``i``."""
        return self._commanded(i, self._arm(self._check(i)))

    def disarm(self, i: int, force: bool = False) -> LinkAck:
        """Disarm vehicle ``i``; ``force`` also in the air (PX4's forced disarm)."""
        return self._commanded(i, self._disarm(self._check(i), force))

    def takeoff(self, i: int, altitude_m: float) -> LinkAck:
        """Multicopter climb to ``altitude_m`` above the vehicle's home, then hold."""
        return self._commanded(i, self._takeoff(self._check(i), altitude_m))

    def transition(self, i: int, to_fw: bool) -> LinkAck:
        """VTOL transition to fixed-wing (``to_fw``) or back to multicopter."""
        return self._commanded(i, self._transition(self._check(i), to_fw))

    def set_mode(self, i: int, mode: Mode) -> LinkAck:
        """HOLD, OFFBOARD, RTL or LAND."""
        return self._commanded(i, self._set_mode(self._check(i), mode))

    def _wire(self, i: int, frame: bytes, sent: bool) -> None:
        for obs in self._observers:
            obs.on_wire(i, frame, sent)

    def _commanded(self, i: int, ack: LinkAck) -> LinkAck:
        for obs in tuple(self._observers):
            obs.on_command(i, ack)
        return ack

    @abstractmethod
    def _arm(self, i: int) -> LinkAck: ...

    @abstractmethod
    def _disarm(self, i: int, force: bool) -> LinkAck: ...

    @abstractmethod
    def _takeoff(self, i: int, altitude_m: float) -> LinkAck: ...

    @abstractmethod
    def _transition(self, i: int, to_fw: bool) -> LinkAck: ...

    @abstractmethod
    def _set_mode(self, i: int, mode: Mode) -> LinkAck: ...

    # --------------------------------------------------------------- setpoints
    def set_attitude_target(self, i: int, q_wxyz: Quat, thrust: float) -> None:
        """Send SET_ATTITUDE_TARGET now and keep re-sending it at ``stream_hz`` until replaced or stopped."""
        self._check(i)
        q = tuple(float(x) for x in q_wxyz)
        if len(q) != 4 or not all(math.isfinite(x) for x in q) or not is_finite_number(thrust):
            raise LinkError(f"attitude target must be 4 finite quaternion values and a finite thrust, "
                            f"got {q_wxyz!r}, {thrust!r}")
        self._sp[i] = (q, float(thrust))
        now = self.time_s  # one reading: the next one is due a period after this send
        self._send_attitude(i, q, float(thrust))
        self._sp_next[i] = now + self._stream_dt
        for obs in tuple(self._observers):
            obs.on_setpoint(i, q, float(thrust))

    def stop_stream(self, i: int) -> None:
        """Stop re-sending vehicle ``i``'s setpoint (PX4's offboard-loss failsafe follows)."""
        self._sp[self._check(i)] = None
        for obs in tuple(self._observers):
            obs.on_stream_stopped(i)

    def streaming(self, i: int) -> bool:
        return self._sp[self._check(i)] is not None

    def _stream(self, now: float) -> None:
        for i, sp in enumerate(self._sp):
            if sp is not None and now >= self._sp_next[i]:
                self._send_attitude(i, sp[0], sp[1])
                nxt = self._sp_next[i] + self._stream_dt
                self._sp_next[i] = nxt if nxt > now else now + self._stream_dt

    @abstractmethod
    def _send_attitude(self, i: int, q: Quat, thrust: float) -> None: ...

    def describe(self) -> str:
        """Where the vehicles are reached, for messages (e.g. ``udp://127.0.0.1:14540-14547``)."""
        return type(self).__name__

    def close(self) -> None:  # noqa: B027 - optional for implementations
        """Release sockets (MAVLink); nothing in-process."""

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

