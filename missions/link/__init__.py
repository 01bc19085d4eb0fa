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

import math
import select
import socket
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from autopilot import LocalTangentPlane
from autopilot.modes import LandedState, Mode, Px4Mode, Result, VtolState, sim_mode_of
from sim.vehicle import CommandAck
from sim.world import World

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

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

# PX4 SITL's default home; the default mission-frame origin (as sim.world.GeodeticOrigin)
PX4_SITL_HOME = (47.397742, 8.545594, 488.0)
_SIGNING_EPOCH = 1420070400


class LinkError(ValueError):
    """A link was built or used with invalid arguments (bad index, port, value)."""


# PX4 SITL instances 0..9 send to base + i; every instance from 9 on sends to base + 9
PX4_DISTINCT_API_PORTS = 10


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


class Link(ABC):
    """A team of ``n`` vehicles (see the module docstring)."""

    def __init__(self, n: int, *, stream_hz: float, stale_after_s: float) -> None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise LinkError(f"a link needs n >= 1 vehicles, got {n!r}")
        for name, v in (("stream_hz", stream_hz), ("stale_after_s", stale_after_s)):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
                raise LinkError(f"{name} must be a finite number > 0, got {v!r}")
        self._n = n
        self._stream_dt = 1.0 / stream_hz
        self._stale_after = float(stale_after_s)
        self._sp: list[tuple[Quat, float] | None] = [None] * n
        self._sp_next = [0.0] * n

    @property
    def n(self) -> int:
        return self._n

    def __len__(self) -> int:
        return self._n

    def _check(self, i: int) -> int:
        if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < self._n:
            raise LinkError(f"no vehicle {i!r} on this link (it has {self._n})")
        return i

    # --------------------------------------------------------------- clock
    @property
    @abstractmethod
    def time_s(self) -> float:
        """The link clock (s): simulated time in-process, scaled wall time over MAVLink."""

    @abstractmethod
    def advance(self, dt: float) -> None:
        """Let ``dt`` seconds of link time pass (stepping the world, or waiting), streams kept alive."""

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

    # --------------------------------------------------------------- commands
    @abstractmethod
    def arm(self, i: int) -> LinkAck: ...

    @abstractmethod
    def disarm(self, i: int, force: bool = False) -> LinkAck: ...

    @abstractmethod
    def takeoff(self, i: int, altitude_m: float) -> LinkAck:
        """Multicopter climb to ``altitude_m`` above the vehicle's home, then hold."""

    @abstractmethod
    def transition(self, i: int, to_fw: bool) -> LinkAck: ...

    @abstractmethod
    def set_mode(self, i: int, mode: Mode) -> LinkAck:
        """HOLD, OFFBOARD, RTL or LAND."""

    # --------------------------------------------------------------- setpoints
    def set_attitude_target(self, i: int, q_wxyz: Quat, thrust: float) -> None:
        """Send SET_ATTITUDE_TARGET now and keep re-sending it at ``stream_hz`` until replaced or stopped."""
        self._check(i)
        q = tuple(float(x) for x in q_wxyz)
        if len(q) != 4 or not all(math.isfinite(x) for x in q) or not math.isfinite(thrust):
            raise LinkError(f"attitude target must be 4 finite quaternion values and a finite thrust, "
                            f"got {q_wxyz!r}, {thrust!r}")
        self._sp[i] = (q, float(thrust))
        now = self.time_s  # one reading: the next one is due a period after this send
        self._send_attitude(i, q, float(thrust))
        self._sp_next[i] = now + self._stream_dt

    def stop_stream(self, i: int) -> None:
        """Stop re-sending vehicle ``i``'s setpoint (PX4's offboard-loss failsafe follows)."""
        self._sp[self._check(i)] = None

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


