"""A :class:`~missions.link.base.Link` to a :class:`sim.world.World` in lockstep: ``advance(dt)`` steps it.

The only module of the missions' flight path that touches :mod:`sim`, and only when a link is built
(``sim`` is imported for type checking alone), so ``import missions.link`` does not load JSBSim.

With ``faults`` (:class:`~missions.link.faults.LinkFaults`) the link is as faulty as the MAVLink one
through its shim: telemetry goes out as one packet per vehicle every 1 / :data:`TELEMETRY_HZ` s (the
state then, with its sensor noise) through the vehicle's downlink channel, and the client hears the
last one to arrive; every setpoint sent and every command goes through the uplink channel and acts
when it arrives; a command waits :data:`COMMAND_TIMEOUT_S` for its ACK (which comes back through the
downlink channel), :data:`COMMAND_TRIES` times, as :class:`~missions.link.mavlink.MavlinkLink`
waits. The world's faults happen at their instants whatever the client is doing: a gust sets the
world's steady wind (:meth:`sim.world.World.set_wind_ned`) and a dropout stops the vehicle's motors
(PX4's forced disarm: it glides down unpowered). Parameter reads are answered as without faults.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from autopilot.modes import Mode
from autopilot.params import px4_values
from missions.link.base import Link, LinkAck, LinkError, Quat, Telemetry
from missions.link.faults import (
    COMMAND_TIMEOUT_S,
    COMMAND_TRIES,
    TELEMETRY_HZ,
    LinkFaults,
    WorldChange,
    with_noise,
)

if TYPE_CHECKING:
    from sim.vehicle import CommandAck
    from sim.world import World

__all__ = ["InProcessLink"]


class InProcessLink(Link):
    """A :class:`World` in lockstep. ``cut(i)`` simulates a lost radio (telemetry and uplink stop)."""

    def __init__(self, world: World, *, stream_hz: float = 20.0, stale_after_s: float = 1.0,
                 faults: LinkFaults | None = None) -> None:
        from sim.world import World  # lazily: importing the link must not load JSBSim

        if not isinstance(world, World):
            raise LinkError(f"world must be a sim.world.World, got {type(world).__name__}")
        super().__init__(len(world), stream_hz=stream_hz, stale_after_s=stale_after_s)
        if faults is not None and (not isinstance(faults, LinkFaults) or faults.n != self.n):
            raise LinkError(f"faults must be LinkFaults for {self.n} vehicles, got {faults!r}")
        self.world = world
        self.faults = faults
        self._tel: list[Telemetry | None] = [None] * self.n
        self._cut: set[int] = set()
        # faulty link: telemetry and uplink as packets (what is in flight: time, order, vehicle,
        # kind, payload), the next telemetry packet's number, command answers by attempt
        self._packets = faults is not None and faults.plan.on_link
        self._flight: list[tuple[float, int, int, str, Any]] = []
        self._order = itertools.count()
        self._sample_k = math.ceil(world.time_s * TELEMETRY_HZ - 1e-9)
        self._awaiting: set[int] = set()  # the tries of the command whose answer is awaited ...
        self._answer: LinkAck | None = None  # ... and the answer, once one has come back
        self._changes: list[WorldChange] = ([] if faults is None else
                                            faults.world_changes(world.wind_ned_m_s))
        if self._packets:
            self._due(world.time_s)
        else:
            self._refresh()

    @property
    def time_s(self) -> float:
        return self.world.time_s

    def describe(self) -> str:
        return "the in-process world"

    def cut(self, i: int, cut: bool = True) -> None:
        """Cut (or restore) vehicle ``i``'s link: no telemetry, no commands, no setpoints."""
        (self._cut.add if cut else self._cut.discard)(self._check(i))

    def _state_telemetry(self, i: int) -> Telemetry:
        w = self.world
        s = w.state(i)
        return Telemetry(s.time_s, s.position_ned_m, s.velocity_ned_m_s, s.euler_rad,
                         s.airspeed_m_s, s.lat_deg, s.lon_deg, s.alt_msl_m, s.vtol_state,
                         s.landed_state, s.mode, s.armed,
                         wind_ned_m_s=w.vehicle(i).wind_estimate_ned)  # None without one

    def _refresh(self) -> None:
        for i in range(self.n):
            if i not in self._cut:
                self._tel[i] = self._state_telemetry(i)

    def _step(self, dt: float) -> None:
        self._run(self.world.time_s + dt)
        if not self._packets:
            self._refresh()

    def _run(self, end: float, done: Callable[[], bool] | None = None) -> None:
        """Step the world to link time ``end`` (or until ``done()``), stopping at every setpoint due
        and, with faults, at every packet arrival, telemetry packet and world change."""
        w = self.world
        while True:
            self._due(w.time_s)
            if (done is not None and done()) or w.time_s >= end - 1e-9:
                return
            nxt = min([end, self._next_fault_s(),
                       *(t for t, sp in zip(self._sp_next, self._sp, strict=True) if sp is not None)])
            w.run_until(max(nxt, w.time_s + w.dt * 0.5))
            self._stream(w.time_s)

    # --------------------------------------------------------------- faults
    def _next_fault_s(self) -> float:
        f = self.faults
        if f is None:
            return math.inf
        t = math.inf
        if self._packets:
            t = min(self._sample_k / TELEMETRY_HZ, self._flight[0][0] if self._flight else math.inf)
        if self._changes and f.formation_start_s is not None:
            t = min(t, f.formation_start_s + self._changes[0].time_s)
        return t

    def _due(self, now: float) -> None:
        """What is due by link time ``now``: the world's changes, telemetry packets sent, packets
        arrived (in time order; a packet sent on arrival with no delay arrives in the same pass)."""
        f = self.faults
        if f is None:
            return
        w = self.world
        while self._changes and f.formation_start_s is not None \
                and f.formation_start_s + self._changes[0].time_s <= now + 1e-9:
            ch = self._changes.pop(0)
            if ch.wind_ned_m_s is not None:
                w.set_wind_ned(ch.wind_ned_m_s)
            if ch.stop_vehicle is not None:
                w.disarm(ch.stop_vehicle, force=True)  # motors stopped: PX4's kill, unpowered from here
        if not self._packets:
            return
        while self._sample_k / TELEMETRY_HZ <= now + 1e-9:
            self._sample_k += 1
            for i in range(self.n):
                if i not in self._cut:
                    self._send(i, f.downlink(i).offer(now), "telemetry", self._snapshot(i))
        while self._flight and self._flight[0][0] <= now + 1e-9:
            _, _, i, kind, payload = heapq.heappop(self._flight)
            self._arrive(i, kind, payload, now)

    def _snapshot(self, i: int) -> Telemetry:
        tel = self._state_telemetry(i)
        noise = self.faults.noise(i) if self.faults is not None else None
        return tel if noise is None else with_noise(tel, noise, self.world.ltp)

    def _send(self, i: int, arrivals: list[float], kind: str, payload: object) -> None:
        for t in arrivals:
            heapq.heappush(self._flight, (t, next(self._order), i, kind, payload))

    def _arrive(self, i: int, kind: str, payload: Any, now: float) -> None:
        if i in self._cut:
            return
        if kind == "telemetry":
            self._tel[i] = payload  # the last to arrive, as over MAVLink (reordered: an older one)
        elif kind == "setpoint":
            self._set_attitude(i, *payload)
        elif kind == "command":  # the vehicle acts on every copy; its answer goes back down
            attempt, name, command, args = payload
            ack = command(i, *args)
            if self.faults is not None:
                self._send(i, self.faults.downlink(i).offer(now), "answer",
                           (attempt, LinkAck(name, ack.result, ack.reason)))
        elif kind == "answer":
            attempt, ack = payload
            # any try's answer answers the command, as a COMMAND_ACK does (it names the command, not
            # the try); one for a command no longer awaited, or a second one, is dropped
            if attempt in self._awaiting and self._answer is None:
                self._answer = ack

    def telemetry(self, i: int) -> Telemetry | None:
        return self._tel[self._check(i)]

    def _read_params(self, i: int, names: tuple[str, ...]) -> dict[str, float]:
        if i in self._cut:
            return {}
        return px4_values(self.world.vehicle(i).params, names)  # the firmware's own set, as PX4 answers

    def _acked(self, name: str, command: Callable[..., CommandAck], i: int, *args: object) -> LinkAck:
        """The world's answer to ``command(i, *args)`` as a :class:`LinkAck`; none while the link is cut."""
        if i in self._cut:
            return LinkAck(name, None, "link cut")
        if not self._packets:
            ack = command(i, *args)
            return LinkAck(name, ack.result, ack.reason)
        if self.faults is None:
            raise LinkError("a packet-level link needs its faults")
        self._awaiting, self._answer = set(), None
        try:
            for k in range(COMMAND_TRIES):  # as MavlinkLink.command: a try, an ACK awaited, again
                attempt = next(self._order)
                self._awaiting.add(attempt)
                now = self.world.time_s
                self._send(i, self.faults.uplink(i).offer(now), "command", (attempt, name, command, args))
                self._run(now + COMMAND_TIMEOUT_S * 2**k, done=self._answered)  # backing off
                if self._answer is not None:
                    return self._answer
        finally:
            self._awaiting, self._answer = set(), None
        return LinkAck(name, None, f"no answer after {COMMAND_TRIES} tries")

    def _answered(self) -> bool:
        return self._answer is not None

    def _arm(self, i: int) -> LinkAck:
        return self._acked("arm", self.world.arm, i)

    def _disarm(self, i: int, force: bool) -> LinkAck:
        return self._acked("disarm", self.world.disarm, i, force)

    def _takeoff(self, i: int, altitude_m: float) -> LinkAck:
        return self._acked("takeoff", self.world.takeoff, i, altitude_m)

    def _transition(self, i: int, to_fw: bool) -> LinkAck:
        return self._acked("transition", self.world.transition, i, bool(to_fw))

    def _set_mode(self, i: int, mode: Mode) -> LinkAck:
        return self._acked(f"set_mode({getattr(mode, 'name', mode)})", self.world.set_mode, i, mode)

    def _send_attitude(self, i: int, q: Quat, thrust: float) -> None:
        if i in self._cut:
            return
        if self._packets:
            assert self.faults is not None
            now = self.world.time_s
            self._send(i, self.faults.uplink(i).offer(now), "setpoint", (q, thrust))
            self._due(now)  # with no delay it acts at once
            return
        self._set_attitude(i, q, thrust)

    def _set_attitude(self, i: int, q: Quat, thrust: float) -> None:
        try:
            self.world.set_attitude_target(i, q, thrust)
        except ValueError:
            pass  # refused by the firmware (as PX4 drops a bad setpoint): the last good one stands
