"""A :class:`~missions.link.base.Link` to PX4-speaking vehicles over MAVLink 2 / UDP, one port per vehicle.

Any PX4 (SITL, ``dngvf sim``, an aircraft) as PX4's instances use their ports. The link's time is the
vehicles' own (:class:`~missions.link.clock.VehicleClock`, from the ``time_boot_ms`` of their
telemetry): ``advance(dt)`` waits until ``dt`` seconds have passed on the vehicles, however fast or slow
they run against the wall.
Positions come from GLOBAL_POSITION_INT through :class:`autopilot.LocalTangentPlane` about the mission
origin, since PX4 instances each keep their own local origin.
"""

from __future__ import annotations

import math
import select
import socket
import time
from collections.abc import Callable, Sequence

from pymavlink.dialects.v20 import common as mavlink

from autopilot import LocalTangentPlane
from autopilot.modes import LandedState, Mode, Px4Mode, Result, VtolState, sim_mode_of
from autopilot.validation import is_positive_number
from autopilot.wire import MavlinkPeer, param_value
from missions.link.base import (
    PX4_DISTINCT_API_PORTS,
    PX4_SITL_HOME,
    Link,
    LinkAck,
    LinkError,
    Quat,
    Telemetry,
    Vec3,
    param_names,
    px4_api_port,
)
from missions.link.clock import VehicleClock
from missions.link.faults import FaultySocket, LinkFaults, with_noise

__all__ = ["MavlinkLink"]

# The telemetry the link uses, at the rates it needs (Hz of the vehicle's time), asked for on the API
# link at connect: PX4's onboard streams (and ``dngvf sim``'s) send ~330 messages per vehicle-second,
# which at 8 vehicles and 10x is more than the client can parse in time; the rest is turned off on
# this link only (a ground station's link keeps its own streams).
CLIENT_STREAM_RATES: dict[int, float] = {
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 20.0,  # positions: 4 per guidance tick
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 20.0,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: 10.0,  # airspeed
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 2.0,  # pre-arm verdict
    # the vehicle's wind estimate, a slow quantity (``dngvf sim``'s is a τ = 10 s low-pass): at 2 Hz a
    # held value is at most 0.5 s (5 % of τ) old, WIND_STALE_S (5 s) passes only after 10 lost
    # messages, and 8 vehicles add 16 messages/s (PX4 sends it at 10 Hz on this link by default)
    mavlink.MAVLINK_MSG_ID_WIND_COV: 2.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.0,  # 0: off
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.0,  # each PX4 has its own origin: unused
    mavlink.MAVLINK_MSG_ID_ALTITUDE: 0.0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 0.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET: 0.0,
    mavlink.MAVLINK_MSG_ID_TIMESYNC: 0.0,  # the vehicles' stamps keep the clock
}

# a vehicle's wind estimate not refreshed by a WIND_COV for this long (link time, s) is dropped from
# its telemetry (None: the client falls back on its own estimator)
WIND_STALE_S = 5.0

_SIM_TO_PX4_CMD = {Mode.HOLD: Px4Mode.AUTO_LOITER, Mode.OFFBOARD: Px4Mode.OFFBOARD,
                   Mode.RTL: Px4Mode.AUTO_RTL, Mode.LAND: Px4Mode.AUTO_LAND}


