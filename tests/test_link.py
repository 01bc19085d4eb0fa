"""The Link layer on its own: one mission NED frame over vehicles with different PX4 homes, staleness,
command timeouts, the same Telemetry from InProcessLink and MavlinkLink, the 20 Hz setpoint stream."""

from __future__ import annotations

import itertools
import math
import random
import select
import socket
import threading
import time
from types import SimpleNamespace
from typing import Any

import pytest
from mavlink_helpers import free_port_block
from pymavlink.dialects.v20 import common as mavlink

import missions.link.mavlink as link_module
from autopilot import LocalTangentPlane
from autopilot.modes import LandedState, Mode, Result, VtolState
from missions.link import InProcessLink, Link, LinkAck, LinkError, MavlinkLink, Telemetry, px4_api_port
from missions.link.base import LinkObserver
from missions.link.mavlink import CLIENT_STREAM_RATES
from sim.server import ServerConfig, SimServer
from sim.world import Placement, World, WorldConfig

ORIGIN = (47.397742, 8.545594, 488.0)  # the worlds' default origin (PX4 SITL's home)
# far apart, so each vehicle's home (PX4's local origin) is somewhere else: two on the ground, one
# airborne in fixed-wing loiter (its home is where it starts, 100 m up)
HOMES = (Placement(), Placement(north_m=1500.0, east_m=300.0, heading_deg=90.0),
         Placement(north_m=-800.0, east_m=-2500.0, alt_agl_m=100.0, airspeed_m_s=15.0, pitch_deg=3.4))


class FakeClock:
    """The clock and ``select`` of :mod:`missions.link.mavlink` (``time.monotonic``, ``select.select``):
    time moves only while the link waits, by the timeout it asked for plus a wake-up latency drawn
    uniformly from [0, ``max_latency_s``] (what a loaded machine adds to every wait). A datagram
    already waiting ends a wait at once, as select does; the real wait for one is capped at 2 ms, so
    loopback delivery is seen without the test's outcome depending on the real clock."""

    def __init__(self, max_latency_s: float = 0.0, seed: int = 0) -> None:
        self.now = 1000.0
        self.max_latency_s = max_latency_s
        self._rng = random.Random(seed)

    def monotonic(self) -> float:
        return self.now

    def select(self, r: list[int], w: list[int], x: list[int],
               timeout: float | None = None) -> tuple[list[int], list[int], list[int]]:
        ready = select.select(r, w, x, 0.0 if not timeout else min(timeout, 0.002))
        if not ready[0] and timeout:
            self.now += timeout + self._rng.uniform(0.0, self.max_latency_s)
        return ready


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> Any:
    """Put every MavlinkLink built after this on a :class:`FakeClock` (latency 0 unless set)."""
    c = FakeClock()
    monkeypatch.setattr(link_module, "time", SimpleNamespace(monotonic=c.monotonic, time=time.time))
    monkeypatch.setattr(link_module, "select", SimpleNamespace(select=c.select))
    return c


class RecordingLink(MavlinkLink):
    """A MavlinkLink that also keeps the latest LOCAL_POSITION_NED of each vehicle (PX4's own frame)."""

    def __init__(self, n: int, **kw: Any) -> None:
        super().__init__(n, **kw)
        self.local: dict[int, tuple[float, float, float]] = {}
        self._idx = {id(p): i for i, p in enumerate(self._peers)}

    def _handle_message(self, p: Any, m: mavlink.MAVLink_message) -> None:
        if m.get_type() == "LOCAL_POSITION_NED":
            self.local[self._idx[id(p)]] = (m.x, m.y, m.z)
        super()._handle_message(p, m)