class InProcessLink(Link):
    """A :class:`World` in lockstep. ``cut(i)`` simulates a lost radio (telemetry and uplink stop)."""

    def __init__(self, world: World, *, stream_hz: float = 20.0, stale_after_s: float = 1.0) -> None:
        if not isinstance(world, World):
            raise LinkError(f"world must be a sim.world.World, got {type(world).__name__}")
        super().__init__(len(world), stream_hz=stream_hz, stale_after_s=stale_after_s)
        self.world = world
        self._tel: list[Telemetry | None] = [None] * self.n
        self._cut: set[int] = set()
        self._refresh()

    @property
    def time_s(self) -> float:
        return self.world.time_s

    def describe(self) -> str:
        return "the in-process world"

    def cut(self, i: int, cut: bool = True) -> None:
        """Cut (or restore) vehicle ``i``'s link: no telemetry, no commands, no setpoints."""
        (self._cut.add if cut else self._cut.discard)(self._check(i))

    def _refresh(self) -> None:
        w = self.world
        for i in range(self.n):
            if i in self._cut:
                continue
            s = w.state(i)
            self._tel[i] = Telemetry(s.time_s, s.position_ned_m, s.velocity_ned_m_s, s.euler_rad,
                                     s.airspeed_m_s, s.lat_deg, s.lon_deg, s.alt_msl_m, s.vtol_state,
                                     s.landed_state, s.mode, s.armed)

    def advance(self, dt: float) -> None:
        if not math.isfinite(dt) or dt < 0:
            raise LinkError(f"dt must be a finite number >= 0, got {dt!r}")
        w = self.world
        end = w.time_s + dt
        while w.time_s < end - 1e-9:
            nxt = min([end, *(t for t, sp in zip(self._sp_next, self._sp, strict=True) if sp is not None)])
            w.run_until(max(nxt, w.time_s + w.dt * 0.5))
            self._stream(w.time_s)
        self._refresh()

    def telemetry(self, i: int) -> Telemetry | None:
        return self._tel[self._check(i)]

    def _ack(self, i: int, name: str, fn: Callable[[], CommandAck]) -> LinkAck:
        if i in self._cut:
            return LinkAck(name, None, "link cut")
        ack = fn()
        return LinkAck(name, ack.result, ack.reason)

    def arm(self, i: int) -> LinkAck:
        return self._ack(self._check(i), "arm", lambda: self.world.arm(i))

    def disarm(self, i: int, force: bool = False) -> LinkAck:
        return self._ack(self._check(i), "disarm", lambda: self.world.disarm(i, force))

    def takeoff(self, i: int, altitude_m: float) -> LinkAck:
        return self._ack(self._check(i), "takeoff", lambda: self.world.takeoff(i, altitude_m))

    def transition(self, i: int, to_fw: bool) -> LinkAck:
        return self._ack(self._check(i), "transition", lambda: self.world.transition(i, bool(to_fw)))

    def set_mode(self, i: int, mode: Mode) -> LinkAck:
        return self._ack(self._check(i), f"set_mode({getattr(mode, 'name', mode)})",
                         lambda: self.world.set_mode(i, mode))

    def _send_attitude(self, i: int, q: Quat, thrust: float) -> None:
        if i in self._cut:
            return
        try:
            self.world.set_attitude_target(i, q, thrust)
        except ValueError:
            pass  # refused by the firmware (as PX4 drops a bad setpoint): the last good one stands


_SIM_TO_PX4_CMD = {Mode.HOLD: Px4Mode.AUTO_LOITER, Mode.OFFBOARD: Px4Mode.OFFBOARD,
                   Mode.RTL: Px4Mode.AUTO_RTL, Mode.LAND: Px4Mode.AUTO_LAND}


class _Peer:
    """What the link knows of one vehicle: socket, parser, address, the latest of each message."""

    def __init__(self, sock: socket.socket, sysid: int, key: bytes | None, own: tuple[int, int]) -> None:
        self.sock = sock
        self.sysid = sysid
        self.mav = mavlink.MAVLink(None, srcSystem=own[0], srcComponent=own[1])
        self.mav.robust_parsing = True
        if key is not None:
            s = self.mav.signing
            s.secret_key, s.sign_outgoing = key, True
            s.allow_unsigned_callback = lambda _mav, _msgid: False
            s.timestamp = int((time.time() - _SIGNING_EPOCH) * 100_000)
        self.addr: tuple[str, int] | None = None
        self.gpi: mavlink.MAVLink_global_position_int_message | None = None
        self.gpi_t = -math.inf
        self.att: Vec3 = (0.0, 0.0, 0.0)
        self.airspeed = 0.0
        self.vtol = VtolState.UNDEFINED
        self.landed = LandedState.UNDEFINED
        self.mode: Mode | None = None
        self.armed = False
        self.hb_t = -math.inf
        self.home_alt: float | None = None
        self.acks: list[tuple[int, int]] = []  # (command, result) not yet consumed
        self.tel: Telemetry | None = None
        self.bad = 0