class _Peer:
    """What the link knows of one vehicle: socket, parser, address, the latest of each message."""

    def __init__(self, index: int, sock: socket.socket | FaultySocket, sysid: int, key: bytes | None,
                 own: tuple[int, int]) -> None:
        self.index = index
        self.sock = sock
        self.noise: tuple[Vec3, Vec3] | None = None  # the last position's sensor noise (faults)
        self.sysid = sysid
        self.wire = MavlinkPeer(own[0], own[1], signing_key=key)
        self.mav = self.wire.mav  # encodes the messages
        self.addr: tuple[str, int] | None = None
        self.global_position: mavlink.MAVLink_global_position_int_message | None = None
        self.global_position_t = -math.inf  # link time it was received
        self.att: Vec3 = (0.0, 0.0, 0.0)
        self.airspeed = 0.0
        self.vtol = VtolState.UNDEFINED
        self.landed = LandedState.UNDEFINED
        self.mode: Mode | None = None
        self.armed = False
        self.hb_t = -math.inf
        self.home_alt: float | None = None
        self.acks: list[tuple[int, int]] = []  # (command, result) not yet consumed
        self.params: dict[str, float] = {}  # PARAM_VALUEs heard, by name
        self.texts: list[tuple[float, int, str]] = []  # STATUSTEXTs not yet taken: (time, severity, text)
        self.ready: bool | None = None  # SYS_STATUS pre-arm check (None: not reported)
        self.booting = False  # HEARTBEAT system_status UNINIT, BOOT or CALIBRATING: not ready to arm
        self.no_such_param: set[str] = set()  # names answered with PARAM_ERROR (does not exist)
        self.wind: Vec3 | None = None  # the last WIND_COV's wind (NED, m/s) ...
        self.wind_t = -math.inf  # ... and the link time it was heard
        self.tel: Telemetry | None = None
        self.bad = 0

    @property
    def ready_to_arm(self) -> bool | None:
        """The vehicle's own pre-arm verdict: not ready while it reports booting, else SYS_STATUS's."""
        return False if self.booting else self.ready