class Served:
    """A SimServer and a MavlinkLink on free loopback ports, driven from the test (one thread) or by a
    server thread (for commands, which wait for their COMMAND_ACK)."""

    def __init__(self, placements: tuple[Placement, ...], *, origin: tuple[float, float, float] = ORIGIN,
                 speed: float = 1.0, **link_kw: Any) -> None:
        n = len(placements)
        base = free_port_block(2 * n)
        # LOCAL_POSITION_NED kept on (the client's link turns it off): the tests compare PX4's frames
        rates = {**CLIENT_STREAM_RATES, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0}
        self.link = RecordingLink(n, ports=tuple(range(base, base + n)), origin=origin, time_scale=speed,
                                  stream_rates=rates, **link_kw)
        try:
            self.srv = SimServer(ServerConfig(world=WorldConfig(placements=placements), port=base,
                                              local_port=base + n, speed=speed, gcs=False))  # API link only
        except BaseException:
            self.link.close()
            raise
        self.world = self.srv.world
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def step(self, sim_s: float, only: tuple[int, ...] | None = None) -> None:
        """Step the world ``sim_s`` as fast as it goes; endpoints (all, or ``only``) serve each step."""
        eps = self.srv.endpoints if only is None else tuple(self.srv.endpoints[i] for i in only)
        w = self.world
        end = w.time_s + sim_s
        k = 0
        while w.time_s < end - 1e-9:
            w.step()
            for ep in eps:
                ep.poll()
                ep.tick()
            k += 1
            if k % 5 == 0:
                self.link.pump()
        self.link.pump()

    def start(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self.srv.run, kwargs={"stop": self._stop.is_set,
                                                                      "max_wall_s": 20.0}, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        if self._thread is not None:
            self._stop.set()
            self._thread.join(5.0)
            assert not self._thread.is_alive()
            self._thread = None

    def wait_heard(self, timeout_s: float = 5.0) -> None:
        end = time.monotonic() + timeout_s
        while not all(self.link.heard(i) for i in range(self.link.n)) and time.monotonic() < end:
            self.link.advance(0.05 * self.link.clock.rate)
        assert all(self.link.heard(i) for i in range(self.link.n))

    def close(self) -> None:
        self.stop()
        self.srv.close()
        self.link.close()


@pytest.fixture
def served() -> Any:
    made: list[Served] = []

    def make(*a: Any, **kw: Any) -> Served:
        s = Served(*a, **kw)
        made.append(s)
        return s

    yield make
    for s in made:
        s.close()


# ------------------------------------------------------------------------------ one mission frame
@pytest.mark.parametrize("shift", [(0.0, 0.0, 0.0), (400.0, -250.0, -20.0)])
def test_one_mission_frame_over_different_px4_homes(served: Any, shift: tuple[float, float, float]) -> None:
    world_ltp = LocalTangentPlane(*ORIGIN)
    origin = world_ltp.to_geodetic(*shift)  # the mission frame's origin, `shift` (NED) from the world's
    s = served(HOMES, origin=origin)
    s.step(1.0)
    link, w = s.link, s.world
    homes = [w.vehicle(i).home_ned for i in range(3)]
    assert math.dist(homes[0], homes[1]) > 1000 and math.dist(homes[0], homes[2]) > 2000
    for i in range(3):
        t = link.telemetry(i)
        assert t is not None
        truth = w.state(i).position_ned_m
        # each PX4 reports its local position about its own home ...
        local = s.link.local[i]
        moved = 15.0 * 0.05 if i == 2 else 0.05  # the airborne one flies on between two messages
        assert math.dist(tuple(a + b for a, b in zip(local, homes[i], strict=True)), truth) < moved + 0.05
        if i < 2:
            assert math.dist(local, (0.0, 0.0, 0.0)) < 0.5
        # ... and the link places every vehicle in the one mission frame from its global position
        expect = LocalTangentPlane(*origin).to_ned(*world_ltp.to_geodetic(*truth))
        assert math.dist(t.position_ned_m, expect) < moved + 0.05
        # which, near the origin, is the world's frame shifted by the origin's offset
        shifted = tuple(a - b for a, b in zip(truth, shift, strict=True))
        assert math.dist(t.position_ned_m, shifted) < moved + 1.0
    # the whole team in one frame: distances between vehicles are those of the world
    for i, j in ((0, 1), (0, 2), (1, 2)):
        d_link = math.dist(link.telemetry(i).position_ned_m, link.telemetry(j).position_ned_m)
        d_world = math.dist(w.state(i).position_ned_m, w.state(j).position_ned_m)
        assert abs(d_link - d_world) < 1.5


# ------------------------------------------------------------------------------ staleness
# staleness is counted on the link's clock (a FakeClock here: the world is stepped by the test and
# the link's time moves only when it waits, so the load of the machine cannot move the instants)
def test_stale_when_the_server_stops(clock: FakeClock, served: Any) -> None:
    s = served((Placement(), Placement(east_m=20.0)), stale_after_s=0.3)
    link = s.link
    assert link.fresh() == () and link.is_stale(0) and link.telemetry(0) is None  # nothing heard yet
    s.step(1.1)  # every stream heard (HEARTBEAT is 1 Hz), at link time 0
    heard = [link.telemetry(i).time_s for i in range(2)]  # type: ignore[union-attr]
    assert link.fresh() == (0, 1) and not link.is_stale(1)
    # the server stops: nothing more comes in. Staleness counts from each position's own stamp (the
    # vehicle's time of the information), on the link clock that the last stamps set
    last = min(heard)
    link.advance(last + 0.29 - link.time_s)
    assert link.fresh() == (0, 1)  # not yet: 0.29 s < stale_after_s = 0.3 since the older position
    link.advance(0.02 + max(heard) - last)
    assert link.fresh() == () and link.is_stale(0) and link.is_stale(1)  # both > 0.3 s
    # the last telemetry is kept, only marked stale
    assert [link.telemetry(i).time_s for i in range(2)] == heard  # type: ignore[union-attr]


def test_one_vehicle_stale_the_other_fresh(clock: FakeClock, served: Any) -> None:
    s = served((Placement(), Placement(east_m=20.0)), stale_after_s=0.3, speed=1.0)
    s.step(1.1)  # both heard
    assert s.link.fresh() == (0, 1)
    t0 = s.link.time_s
    for _ in range(30):  # 0.6 s of world and link time: only vehicle 0's endpoint keeps serving
        s.step(0.02, only=(0,))
        s.link.advance(0.02)
    # the link's clock is the vehicles' (0.6 s of stamps), run on at their rate while the link waits:
    # ahead of the last stamp by the last wait (0.02 s) and the few world steps (8.3 ms each) by which
    # the two vehicles' first stamps were read apart (their offsets are set from those instants)
    assert 0.6 - 1e-9 <= s.link.time_s - t0 <= 0.6 + 0.02 + 3 * 0.0084
    assert s.link.fresh() == (0,) and s.link.is_stale(1)


def test_in_process_staleness_follows_the_cut() -> None:
    link = InProcessLink(World(WorldConfig(n_vehicles=2)), stale_after_s=0.5)
    link.advance(0.1)
    assert link.fresh() == (0, 1)
    link.cut(1)
    link.advance(0.4)
    assert link.fresh() == (0, 1)
    link.advance(0.2)
    assert link.fresh() == (0,)
    link.cut(1, False)
    link.advance(0.02)
    assert link.fresh() == (0, 1)


# ------------------------------------------------------------------------------ command timeouts
class FakeVehicle:
    """A raw UDP peer speaking as system 1: heartbeats, never an ACK; it records what it is sent."""

    def __init__(self, link_port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.mav = mavlink.MAVLink(None, 1, 1)
        self.mav.robust_parsing = True
        self.to = ("127.0.0.1", link_port)
        self.got: list[tuple[float, mavlink.MAVLink_message]] = []

    def heartbeat(self) -> None:
        self.sock.sendto(self.mav.heartbeat_encode(22, 12, 0, 0x03040000, 3).pack(self.mav), self.to)

    def read(self) -> list[mavlink.MAVLink_message]:
        while True:
            try:
                data, _ = self.sock.recvfrom(65535)
            except BlockingIOError:
                break
            now = time.monotonic()
            self.mav.buf, self.mav.buf_index = bytearray(), 0
            for m in self.mav.parse_buffer(data) or []:
                self.got.append((now, m))
        return [m for _, m in self.got]

    def of(self, kind: str) -> list[tuple[float, mavlink.MAVLink_message]]:
        self.read()
        return [(t, m) for t, m in self.got if m.get_type() == kind]

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def fake() -> Any:
    """A link on the machine's clock and a FakeVehicle."""
    port = free_port_block(1)
    link = MavlinkLink(1, ports=(port,), command_timeout_s=0.15, command_retries=2)
    v = FakeVehicle(port)
    try:
        yield link, v
    finally:
        link.close()
        v.close()


@pytest.fixture
def fake_on_clock(clock: FakeClock) -> Any:
    """The same on a :class:`FakeClock` (link, vehicle, clock)."""
    port = free_port_block(1)
    link = MavlinkLink(1, ports=(port,), command_timeout_s=0.15, command_retries=2)
    v = FakeVehicle(port)
    try:
        yield link, v, clock
    finally:
        link.close()
        v.close()


def _hear(link: MavlinkLink, v: FakeVehicle) -> None:
    """The vehicle's heartbeat reaches the link (which then knows where to send)."""
    v.heartbeat()
    for _ in range(200):
        link.advance(0.05)
        if link.heartbeat_heard(0):
            return
    raise AssertionError("the FakeVehicle's HEARTBEAT never reached the link")


# a loaded machine: every wait of the link's loop ends up to 20 ms late (the failure this stands for,
# 17 setpoints in 1 s where 20 were due, is a mean lateness of ≈ 9 ms per wake of a loop that slept a
# whole period after each send: 1 s / 17 ≈ 59 ms)
LOAD_S = 0.02


def test_command_times_out_with_result_none(fake_on_clock: Any) -> None:
    link, v, clock = fake_on_clock
    ack = link.arm(0)
    assert ack.result is None and ack.timed_out and not ack.accepted and "not heard" in ack.reason
    _hear(link, v)
    clock.max_latency_s = LOAD_S
    t0 = link.time_s
    ack = link.arm(0)
    took = link.time_s - t0
    assert ack.result is None and ack.timed_out and ack.command == "arm"
    # 2 tries, 0.15 s then twice that (the back-off) on the link's clock; each try ends at the first
    # pass of the loop past its deadline, which comes at most one wake-up latency late
    assert "2 tries" in ack.reason and 0.45 - 1e-9 <= took <= 0.45 + 2 * LOAD_S + 1e-9
    # (the stream rates asked for at first contact, SET_MESSAGE_INTERVAL, aside)
    longs = [m for _, m in v.of("COMMAND_LONG") if m.command != mavlink.MAV_CMD_SET_MESSAGE_INTERVAL]
    assert [m.command for m in longs] == [400, 400] and [m.confirmation for m in longs] == [0, 1]
    assert (longs[0].target_system, longs[0].target_component, longs[0].param1) == (1, 1, 1.0)
    # no position heard: a takeoff cannot be given an AMSL altitude, so it is not even sent
    ack = link.takeoff(0, 30.0)
    assert ack.result is None and "home" in ack.reason


def test_command_times_out_when_the_server_stops(served: Any) -> None:
    # a server thread answers within milliseconds; 3 tries × 0.25 s give a loaded machine 0.75 s
    s = served((Placement(),), command_timeout_s=0.25, command_retries=3)
    s.start()
    s.wait_heard()
    assert s.link.arm(0).result is Result.ACCEPTED
    assert s.link.disarm(0).accepted
    s.stop()
    ack = s.link.arm(0)
    assert ack.result is None and ack.timed_out
    assert not s.world.vehicle(0).armed


def test_in_process_cut_link_times_out() -> None:
    link = InProcessLink(World(WorldConfig(n_vehicles=2)))
    link.cut(0)
    ack = link.arm(0)
    assert ack.result is None and ack.timed_out
    assert link.arm(1).accepted and not link.world.vehicle(0).armed


# ------------------------------------------------------------------------------ same telemetry
def _compare(a: Telemetry, b: Telemetry, moving: bool) -> None:
    """``a`` over MAVLink, ``b`` in-process, the same world state."""
    pos_tol = 0.5 if moving else 0.05  # GPI is up to one 50 Hz period older than the state
    assert math.dist(a.position_ned_m, b.position_ned_m) < pos_tol
    assert math.dist(a.velocity_ned_m_s, b.velocity_ned_m_s) < (0.3 if moving else 0.02)
    for x, y in zip(a.euler_rad, b.euler_rad, strict=True):
        assert abs(math.remainder(x - y, math.tau)) < (0.03 if moving else 1e-3)
    assert abs(a.airspeed_m_s - b.airspeed_m_s) < (0.5 if moving else 0.05)
    assert abs(a.lat_deg - b.lat_deg) < 1e-5 and abs(a.lon_deg - b.lon_deg) < 1e-5
    assert abs(a.alt_msl_m - b.alt_msl_m) < (0.3 if moving else 0.01)
    assert abs(a.altitude_m - b.altitude_m) < (0.3 if moving else 0.01)
    assert (a.vtol_state, a.landed_state, a.mode, a.armed) == (b.vtol_state, b.landed_state, b.mode, b.armed)


def test_in_process_and_mavlink_give_the_same_telemetry(served: Any) -> None:
    s = served(HOMES)
    s.step(1.2)  # every stream heard (HEARTBEAT is 1 Hz)
    ip = InProcessLink(s.world)  # the same world, read directly
    for i, moving in ((0, False), (1, False), (2, True)):
        a, b = s.link.telemetry(i), ip.telemetry(i)
        assert a is not None and b is not None
        _compare(a, b, moving)
    a, b = s.link.telemetry(0), ip.telemetry(0)
    assert (a.mode, a.armed, a.vtol_state, a.landed_state) == (Mode.DISARMED, False, VtolState.MC,
                                                              LandedState.ON_GROUND)
    a = s.link.telemetry(2)
    assert (a.mode, a.armed, a.vtol_state, a.landed_state) == (Mode.HOLD, True, VtolState.FW,
                                                              LandedState.IN_AIR)
    # a change of state (arming) reaches both the same way
    s.start()
    assert s.link.arm(0).accepted
    s.link.advance(0.3)
    s.stop()
    s.step(0.05)
    ip = InProcessLink(s.world)
    _compare(s.link.telemetry(0), ip.telemetry(0), False)
    assert s.link.telemetry(0).mode is Mode.HOLD and s.link.telemetry(0).armed
    # both clocks tell how old the telemetry is the same way: fresh now
    assert not s.link.is_stale(0) and not ip.is_stale(0)


# ------------------------------------------------------------------------------ the setpoint stream
def _q(roll: float) -> tuple[float, float, float, float]:
    return (math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0)


PERIOD_S = 0.05  # the links' default stream_hz = 20


def _on_the_grid(stamps_ms: list[int], late_s: float) -> None:
    """Setpoint k was sent no earlier than k periods after the first and at most ``late_s`` after
    that (time_boot_ms is the link clock truncated to ms: ±1 ms)."""
    for k, st in enumerate(stamps_ms):
        lag = st - stamps_ms[0] - 1000 * PERIOD_S * k
        assert -1 <= lag <= 1000 * late_s + 1, (k, lag, stamps_ms)


def test_mavlink_attitude_stream_at_20_hz_until_stopped(fake_on_clock: Any) -> None:
    """The stream's period on the clock that drives it (the link's), with every wait of the link's
    loop woken up to LOAD_S late: the period stays 50 ms, each setpoint at most one wake-up late."""
    link, v, clock = fake_on_clock
    _hear(link, v)
    clock.max_latency_s = LOAD_S
    link.set_attitude_target(0, _q(0.2), 0.6)
    link.advance(1.0)
    sp = v.of("SET_ATTITUDE_TARGET")
    stamps = [m.time_boot_ms for _, m in sp]  # the link's clock when each was sent
    # the first at once, then one per 50 ms of link time: 20 more in 1.0 s (the 20th due at the very
    # end, sent if the loop's last pass is not earlier than the end, which it never is)
    assert len(sp) in (20, 21)
    _on_the_grid(stamps, LOAD_S)  # no drift: the period is 50 ms, not 50 ms + the latency
    gaps = [b - a for a, b in itertools.pairwise(stamps)]
    assert max(gaps) <= 1000 * (PERIOD_S + LOAD_S) + 1  # PX4's offboard timeout (0.5 s) is far
    m = sp[-1][1]
    assert (m.target_system, m.target_component) == (1, 1) and abs(m.thrust - 0.6) < 1e-6
    assert abs(m.q[1] - math.sin(0.1)) < 1e-6 and m.type_mask & 0b111 == 0b111  # attitude + thrust only
    # a new setpoint replaces the old one in the stream, which also runs while a command waits
    link.set_attitude_target(0, _q(-0.2), 0.5)
    n0 = len(v.of("SET_ATTITUDE_TARGET"))
    assert link.arm(0).timed_out  # 0.15 + 0.30 s with no ACK, each try ending ≤ LOAD_S late
    sp = v.of("SET_ATTITUDE_TARGET")[n0 - 1:]
    # the new one at once, then one per 50 ms over the [0.45, 0.49] s the command waited: 9 more
    assert len(sp) == 10 and all(abs(m.q[1] + math.sin(0.1)) < 1e-6 for _, m in sp)
    _on_the_grid([m.time_boot_ms for _, m in sp], LOAD_S)
    assert link.streaming(0)
    link.stop_stream(0)
    assert not link.streaming(0)
    n1 = len(v.of("SET_ATTITUDE_TARGET"))
    link.advance(0.4)
    assert len(v.of("SET_ATTITUDE_TARGET")) == n1  # stopped


def test_mavlink_stream_on_the_machine_clock_sends_each_setpoint_when_due(
        fake: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    """The stream on the real clock, whatever the load: what the OS's wake-ups cannot change. Every
    pass of the link's loop is recorded (its link time, the setpoints it sent) with every wait it
    asked of select; the stream as documented is replayed on those passes."""
    link, v = fake
    _hear(link, v)
    passes: list[tuple[float, int]] = []  # (link time of a pass of the sending loop, setpoints sent)
    waits: list[tuple[int, float]] = []  # (index of the pass that asked, seconds asked of select)
    sent = [0]
    send0, stream0 = link._send_attitude, link._stream

    def send(i: int, q: Any, thrust: float) -> None:
        sent[0] += 1
        send0(i, q, thrust)

    def stream(now: float) -> None:
        before = sent[0]
        stream0(now)
        passes.append((now, sent[0] - before))

    def spy_select(r: list[int], w: list[int], x: list[int], timeout: float) -> Any:
        waits.append((len(passes) - 1, timeout))
        return select.select(r, w, x, timeout)

    link._send_attitude = send  # type: ignore[method-assign]
    link._stream = stream  # type: ignore[method-assign]
    monkeypatch.setattr(link_module, "select", SimpleNamespace(select=spy_select))
    t_a = link.time_s
    link.set_attitude_target(0, _q(0.2), 0.6)
    t_b = link.time_s
    due = link._sp_next[0]
    assert t_a + PERIOD_S <= due <= t_b + PERIOD_S  # the first re-send is due a period after it was given
    passes.clear()
    waits.clear()
    link.advance(1.0)
    t_end = link.time_s
    # the documented stream replayed: a setpoint is due a period after the previous one was due (or
    # after it was sent, if that was a whole period late: a stall never bursts); a pass sends
    # exactly when one is due
    due_after: list[float] = []
    late: list[float] = []
    for now, k in passes:
        assert k == (1 if now >= due else 0), (now, due)
        if k:
            late.append(now - due)
            due = due + PERIOD_S if due + PERIOD_S > now else now + PERIOD_S
        due_after.append(due)
    # the loop never sleeps past the next setpoint due (time_scale 1: link s = wall s)
    for j, timeout in waits:
        assert passes[j][0] + timeout <= due_after[j] + 1e-9, (j, timeout)
    # every setpoint sent reached the vehicle, stamped with the link clock of the pass that sent it
    got = [m.time_boot_ms for _, m in v.of("SET_ATTITUDE_TARGET")][1:]  # after the one sent at once
    sending = [j for j, (_, k) in enumerate(passes) if k]
    assert len(got) == len(sending) >= 2
    for st, j in zip(got, sending, strict=True):
        nxt = passes[j + 1][0] if j + 1 < len(passes) else t_end
        assert int(passes[j][0] * 1000) <= st <= int(nxt * 1000)
    # hence no setpoint comes later than a period after the previous one + how late the loop's
    # wake-up was (the OS's share, measured)
    when = [passes[j][0] for j in sending]
    for (a, b), lat in zip(itertools.pairwise(when), late[1:], strict=True):
        assert b - a <= PERIOD_S + lat + 1e-9
    print(f"{len(got)} re-sends in {t_end - t_b:.3f} s of link time; wake-ups up to "
          f"{1000 * max(late):.2f} ms late")


def test_in_process_attitude_stream_at_20_hz_until_stopped() -> None:
    link = InProcessLink(World(WorldConfig(n_vehicles=1)))
    got: list[tuple[float, tuple[float, ...], float]] = []
    world = link.world
    orig = world.set_attitude_target

    def spy(i: int, q: Any, thrust: float) -> None:
        got.append((world.time_s, tuple(q), thrust))
        orig(i, q, thrust)

    world.set_attitude_target = spy  # type: ignore[method-assign]
    link.set_attitude_target(0, _q(0.1), 0.4)
    link.advance(2.0)
    assert 40 <= len(got) <= 41  # 20 Hz of simulated time
    gaps = [b[0] - a[0] for a, b in itertools.pairwise(got)]
    assert max(gaps) < 0.05 + world.dt + 1e-9
    link.stop_stream(0)
    n = len(got)
    link.advance(1.0)
    assert len(got) == n


# ------------------------------------------------------------------------------ observers
class Watcher(LinkObserver):
    """Asks the link to stop every ``period_s`` and writes down everything it is told."""

    def __init__(self, start_s: float, period_s: float) -> None:
        self.next, self.period = start_s, period_s
        self.stops: list[float] = []
        self.setpoints: list[tuple[int, tuple[float, ...], float]] = []
        self.stopped: list[int] = []
        self.commands: list[tuple[int, str, bool]] = []

    def next_instant_s(self) -> float:
        return self.next

    def on_advance(self, time_s: float) -> None:
        self.stops.append(time_s)
        while self.next <= time_s + 1e-9:
            self.next += self.period

    def on_setpoint(self, i: int, q_wxyz: tuple[float, float, float, float], thrust: float) -> None:
        self.setpoints.append((i, tuple(q_wxyz), thrust))

    def on_stream_stopped(self, i: int) -> None:
        self.stopped.append(i)

    def on_command(self, i: int, ack: LinkAck) -> None:
        self.commands.append((i, ack.command, ack.accepted))


def test_an_observer_sees_each_stop_setpoint_and_command() -> None:
    link = InProcessLink(World(WorldConfig(n_vehicles=2)))
    w = Watcher(link.time_s, 0.25)
    link.add_observer(w)
    link.advance(1.0)
    # stops at the start, at every instant asked for, and at the end; the world's clock is on them
    assert w.stops == pytest.approx([0.0, 0.25, 0.5, 0.75, 1.0], abs=link.world.dt)
    link.advance(0.1)  # an advance shorter than the period stops at its start and end only
    assert w.stops[5:] == pytest.approx([1.0, 1.1], abs=link.world.dt)
    assert link.arm(1).accepted
    link.cut(0)
    assert link.arm(0).timed_out
    assert w.commands == [(1, "arm", True), (0, "arm", False)]
    link.set_attitude_target(1, _q(0.1), 0.4)
    assert w.setpoints == [(1, tuple(float(x) for x in _q(0.1)), 0.4)]
    link.stop_stream(1)
    assert w.stopped == [1]
    link.remove_observer(w)
    link.advance(0.5)
    assert len(w.stops) == 7
    with pytest.raises(LinkError):
        link.add_observer(object())  # type: ignore[arg-type]


def test_an_observer_does_not_change_the_flight() -> None:
    """Stopping at an observer's instants steps the same world as one advance: the same state."""
    a, b = (InProcessLink(World(WorldConfig(n_vehicles=1))) for _ in range(2))
    b.add_observer(Watcher(0.0, 0.07))
    for link in (a, b):
        assert link.arm(0).accepted and link.takeoff(0, 20.0).accepted
        link.advance(3.0)
    ta, tb = a.telemetry(0), b.telemetry(0)
    assert ta is not None and tb is not None
    assert ta.time_s == tb.time_s and ta.position_ned_m == tb.position_ned_m


def test_links_tell_heartbeats_apart_only_over_mavlink(fake: Any) -> None:
    link = InProcessLink(World(WorldConfig(n_vehicles=1)))
    assert not link.hears_heartbeats and link.heard(0) and link.heartbeat_heard(0)
    mav = fake[0]
    assert mav.hears_heartbeats and not mav.heartbeat_heard(0) and not mav.heard(0)  # nothing read yet


@pytest.mark.parametrize("make", ["in_process", "mavlink"])
def test_both_links_refuse_bad_setpoints_alike(make: str, fake: Any) -> None:
    link: Link = InProcessLink(World(WorldConfig(n_vehicles=1))) if make == "in_process" else fake[0]
    with pytest.raises(LinkError):
        link.set_attitude_target(0, (math.nan, 0.0, 0.0, 1.0), 0.5)
    with pytest.raises(LinkError):
        link.set_attitude_target(0, (1.0, 0.0, 0.0), 0.5)  # type: ignore[arg-type]
    with pytest.raises(LinkError):
        link.telemetry(5)
    assert not link.streaming(0)


# ------------------------------------------------------------------------------ signing
@pytest.mark.parametrize(("link_key", "accepted"), [(bytes(range(32)), True), (None, False),
                                                   (bytes(32), False)])
def test_signed_server_answers_only_a_link_with_its_key(link_key: bytes | None, accepted: bool) -> None:
    key = bytes(range(32))
    base = free_port_block(2)
    # 3 tries × 0.25 s: a server thread's ACK is not missed on a loaded machine
    link = MavlinkLink(1, ports=(base,), command_timeout_s=0.25, command_retries=3, signing_key=link_key)
    try:
        srv = SimServer(ServerConfig(world=WorldConfig(n_vehicles=1), port=base, local_port=base + 1,
                                     signing_key=key, gcs=False))  # API link only
    except BaseException:
        link.close()
        raise
    stop = threading.Event()
    th = threading.Thread(target=srv.run, kwargs={"stop": stop.is_set, "max_wall_s": 10.0}, daemon=True)
    th.start()
    try:
        end = time.monotonic() + 3.0
        while not link.heard(0) and time.monotonic() < end:
            link.advance(0.05)
        # without a key a link reads signed telemetry (MAVLink 2: signatures are checked only by who
        # signs); with a wrong key it refuses it, so it is told the vehicle's address to try a command
        assert link.heard(0) is (link_key is None or accepted)
        if not link.heard(0):
            link._peers[0].addr = ("127.0.0.1", base + 1)
        ack = link.arm(0)
        assert ack.accepted is accepted and ack.timed_out is not accepted
        assert srv.world.vehicle(0).armed is accepted
        assert (srv.endpoints[0].stats.rejected_signature > 0) is not accepted
    finally:
        stop.set()
        th.join(5.0)
        srv.close()
        link.close()


def test_default_ports_follow_px4_and_refuse_more_than_ten_vehicles() -> None:
    assert [px4_api_port(i) for i in (0, 8, 9, 10, 12)] == [14540, 14548, 14549, 14549, 14549]
    with pytest.raises(LinkError, match=r"11 vehicles on PX4's default API ports: .* all send to 14549.*"
                                        r"pass ports= explicitly .*ports=tuple\(range\(14540, 14551\)\)"):
        MavlinkLink(11)
    base = free_port_block(12)
    with MavlinkLink(10, base_port=base) as link:  # ten: PX4's and dngvf sim's ports agree
        assert link.ports == tuple(range(base, base + 10))
    with MavlinkLink(12, ports=tuple(range(base, base + 12))) as link:  # explicit: any n
        assert link.ports == tuple(range(base, base + 12))
        assert link.describe() == f"udp://127.0.0.1:{base}-{base + 11}"


@pytest.mark.parametrize("bad", [{"stream_hz": True}, {"time_scale": True}, {"command_timeout_s": True},
                                 {"stale_after_s": True}, {"time_scale": 0.0}, {"time_scale": math.nan},
                                 {"command_timeout_s": "1"}])
def test_mavlink_link_refuses_bools_and_non_positive_settings(bad: dict[str, object]) -> None:
    # True is no rate: every setting > 0 goes through the one check (autopilot.validation)
    with pytest.raises(LinkError, match=r"must be .*> 0, got "):
        MavlinkLink(1, ports=(free_port_block(1),), **bad)  # type: ignore[arg-type]


def test_mavlink_link_refuses_a_bool_takeoff_altitude_and_time_step(fake: Any) -> None:
    link = fake[0]
    with pytest.raises(LinkError, match=r"takeoff altitude must be finite and > 0, got True"):
        link.takeoff(0, True)
    with pytest.raises(LinkError, match=r"dt must be a finite number >= 0, got True"):
        link.advance(True)


def test_parameters_are_read_by_name_and_an_unknown_one_ends_the_wait(served: Any) -> None:
    """PARAM_REQUEST_READ to both vehicles at once: each answers its own value (REAL32), and a name it
    lacks is answered with PARAM_ERROR, so the read does not wait out its 3 × 0.5 s retries for it."""
    s = served((Placement(), Placement(east_m=20.0)), command_timeout_s=0.5, command_retries=3)
    s.start()
    s.wait_heard()
    t0 = time.monotonic()
    got = s.link.read_params_of((0, 1), ("FW_AIRSPD_TRIM", "FW_R_LIM", "FW_NO_SUCH"))
    took = time.monotonic() - t0
    trim = s.world.vehicle(0).params.tecs.airspeed.fw_airspd_trim
    lim = s.world.vehicle(0).params.lateral.fw_r_lim
    assert got == {0: {"FW_AIRSPD_TRIM": trim, "FW_R_LIM": lim}, 1: {"FW_AIRSPD_TRIM": trim, "FW_R_LIM": lim}}
    assert took < 0.5  # answered in one round (a server thread answers in milliseconds)