class MavlinkLink(Link):
    """``n`` PX4-speaking vehicles over UDP: vehicle ``i`` is heard on ``host:ports[i]`` with system id
    ``sysids[i]`` (default i + 1), and answered at the address it sends from. ``origin`` is the
    mission frame's (lat, lon, alt AMSL); ``time_scale`` the simulator's speed factor (1 for PX4 SITL
    or a real aircraft).

    Without ``ports`` the ports are PX4 SITL's, :func:`px4_api_port` (``base_port + i``); PX4 sends
    every instance from 9 on to ``base_port + 9``, so more than 10 vehicles need explicit ``ports``
    (``dngvf sim`` serves ``port + i`` for any i: ``ports=tuple(range(base, base + n))``); that case is
    refused with a :class:`LinkError` rather than guessed."""

    def __init__(self, n: int, *, ports: tuple[int, ...] | None = None, base_port: int = 14540,
                 host: str = "127.0.0.1", sysids: tuple[int, ...] | None = None,
                 origin: tuple[float, float, float] = PX4_SITL_HOME, time_scale: float = 1.0,
                 stream_hz: float = 20.0, stale_after_s: float = 1.0, command_timeout_s: float = 0.5,
                 command_retries: int = 3, system_id: int = 245, component_id: int = 191,
                 signing_key: bytes | None = None) -> None:
        super().__init__(n, stream_hz=stream_hz, stale_after_s=stale_after_s)
        if ports is None and n > PX4_DISTINCT_API_PORTS:
            raise LinkError(
                f"{n} vehicles on PX4's default API ports: PX4 SITL instances 9 and up all send to "
                f"{base_port + PX4_DISTINCT_API_PORTS - 1}, so they tell at most {PX4_DISTINCT_API_PORTS} "
                f"vehicles apart; pass ports= explicitly (dngvf sim serves port + i for any i: "
                f"ports=tuple(range({base_port}, {base_port + n})))")
        ports = tuple(ports) if ports is not None else tuple(px4_api_port(i, base_port) for i in range(n))
        sysids = tuple(sysids) if sysids is not None else tuple(range(1, n + 1))
        if len(ports) != n or len(sysids) != n:
            raise LinkError(f"ports and sysids must hold {n} entries, got {len(ports)} and {len(sysids)}")
        if len(set(ports)) != n:
            raise LinkError(f"one UDP port per vehicle is needed, got {ports}")
        for v in (time_scale, command_timeout_s):
            if not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
                raise LinkError(f"time_scale and command_timeout_s must be > 0, got {v!r}")
        if signing_key is not None and (not isinstance(signing_key, bytes) or len(signing_key) != 32):
            raise LinkError("signing_key must be 32 bytes or None")
        self.origin = LocalTangentPlane(*origin)
        self.host, self.ports = host, ports
        self._scale = float(time_scale)
        self._timeout = float(command_timeout_s)
        self._retries = max(1, int(command_retries))
        self._own = (system_id, component_id)
        self._t0 = time.monotonic()
        self._hb_next = 0.0
        self._peers: list[_Peer] = []
        try:
            for port, sid in zip(ports, sysids, strict=True):
                sk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                self._peers.append(_Peer(sk, sid, signing_key, self._own))
                sk.setblocking(False)
                sk.bind((host, port))
        except OSError:
            self.close()
            raise
        self._by_fd = {p.sock.fileno(): p for p in self._peers}

    # --------------------------------------------------------------- clock and pump
    @property
    def time_s(self) -> float:
        return (time.monotonic() - self._t0) * self._scale

    def close(self) -> None:
        for p in self._peers:
            p.sock.close()

    def describe(self) -> str:
        """``udp://HOST:FIRST-LAST`` for consecutive ports, else ``udp://HOST:P0,P1,…``."""
        ps = self.ports
        if len(ps) == 1:
            return f"udp://{self.host}:{ps[0]}"
        if ps == tuple(range(ps[0], ps[0] + len(ps))):
            return f"udp://{self.host}:{ps[0]}-{ps[-1]}"
        return f"udp://{self.host}:{','.join(str(x) for x in ps)}"

    def advance(self, dt: float) -> None:
        if not math.isfinite(dt) or dt < 0:
            raise LinkError(f"dt must be a finite number >= 0, got {dt!r}")
        self._pump_until(time.monotonic() + dt / self._scale)

    def _pump_until(self, wall_end: float, done: Callable[[], bool] | None = None) -> None:
        fds = list(self._by_fd)
        while True:
            now = time.monotonic()
            t = (now - self._t0) * self._scale
            self._stream(t)
            if t >= self._hb_next:
                self._hb_next = t + 1.0 * self._scale  # 1 Hz in wall time, as a GCS
                for i in range(self.n):
                    self._send(i, self._peers[i].mav.heartbeat_encode(
                        mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                        mavlink.MAV_STATE_ACTIVE))
            if done is not None and done():
                return
            if now >= wall_end:
                return
            # wake by the next setpoint or heartbeat due, not a whole period after this pass: waiting a
            # period from each pass would add every wake-up's latency to the stream's period (a loaded
            # machine then streams at 17 Hz instead of 20)
            due = min([self._hb_next, *(nx for nx, sp in zip(self._sp_next, self._sp, strict=True)
                                        if sp is not None)])
            wait = min(wall_end - now, self._stream_dt / self._scale, (due - t) / self._scale)
            ready, _, _ = select.select(fds, [], [], max(0.0, wait))
            for fd in ready:
                self._read(self._by_fd[fd])

    def pump(self) -> None:
        """Read whatever is waiting (non-blocking) and keep the streams alive."""
        ready, _, _ = select.select(list(self._by_fd), [], [], 0)  # _pump_until reads only before its end
        for fd in ready:
            self._read(self._by_fd[fd])
        self._pump_until(time.monotonic())

    def _read(self, p: _Peer) -> None:
        for _ in range(256):
            try:
                data, addr = p.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                continue
            mav = p.mav
            mav.buf, mav.buf_index = bytearray(), 0
            mav.expected_length, mav.have_prefix_error = mavlink.HEADER_LEN_V1 + 2, False
            try:
                msgs = mav.parse_buffer(data) or []
            except Exception:  # garbage from the network never stops the link
                p.bad += 1
                continue
            for m in msgs:
                if isinstance(m, mavlink.MAVLink_bad_data | mavlink.MAVLink_unknown):
                    p.bad += 1
                    continue
                if m.get_srcSystem() != p.sysid or m.get_srcComponent() != 1:
                    continue
                p.addr = (addr[0], addr[1])
                self._on(p, m)

    def _on(self, p: _Peer, m: mavlink.MAVLink_message) -> None:
        t = self.time_s
        kind = m.get_type()
        if kind == "GLOBAL_POSITION_INT":
            p.gpi, p.gpi_t = m, t
            if p.home_alt is None:
                p.home_alt = m.alt / 1000.0 - m.relative_alt / 1000.0
            self._update(p)
        elif kind == "ATTITUDE":
            p.att = (m.roll, m.pitch, m.yaw)
        elif kind == "VFR_HUD":
            p.airspeed = float(m.airspeed)
        elif kind == "HEARTBEAT":
            if m.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
                return
            p.armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            p.mode = sim_mode_of(Px4Mode.from_custom_mode(m.custom_mode), p.armed)
            p.hb_t = t
        elif kind == "EXTENDED_SYS_STATE":
            try:
                p.vtol, p.landed = VtolState(m.vtol_state), LandedState(m.landed_state)
            except ValueError:
                p.bad += 1
        elif kind == "HOME_POSITION":
            p.home_alt = m.altitude / 1000.0
        elif kind == "COMMAND_ACK":
            if m.target_system in (0, self._own[0]):
                p.acks.append((m.command, m.result))

    def _update(self, p: _Peer) -> None:
        g = p.gpi
        assert g is not None
        lat, lon, alt = g.lat * 1e-7, g.lon * 1e-7, g.alt / 1000.0
        n, e, d = self.origin.to_ned(lat, lon, alt)
        p.tel = Telemetry(p.gpi_t, (n, e, d), (g.vx / 100.0, g.vy / 100.0, g.vz / 100.0), p.att, p.airspeed,
                          lat, lon, alt, p.vtol, p.landed, p.mode, p.armed)

    def telemetry(self, i: int) -> Telemetry | None:
        p = self._peers[self._check(i)]
        t = p.tel
        if t is not None and (t.mode is not p.mode or t.armed != p.armed or t.vtol_state is not p.vtol
                              or t.landed_state is not p.landed or t.euler_rad != p.att):
            self._update(p)  # newer heartbeat/state/attitude than the last position
        return p.tel

    def heartbeat_heard(self, i: int) -> bool:
        """A PX4 HEARTBEAT has been received from vehicle ``i`` (its system id, component 1)."""
        return self._peers[self._check(i)].hb_t > -math.inf

    def heard(self, i: int) -> bool:
        """A HEARTBEAT and a position have been received from vehicle ``i``."""
        p = self._peers[self._check(i)]
        return p.hb_t > -math.inf and p.tel is not None

    def bad_datagrams(self, i: int) -> int:
        return self._peers[self._check(i)].bad

    # --------------------------------------------------------------- send
    def _send(self, i: int, msg: mavlink.MAVLink_message) -> bool:
        p = self._peers[i]
        if p.addr is None:
            return False  # not heard yet: PX4 answers only after it has sent to us
        try:
            buf = msg.pack(p.mav)
            p.mav.seq = (p.mav.seq + 1) % 256
            p.sock.sendto(buf, p.addr)
            return True
        except OSError:
            return False

    def _send_attitude(self, i: int, q: Quat, thrust: float) -> None:
        p = self._peers[i]
        ms = int(self.time_s * 1000) & 0xFFFFFFFF
        mask = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
        self._send(i, p.mav.set_attitude_target_encode(ms, p.sysid, 1, mask, q, 0.0, 0.0, 0.0,
                                                       min(1.0, max(0.0, thrust))))

    def command(self, i: int, name: str, command: int, params: tuple[float, ...]) -> LinkAck:
        """COMMAND_LONG to vehicle ``i``, retried ``command_retries`` times until its COMMAND_ACK."""
        p = self._peers[self._check(i)]
        pp = tuple(params) + (0.0,) * (7 - len(params))
        if p.addr is None:
            return LinkAck(name, None, "vehicle not heard yet")
        for attempt in range(self._retries):
            p.acks = [a for a in p.acks if a[0] != command]
            self._send(i, p.mav.command_long_encode(p.sysid, 1, command, attempt, *pp))
            got: list[int] = []

            def done(p: _Peer = p, got: list[int] = got) -> bool:
                for a in p.acks:
                    if a[0] == command and a[1] != mavlink.MAV_RESULT_IN_PROGRESS:
                        got.append(a[1])
                        return True
                return False

            self._pump_until(time.monotonic() + self._timeout, done)
            if got:
                p.acks = [a for a in p.acks if a[0] != command]
                try:
                    return LinkAck(name, Result(got[0]))
                except ValueError:
                    return LinkAck(name, Result.FAILED, f"unknown MAV_RESULT {got[0]}")
        return LinkAck(name, None, f"no COMMAND_ACK after {self._retries} tries")

    def arm(self, i: int) -> LinkAck:
        return self.command(i, "arm", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))

    def disarm(self, i: int, force: bool = False) -> LinkAck:
        force_magic = 21196.0 if force else 0.0  # PX4's "disarm in the air" confirmation
        return self.command(i, "disarm", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, force_magic))

    def takeoff(self, i: int, altitude_m: float) -> LinkAck:
        p = self._peers[self._check(i)]
        if not math.isfinite(altitude_m) or altitude_m <= 0:
            raise LinkError(f"takeoff altitude must be finite and > 0, got {altitude_m!r}")
        if p.home_alt is None:
            return LinkAck("takeoff", None, "home altitude unknown (no position yet)")
        nan = math.nan
        # NAV_TAKEOFF's param7 is AMSL (PX4); latitude/longitude NaN = here
        return self.command(i, "takeoff", mavlink.MAV_CMD_NAV_TAKEOFF,
                            (-1.0, 0.0, 0.0, nan, nan, nan, p.home_alt + altitude_m))

    def transition(self, i: int, to_fw: bool) -> LinkAck:
        state = mavlink.MAV_VTOL_STATE_FW if to_fw else mavlink.MAV_VTOL_STATE_MC
        return self.command(i, "transition", mavlink.MAV_CMD_DO_VTOL_TRANSITION, (float(state), 0.0))

    def set_mode(self, i: int, mode: Mode) -> LinkAck:
        px4 = _SIM_TO_PX4_CMD.get(mode)
        if px4 is None:
            raise LinkError(f"set_mode takes HOLD, OFFBOARD, RTL or LAND, got {mode!r}")
        main, sub = px4.value
        return self.command(i, f"set_mode({mode.name})", mavlink.MAV_CMD_DO_SET_MODE,
                            (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)))