class MavlinkLink(Link):
    """``n`` PX4-speaking vehicles over UDP: vehicle ``i`` is heard on ``host:ports[i]`` with system id
    ``sysids[i]`` (default i + 1), and answered at the address it sends from. ``origin`` is the
    mission frame's (lat, lon, alt AMSL); ``time_scale`` the speed the vehicles are expected to run at
    (vehicle seconds per wall second) until their own clocks have been measured, about two seconds
    after first contact (1 for PX4 SITL or an aircraft; a wrong guess costs nothing after that).
    ``command_timeout_s`` is wall time (an ACK is a round trip, not vehicle time): the first try's
    wait, each next try waiting twice the last, and an ACK to any try answering the command.
    ``stream_rates``
    ({MAVLink message id: Hz}, 0 = off; default :data:`CLIENT_STREAM_RATES`) is asked of each vehicle
    when it is first heard and checked by :meth:`configure`; ``{}`` leaves its streams as they are.

    Without ``ports`` the ports are PX4 SITL's, :func:`px4_api_port` (``base_port + i``); PX4 sends
    every instance from 9 on to ``base_port + 9``, so more than 10 vehicles need explicit ``ports``
    (``dngvf sim`` serves ``port + i`` for any i: ``ports=tuple(range(base, base + n))``); that case is
    refused with a :class:`LinkError` rather than guessed.

    ``faults`` (:class:`~missions.link.faults.LinkFaults`) puts a
    :class:`~missions.link.faults.FaultySocket` between the link and each vehicle's socket: every
    datagram either way passes that vehicle's channel (loss, delay, duplicates, outages), and each
    GLOBAL_POSITION_INT gets its sensor noise."""

    hears_heartbeats = True
    carries_wire = True

    def __init__(self, n: int, *, ports: tuple[int, ...] | None = None, base_port: int = 14540,
                 host: str = "127.0.0.1", sysids: tuple[int, ...] | None = None,
                 origin: tuple[float, float, float] = PX4_SITL_HOME, time_scale: float = 1.0,
                 stream_hz: float = 20.0, stale_after_s: float = 1.0, command_timeout_s: float = 0.5,
                 command_retries: int = 3, system_id: int = 245, component_id: int = 191,
                 signing_key: bytes | None = None,
                 stream_rates: dict[int, float] | None = None, faults: LinkFaults | None = None) -> None:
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
        for name, v in (("time_scale", time_scale), ("command_timeout_s", command_timeout_s)):
            if not is_positive_number(v):
                raise LinkError(f"{name} must be a finite number > 0, got {v!r}")
        if signing_key is not None and (not isinstance(signing_key, bytes) or len(signing_key) != 32):
            raise LinkError("signing_key must be 32 bytes or None")
        self.origin = LocalTangentPlane(*origin)
        self.host, self.ports = host, ports
        # the wall clock read through this module's ``time`` at each call (tests put a fake one there)
        self.clock = VehicleClock(n, initial_rate=float(time_scale), wall=lambda: time.monotonic())
        self._timeout = float(command_timeout_s)
        self._retries = max(1, int(command_retries))
        self._own = (system_id, component_id)
        rates = dict(CLIENT_STREAM_RATES if stream_rates is None else stream_rates)
        for mid, hz in rates.items():
            if not isinstance(mid, int) or not (hz == 0 or is_positive_number(hz)):
                raise LinkError(f"stream_rates: {{message id: Hz >= 0}}, got {mid!r}: {hz!r}")
        self._rates = rates
        self._hb_next = 0.0
        self._peers: list[_Peer] = []
        if faults is not None and (not isinstance(faults, LinkFaults) or faults.n != n):
            raise LinkError(f"faults must be LinkFaults for {n} vehicles, got {faults!r}")
        self.faults = faults
        try:
            for k, (port, sid) in enumerate(zip(ports, sysids, strict=True)):
                raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                # with faults, the shim between this link and the vehicle's socket
                sk = raw if faults is None else FaultySocket(raw, k, faults, self.clock.now)
                self._peers.append(_Peer(k, sk, sid, signing_key, self._own))
                sk.setblocking(False)
                sk.bind((host, port))
        except OSError:
            self.close()
            raise
        self._by_fd = {p.sock.fileno(): p for p in self._peers}

    # --------------------------------------------------------------- clock and pump
    @property
    def time_s(self) -> float:
        """Link time (s): the vehicles' own, :class:`~missions.link.clock.VehicleClock`."""
        return self.clock.now()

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

    def _step(self, dt: float) -> None:
        self._pump(link_end=self.time_s + dt)

    def _pump(self, *, link_end: float | None = None, wall_end: float | None = None,
              done: Callable[[], bool] | None = None) -> None:
        """Read, stream and beat until link time ``link_end``, wall time ``wall_end`` or ``done()``,
        whichever comes first (at least one pass)."""
        fds = list(self._by_fd)
        while True:
            # what has arrived is read before the clock is judged: after a stall of this process the
            # clock has run on, and the messages waiting in the sockets are as fresh as it is
            ready, _, _ = select.select(fds, [], [], 0)
            for fd in self._held(ready):
                self._read(self._by_fd[fd])
            now = time.monotonic()
            t = self.time_s
            self._stream(t)
            if t >= self._hb_next:
                self._hb_next = t + 1.0  # 1 Hz of the vehicles' time, as a GCS beats on theirs
                for i in range(self.n):
                    self._send(i, self._peers[i].mav.heartbeat_encode(
                        mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                        mavlink.MAV_STATE_ACTIVE))
            if done is not None and done():
                return
            if (link_end is not None and t >= link_end - 1e-9) or (wall_end is not None and now >= wall_end):
                return
            # wake by the next setpoint or heartbeat due, not a whole period after this pass: waiting a
            # period from each pass would add every wake-up's latency to the stream's period (a loaded
            # machine then streams at 17 Hz instead of 20)
            rate = self.clock.rate
            due = min([self._hb_next, *(nx for nx, sp in zip(self._sp_next, self._sp, strict=True)
                                        if sp is not None), *self._held_due()])
            if link_end is not None:
                due = min(due, link_end)
            wait = min(self._stream_dt, due - t) / rate
            if wall_end is not None:
                wait = min(wait, wall_end - now)
            ready, _, _ = select.select(fds, [], [], max(0.0, wait))
            for fd in self._held(ready):
                self._read(self._by_fd[fd])

    def _held(self, ready: list[int]) -> list[int]:
        """The sockets ``select`` found readable, and those whose fault shim holds a datagram now due
        (the shims' held sends go out here too)."""
        if self.faults is None:
            return ready
        now, out = self.time_s, list(ready)
        for fd, p in self._by_fd.items():
            if isinstance(p.sock, FaultySocket):
                p.sock.flush(now)
                if p.sock.ready(now) and fd not in out:
                    out.append(fd)
        return out

    def _held_due(self) -> list[float]:
        """Link times the fault shims' held datagrams are due (none without faults)."""
        return [p.sock.due_s() for p in self._peers if isinstance(p.sock, FaultySocket)]

    def pump(self) -> None:
        """Read whatever is waiting (non-blocking) and keep the streams alive."""
        self._pump(wall_end=time.monotonic())

    def _read(self, p: _Peer) -> None:
        for _ in range(256):
            try:
                data, addr = p.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                continue
            msgs = p.wire.parse(data)
            if msgs is None:  # garbage from the network never stops the link
                p.bad += 1
                continue
            for m in msgs:
                if isinstance(m, mavlink.MAVLink_bad_data | mavlink.MAVLink_unknown):
                    p.bad += 1
                    continue
                if self._observers:
                    self._wire(p.index, m.get_msgbuf(), False)
                if m.get_srcSystem() != p.sysid or m.get_srcComponent() != 1:
                    continue
                first = p.addr is None
                p.addr = (addr[0], addr[1])
                if first:  # at once, before its full-rate streams pile up unread (configure() checks)
                    self._ask_streams(p, 0, self._rates)
                self._handle_message(p, m)

    def _handle_message(self, p: _Peer, m: mavlink.MAVLink_message) -> None:
        """Take one message ``m`` heard from vehicle ``p`` into what the link knows of it."""
        # the vehicle's time of the information, where the message carries it (else: heard now)
        stamp = getattr(m, "time_boot_ms", None)
        t = self.clock.heard(p.index, stamp / 1000.0) if isinstance(stamp, int) else self.time_s
        kind = m.get_type()
        if kind == "GLOBAL_POSITION_INT":
            p.global_position, p.global_position_t = m, t
            if self.faults is not None:
                p.noise = self.faults.noise(p.index)  # one draw per position heard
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
            # PX4 reports UNINIT until its estimator and checks are ready, then STANDBY
            p.booting = m.system_status in (mavlink.MAV_STATE_UNINIT, mavlink.MAV_STATE_BOOT,
                                            mavlink.MAV_STATE_CALIBRATING)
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
        elif kind == "SYS_STATUS":
            # the bit in "present" says the health bit is meant (MAVLink); PX4 sets it in "health" only,
            # once its checks pass: a health bit seen is a verdict, its absence alone is none
            prearm = mavlink.MAV_SYS_STATUS_PREARM_CHECK
            healthy = bool(m.onboard_control_sensors_health & prearm)
            p.ready = healthy if (m.onboard_control_sensors_present & prearm) else (True if healthy else None)
        elif kind == "PARAM_VALUE":
            p.params[m.param_id] = param_value(m.param_value, m.param_type)
        elif kind == "PARAM_ERROR":  # PX4: a name it does not have (MAV_PARAM_ERROR_DOES_NOT_EXIST)
            p.no_such_param.add(str(m.param_id))
        elif kind == "WIND_COV":
            if math.isfinite(m.wind_x) and math.isfinite(m.wind_y):  # NaN: PX4's "unknown"
                wz = float(m.wind_z) if math.isfinite(m.wind_z) else 0.0
                p.wind, p.wind_t = (float(m.wind_x), float(m.wind_y), wz), t  # telemetry() takes it in
        elif kind == "STATUSTEXT":
            if len(p.texts) < 256:  # nobody reading them must not grow without bound
                p.texts.append((t, int(m.severity), str(m.text)))

    def _wind(self, p: _Peer) -> Vec3 | None:
        """Vehicle ``p``'s last WIND_COV wind, None if none was heard within WIND_STALE_S."""
        return p.wind if self.time_s - p.wind_t <= WIND_STALE_S else None

    def _update(self, p: _Peer) -> None:
        g = p.global_position
        assert g is not None
        lat, lon, alt = g.lat * 1e-7, g.lon * 1e-7, g.alt / 1000.0
        n, e, d = self.origin.to_ned(lat, lon, alt)
        p.tel = Telemetry(p.global_position_t, (n, e, d), (g.vx / 100.0, g.vy / 100.0, g.vz / 100.0), p.att,
                          p.airspeed, lat, lon, alt, p.vtol, p.landed, p.mode, p.armed, p.hb_t,
                          p.ready_to_arm, self._wind(p))
        if p.noise is not None:
            p.tel = with_noise(p.tel, p.noise, self.origin)

    def telemetry(self, i: int) -> Telemetry | None:
        p = self._peers[self._check(i)]
        t = p.tel
        if t is not None and (t.mode is not p.mode or t.mode_time_s != p.hb_t or t.armed != p.armed
                              or t.vtol_state is not p.vtol
                              or t.landed_state is not p.landed or t.euler_rad != p.att
                              or t.ready_to_arm is not p.ready_to_arm
                              or t.wind_ned_m_s != self._wind(p)):
            self._update(p)  # newer heartbeat/state/attitude/wind than the last position (or a stale wind)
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

    def status_texts(self, i: int) -> list[tuple[float, int, str]]:
        p = self._peers[self._check(i)]
        texts, p.texts = p.texts, []
        return texts

    def _read_params(self, i: int, names: tuple[str, ...]) -> dict[str, float]:
        return self.read_params_of((i,), names)[i]

    def read_params_of(self, vehicles: Sequence[int], names: Sequence[str]) -> dict[int, dict[str, float]]:
        """PARAM_REQUEST_READ by name to every vehicle at once, ``command_retries`` rounds of
        ``command_timeout_s`` (wall) for the names neither answered nor refused (PX4 answers a name it
        does not have with PARAM_ERROR)."""
        names = param_names(names)
        peers = [self._peers[self._check(i)] for i in vehicles]
        peers = [p for p in peers if p.addr is not None]
        for p in peers:
            for name in names:
                p.params.pop(name, None)  # only an answer to this request counts
                p.no_such_param.discard(name)

        def done() -> bool:
            return all(n in p.params or n in p.no_such_param for p in peers for n in names)

        for _ in range(self._retries):
            if done():
                break
            for p in peers:
                for name in names:
                    if name not in p.params and name not in p.no_such_param:
                        self._send(p.index, p.mav.param_request_read_encode(p.sysid, 1, name.encode(), -1))
            self._pump(wall_end=time.monotonic() + self._timeout, done=done)
        out: dict[int, dict[str, float]] = {i: {} for i in vehicles}
        for p in peers:
            out[p.index] = {n: p.params[n] for n in names if n in p.params}
        return out

    def _ask_streams(self, p: _Peer, attempt: int, rates: dict[int, float]) -> None:
        for mid, hz in rates.items():
            self._send(p.index, p.mav.command_long_encode(
                p.sysid, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, attempt, float(mid),
                1e6 / hz if hz > 0 else -1.0, 0, 0, 0, 0, 0))

    def configure(self, vehicles: Sequence[int]) -> list[str]:
        """SET_MESSAGE_INTERVAL for every stream of ``stream_rates`` (0 Hz: off), to every vehicle at
        once, the unacknowledged ones again up to ``command_retries`` times."""
        cmd = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
        peers = [self._peers[self._check(i)] for i in vehicles]
        peers = [p for p in peers if p.addr is not None]
        want = {p.index: dict(self._rates) for p in peers}
        got: dict[int, dict[int, int]] = {p.index: {} for p in peers}
        for p in peers:
            p.acks = [a for a in p.acks if a[0] != cmd]
        for attempt in range(self._retries):
            order: dict[int, list[int]] = {}
            for p in peers:
                order[p.index] = [m for m in want[p.index] if m not in got[p.index]]
                self._ask_streams(p, attempt, {m: want[p.index][m] for m in order[p.index]})

            def done(order: dict[int, list[int]] = order) -> bool:
                return all(sum(a[0] == cmd for a in self._peers[i].acks) >= len(ms)
                           for i, ms in order.items())

            self._pump(wall_end=time.monotonic() + self._timeout, done=done)
            for i, ms in order.items():
                # ACKs carry no message id: they answer the requests in the order sent (UDP to one
                # port keeps it on a host; across a radio a reordered answer only mislabels a result)
                acks = [a[1] for a in self._peers[i].acks if a[0] == cmd]
                self._peers[i].acks = [a for a in self._peers[i].acks if a[0] != cmd]
                for mid, res in zip(ms, acks, strict=False):
                    got[i][mid] = res
            if all(len(got[i]) == len(want[i]) for i in got):
                break
        problems = []
        for p in peers:
            bad = {mid: r for mid, r in got[p.index].items() if r != mavlink.MAV_RESULT_ACCEPTED}
            lost = [mid for mid in want[p.index] if mid not in got[p.index]]
            if bad or lost:
                problems.append(f"vehicle {p.index}: stream rates not set (message ids refused: "
                                f"{sorted(bad)}, unanswered: {sorted(lost)})")
        return problems

    # --------------------------------------------------------------- send
    def _send(self, i: int, msg: mavlink.MAVLink_message) -> bool:
        p = self._peers[i]
        if p.addr is None:
            return False  # not heard yet: PX4 answers only after it has sent to us
        buf = p.wire.pack(msg)
        try:
            p.sock.sendto(buf, p.addr)
        except OSError:
            return False
        if self._observers:
            self._wire(i, buf, True)
        return True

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
        p.acks = [a for a in p.acks if a[0] != command]
        for attempt in range(self._retries):
            self._send(i, p.mav.command_long_encode(p.sysid, 1, command, attempt, *pp))
            got: list[int] = []

            def done(p: _Peer = p, got: list[int] = got) -> bool:
                for a in p.acks:
                    if a[0] == command and a[1] != mavlink.MAV_RESULT_IN_PROGRESS:
                        got.append(a[1])
                        return True
                return False

            # each try waits twice the last (0.5, 1, 2 s): with the late ACKs of earlier tries taken
            # too, a round trip of up to ~3 s is answered (a radio link, a loaded host)
            self._pump(wall_end=time.monotonic() + self._timeout * 2**attempt, done=done)
            if got:
                p.acks = [a for a in p.acks if a[0] != command]
                try:
                    return LinkAck(name, Result(got[0]))
                except ValueError:
                    return LinkAck(name, Result.FAILED, f"unknown MAV_RESULT {got[0]}")
        return LinkAck(name, None, f"no COMMAND_ACK after {self._retries} tries")

    def _arm(self, i: int) -> LinkAck:
        return self.command(i, "arm", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))

    def _disarm(self, i: int, force: bool) -> LinkAck:
        force_magic = 21196.0 if force else 0.0  # PX4's "disarm in the air" confirmation
        return self.command(i, "disarm", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, force_magic))

    def _takeoff(self, i: int, altitude_m: float) -> LinkAck:
        p = self._peers[self._check(i)]
        if not is_positive_number(altitude_m):
            raise LinkError(f"takeoff altitude must be finite and > 0, got {altitude_m!r}")
        if p.home_alt is None:
            return LinkAck("takeoff", None, "home altitude unknown (no position yet)")
        nan = math.nan
        # NAV_TAKEOFF's param7 is AMSL (PX4); latitude/longitude NaN = here
        return self.command(i, "takeoff", mavlink.MAV_CMD_NAV_TAKEOFF,
                            (-1.0, 0.0, 0.0, nan, nan, nan, p.home_alt + altitude_m))

    def _transition(self, i: int, to_fw: bool) -> LinkAck:
        state = mavlink.MAV_VTOL_STATE_FW if to_fw else mavlink.MAV_VTOL_STATE_MC
        return self.command(i, "transition", mavlink.MAV_CMD_DO_VTOL_TRANSITION, (float(state), 0.0))

    def _set_mode(self, i: int, mode: Mode) -> LinkAck:
        px4 = _SIM_TO_PX4_CMD.get(mode)
        if px4 is None:
            raise LinkError(f"set_mode takes HOLD, OFFBOARD, RTL or LAND, got {mode!r}")
        main, sub = px4.value
        return self.command(i, f"set_mode({mode.name})", mavlink.MAV_CMD_DO_SET_MODE,
                            (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)))
