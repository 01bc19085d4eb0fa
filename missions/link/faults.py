"""The faults of a flight as the links apply them (issue 15): one seeded model for both links.

A :class:`~missions.config.faults.FaultPlan` becomes, for a team of ``n`` vehicles, a
:class:`LinkFaults`: two :class:`Channel` per vehicle (uplink: client → vehicle; downlink: vehicle →
client), each with its own generator spawned from the one injected, so a channel's decisions depend
on nothing but its own packets (the same seed gives the same faults to the same packets, however
the other channels are used). A packet offered to a channel at link time ``t`` is

1. **cut** when the vehicle's link is down at ``t`` — an ``outage`` window, or from a ``dropout`` on
   (both in formation time: the runner tells :meth:`LinkFaults.start_formation`);
2. else **lost** when the channel's Gilbert–Elliott chain (:class:`GilbertElliott`) is in its bad
   state — losses at the rate ``loss`` in runs of mean length ``loss_burst``;
3. else delivered after ``latency_ms + U[0, jitter_ms)`` (so packets reorder when the jitter exceeds
   their spacing), and with probability ``duplicate`` a second copy after its own delay; a copy
   arriving while the link is down is cut.

``sensor_noise`` is drawn per position packet from each vehicle's third generator
(:meth:`LinkFaults.noise`, :func:`with_noise`). Where the channels sit: in-process, at the telemetry
and command level of :class:`~missions.link.inprocess.InProcessLink` (telemetry as packets at
:data:`TELEMETRY_HZ`); over MAVLink, a :class:`FaultySocket` between
:class:`~missions.link.mavlink.MavlinkLink` and each vehicle's UDP socket (a packet is a datagram).
Scheduled faults are told to the run's log as :class:`FaultEvent` through :class:`FaultWatch`, a
link observer.
"""

from __future__ import annotations

import heapq
import itertools
import math
import socket
from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import Enum
from typing import Any

import numpy as np

from autopilot import LocalTangentPlane
from missions.config.faults import FaultPlan
from missions.link.base import LinkError, LinkObserver, Telemetry, Vec3

__all__ = [
    "COMMAND_TIMEOUT_S",
    "COMMAND_TRIES",
    "FAULT_SEED_KEY",
    "TELEMETRY_HZ",
    "Channel",
    "ChannelStats",
    "FaultEvent",
    "FaultKind",
    "FaultWatch",
    "FaultySocket",
    "GilbertElliott",
    "LinkFaults",
    "WorldChange",
    "fault_rng",
    "with_noise",
]

# in-process telemetry packets per second and vehicle: the GLOBAL_POSITION_INT rate the MAVLink link
# asks every vehicle for (missions.link.mavlink.CLIENT_STREAM_RATES)
TELEMETRY_HZ = 20.0
# an in-process command over a faulty link is answered as MavlinkLink answers one: the first try waits
# this long (link time) for an ACK, each next one twice the last, this many tries (MavlinkLink's
# command_timeout_s, command_retries); an ACK to any try answers the command
COMMAND_TIMEOUT_S = 0.5
COMMAND_TRIES = 3
# the fault generator's spawn key under the mission seed: the world's turbulence draws from
# default_rng(seed), the faults from an independent stream of the same seed
FAULT_SEED_KEY = 15


def fault_rng(seed: int) -> np.random.Generator:
    """The generator of a run's faults for mission seed ``seed`` (independent of the world's)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(FAULT_SEED_KEY,)))


class FaultKind(Enum):
    """What a :class:`FaultEvent` reports."""

    LINK = "link"  # the packet faults (loss, latency, jitter, duplicate) are on, from the start
    SENSOR_NOISE = "sensor_noise"
    TURBULENCE = "turbulence"
    OUTAGE = "outage"  # a link goes down ...
    OUTAGE_END = "outage_end"  # ... and comes back
    DROPOUT = "dropout"
    GUST = "gust"
    GUST_END = "gust_end"


@dataclass(frozen=True)
class FaultEvent:
    """One injected fault: when (link time; formation time once the formation phase has begun), what,
    to whom (None: every vehicle) and how."""

    time_s: float
    formation_time_s: float | None
    kind: FaultKind
    vehicle: int | None
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return {"time_s": self.time_s, "formation_time_s": self.formation_time_s, "kind": self.kind.value,
                "vehicle": self.vehicle, "detail": self.detail}

    def line(self) -> str:
        """The events.log line (stamped as the client's lines are)."""
        who = "every vehicle" if self.vehicle is None else f"vehicle {self.vehicle}"
        when = "" if self.formation_time_s is None else f" (formation time {self.formation_time_s:.2f} s)"
        return f"[{self.time_s:8.2f}] fault: {self.kind.value}, {who}{when}: {self.detail}"


class GilbertElliott:
    """The two-state loss channel: in the good state a packet passes, in the bad state it is lost.
    Per packet the state moves good → bad with probability p and bad → good with r = 1 / ``mean_burst``
    (so a run of losses lasts ``mean_burst`` packets on average, geometrically distributed), and
    p = loss · r / (1 − loss) puts the chain's stationary share of bad packets at ``loss``; the first
    state is drawn from that share. ``mean_burst`` = 1 / (1 − loss) is independent losses (p + r = 1).
    """

    def __init__(self, loss: float, mean_burst: float, rng: np.random.Generator) -> None:
        if not 0.0 <= loss < 1.0:
            raise LinkError(f"loss must be within [0, 1), got {loss!r}")
        r = 1.0 / mean_burst if mean_burst > 0 else math.inf
        p = loss * r / (1.0 - loss)
        if not (mean_burst >= 1.0 and p <= 1.0 + 1e-12):
            raise LinkError(f"a loss of {loss:g} needs a mean burst >= max(1, loss / (1 − loss)), got "
                            f"{mean_burst!r}")
        self.p, self.r = min(1.0, p), r
        self._rng = rng
        self.bad = loss > 0 and bool(rng.random() < loss)

    def lost(self) -> bool:
        """The next packet's fate (True: lost); the chain then moves on."""
        lost = self.bad
        u = self._rng.random()
        self.bad = u >= self.r if self.bad else u < self.p
        return lost


@dataclass
class ChannelStats:
    """What one channel did: packets offered, cut (link down), lost (the loss chain), duplicated,
    copies delivered."""

    sent: int = 0
    cut: int = 0
    lost: int = 0
    duplicated: int = 0
    delivered: int = 0

    def to_dict(self) -> dict[str, int]:
        return {"sent": self.sent, "cut": self.cut, "lost": self.lost, "duplicated": self.duplicated,
                "delivered": self.delivered}


class Channel:
    """One direction of one vehicle's link (see the module docstring); ``down(t)``: whether the link is
    down at link time ``t``."""

    def __init__(self, plan: FaultPlan, rng: np.random.Generator, down: Callable[[float], bool]) -> None:
        self._rng = rng
        self._down = down
        self._ge = GilbertElliott(plan.loss, plan.mean_burst, rng) if plan.loss > 0 else None
        self._latency = plan.latency_ms / 1000.0
        self._jitter = plan.jitter_ms / 1000.0
        self._dup = plan.duplicate
        self.stats = ChannelStats()

    def _delay(self) -> float:
        return self._latency + (self._jitter * float(self._rng.random()) if self._jitter > 0 else 0.0)

    def offer(self, t: float) -> list[float]:
        """A packet sent at link time ``t``: the link times its copies arrive (none: cut or lost)."""
        st = self.stats
        st.sent += 1
        if self._down(t):
            st.cut += 1
            return []
        if self._ge is not None and self._ge.lost():
            st.lost += 1
            return []
        arrivals = [t + self._delay()]
        if self._dup > 0 and self._rng.random() < self._dup:
            st.duplicated += 1
            arrivals.append(t + self._delay())
        kept = sorted(a for a in arrivals if not self._down(a))
        if not kept:  # every copy arrived while the link was down
            st.cut += 1
        st.delivered += len(kept)
        return kept


@dataclass(frozen=True)
class WorldChange:
    """A change of the simulated world at formation time ``time_s`` (in-process only): the steady wind
    becomes ``wind_ned_m_s`` (a gust begins or ends), or ``vehicle``'s motors stop (a dropout)."""

    time_s: float
    wind_ned_m_s: Vec3 | None = None
    stop_vehicle: int | None = None


def with_noise(tel: Telemetry, noise: tuple[Vec3, Vec3], origin: LocalTangentPlane) -> Telemetry:
    """``tel`` with position and velocity offset by ``noise`` (NED m, m/s); latitude, longitude and
    altitude follow the noisy position through the mission frame's ``origin``, so the telemetry stays
    one navigation solution."""
    (dn, de, dd), (vn, ve, vd) = noise
    n, e, d = tel.position_ned_m
    pos = (n + dn, e + de, d + dd)
    lat, lon, alt = origin.to_geodetic(*pos)
    v = tel.velocity_ned_m_s
    return replace(tel, position_ned_m=pos, velocity_ned_m_s=(v[0] + vn, v[1] + ve, v[2] + vd),
                   lat_deg=float(lat), lon_deg=float(lon), alt_msl_m=float(alt))


class LinkFaults:
    """A :class:`FaultPlan` at work on a team of ``n`` vehicles (see the module docstring): the
    channels (:meth:`uplink`, :meth:`downlink`), whether a vehicle's link is down (:meth:`link_down`),
    sensor noise (:meth:`noise`), the world's changes (:meth:`world_changes`) and the events to log
    (:meth:`poll`). ``rng`` is the one generator every draw comes from (:func:`fault_rng`)."""

    def __init__(self, plan: FaultPlan, n: int, rng: np.random.Generator) -> None:
        if not isinstance(plan, FaultPlan):
            raise LinkError(f"plan must be a FaultPlan, got {type(plan).__name__}")
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise LinkError(f"faults need n >= 1 vehicles, got {n!r}")
        if not isinstance(rng, np.random.Generator):
            raise LinkError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        for _, v in plan.vehicles():
            if v >= n:
                raise LinkError(f"the faults name vehicle {v}, the team has {n}")
        self.plan, self.n = plan, n
        gens = rng.spawn(3 * n)
        self._up = [Channel(plan, gens[3 * i], self._down_fn(i)) for i in range(n)]
        self._down = [Channel(plan, gens[3 * i + 1], self._down_fn(i)) for i in range(n)]
        self._noise_rng = [gens[3 * i + 2] for i in range(n)]
        self.formation_start_s: float | None = None
        self.events: list[FaultEvent] = []
        self._schedule = self._scheduled()  # (formation time, kind, vehicle, detail), in time order
        self._next = 0
        self._started = False

    # ------------------------------------------------------------------ time
    def start_formation(self, time_s: float) -> None:
        """The formation phase began at link time ``time_s`` (the first call counts)."""
        if self.formation_start_s is None:
            self.formation_start_s = float(time_s)

    def formation_time(self, time_s: float) -> float | None:
        """Seconds of formation flight at link time ``time_s`` (None before the formation phase)."""
        return None if self.formation_start_s is None else time_s - self.formation_start_s

    def link_down(self, i: int, time_s: float) -> bool:
        """Whether vehicle ``i``'s link is down at link time ``time_s`` (an outage, or after its dropout)."""
        ft = self.formation_time(time_s)
        if ft is None:
            return False
        return (any(o.covers(i, ft) for o in self.plan.outages)
                or any(d.vehicle == i and ft >= d.time_s for d in self.plan.dropouts))

    def _down_fn(self, i: int) -> Callable[[float], bool]:
        if not (self.plan.outages or self.plan.dropouts):
            return lambda t: False
        return lambda t: self.link_down(i, t)

    # ------------------------------------------------------------------ channels and noise
    def uplink(self, i: int) -> Channel:
        """Vehicle ``i``'s client → vehicle channel."""
        return self._up[i]

    def downlink(self, i: int) -> Channel:
        """Vehicle ``i``'s vehicle → client channel."""
        return self._down[i]

    def noise(self, i: int) -> tuple[Vec3, Vec3] | None:
        """One position packet's noise for vehicle ``i`` (NED m, NED m/s), None without sensor_noise."""
        sn = self.plan.sensor_noise
        if sn is None:
            return None
        z = self._noise_rng[i].standard_normal(6)
        p, v = sn.position_m * z[:3], sn.velocity_m_s * z[3:]
        return (float(p[0]), float(p[1]), float(p[2])), (float(v[0]), float(v[1]), float(v[2]))

    def stats(self) -> list[dict[str, dict[str, int]]]:
        """Per vehicle, what each direction's channel did (summary.json ``fault_packets``)."""
        return [{"up": self._up[i].stats.to_dict(), "down": self._down[i].stats.to_dict()}
                for i in range(self.n)]

    # ------------------------------------------------------------------ the world (in-process)
    def world_changes(self, base_wind_ned_m_s: Vec3) -> list[WorldChange]:
        """The world's changes in formation-time order: the steady wind at each gust's start and end
        (``base_wind_ned_m_s`` plus every gust then on: gusts add up), each dropout's motor stop."""
        gusts = self.plan.gusts
        out: list[WorldChange] = []
        for t in sorted({g.time_s for g in gusts} | {g.end_s for g in gusts}):
            w = np.asarray(base_wind_ned_m_s, dtype=float)
            for g in gusts:
                if g.time_s <= t < g.end_s:
                    w = w + np.asarray(g.wind_ned_m_s)
            out.append(WorldChange(t, wind_ned_m_s=(float(w[0]), float(w[1]), float(w[2]))))
        out += [WorldChange(d.time_s, stop_vehicle=d.vehicle) for d in self.plan.dropouts]
        return sorted(out, key=lambda c: c.time_s)

    # ------------------------------------------------------------------ events
    def _scheduled(self) -> list[tuple[float, FaultKind, int | None, str]]:
        p = self.plan
        out: list[tuple[float, FaultKind, int | None, str]] = []
        for o in p.outages:
            out.append((o.start_s, FaultKind.OUTAGE, o.vehicle,
                        f"link down until formation time {o.end_s:g} s"))
            out.append((o.end_s, FaultKind.OUTAGE_END, o.vehicle, f"link back (down since {o.start_s:g} s)"))
        for d in p.dropouts:
            out.append((d.time_s, FaultKind.DROPOUT, d.vehicle,
                        "lost for good: link gone (in-process: its motors stopped)"))
        for g in p.gusts:
            n, e, dd = g.wind_ned_m_s
            out.append((g.time_s, FaultKind.GUST, None, f"wind steps by {n:g} N, {e:g} E, {dd:g} D m/s "
                        f"for {g.duration_s:g} s"))
            out.append((g.end_s, FaultKind.GUST_END, None, f"the {n:g},{e:g},{dd:g} m/s gust ends"))
        return sorted(out, key=lambda x: x[0])

    def _at_start(self) -> list[tuple[FaultKind, str]]:
        p = self.plan
        out: list[tuple[FaultKind, str]] = []
        link = []
        if p.loss > 0:
            link.append(f"loss {p.loss:g} per packet (mean burst {p.mean_burst:.4g} packets"
                        f"{', independent' if p.loss_burst is None else ', Gilbert–Elliott'})")
        if p.latency_ms > 0 or p.jitter_ms > 0:
            link.append(f"one-way delay {p.latency_ms:g} ms"
                        + (f" + U[0, {p.jitter_ms:g}) ms" if p.jitter_ms > 0 else ""))
        if p.duplicate > 0:
            link.append(f"duplicate {p.duplicate:g}")
        if link:
            out.append((FaultKind.LINK, ", ".join(link) + ", both directions"))
        if p.sensor_noise is not None:
            sn = p.sensor_noise
            out.append((FaultKind.SENSOR_NOISE, f"Gaussian σ {sn.position_m:g} m on each position axis, "
                        f"{sn.velocity_m_s:g} m/s on each velocity axis"))
        if p.turbulence is not None:
            t = p.turbulence
            out.append((FaultKind.TURBULENCE, f"{t.value}: MIL-F-8785C, W20 {t.w20_kt:g} kt, severity "
                        f"index {t.severity}"))
        return out

    def next_event_s(self) -> float:
        """Link time of the next scheduled event not yet told (inf: none, or formation not begun)."""
        if self.formation_start_s is None or self._next >= len(self._schedule):
            return math.inf
        return self.formation_start_s + self._schedule[self._next][0]

    def poll(self, time_s: float) -> list[FaultEvent]:
        """The events due by link time ``time_s`` not yet told (the faults on from the start, at the
        first call), each stamped with its own time; also kept in :attr:`events`."""
        new: list[FaultEvent] = []
        if not self._started:
            self._started = True
            new += [FaultEvent(time_s, self.formation_time(time_s), k, None, d) for k, d in self._at_start()]
        while self._next < len(self._schedule) and self.next_event_s() <= time_s + 1e-9:
            ft, kind, v, detail = self._schedule[self._next]
            self._next += 1
            assert self.formation_start_s is not None
            new.append(FaultEvent(self.formation_start_s + ft, ft, kind, v, detail))
        self.events += new
        return new


class FaultWatch(LinkObserver):
    """Tells a run of its faults: marks the formation start on the first advance stop at which
    ``in_formation()`` holds, asks the link to stop at each scheduled fault instant, and passes every
    :class:`FaultEvent` to ``report`` when its time comes."""

    def __init__(self, faults: LinkFaults, in_formation: Callable[[], bool],
                 report: Callable[[FaultEvent], None]) -> None:
        self.faults = faults
        self._in_formation = in_formation
        self._report = report

    def next_instant_s(self) -> float:
        return self.faults.next_event_s()

    def on_advance(self, time_s: float) -> None:
        if self.faults.formation_start_s is None and self._in_formation():
            self.faults.start_formation(time_s)
        for ev in self.faults.poll(time_s):
            self._report(ev)


_Addr = Any  # a socket address as the socket module gives it


class FaultySocket:
    """Vehicle ``i``'s UDP socket seen through its two channels (the MAVLink shim): a datagram
    received passes the downlink channel, one sent the uplink channel; delayed ones are held here
    until their link time (``clock``) comes. The link reads it as a socket (``recvfrom`` raises
    ``BlockingIOError`` when nothing is due) and wakes for :meth:`due_s`; :meth:`ready` says a held
    datagram is due although the kernel's socket may be empty."""

    def __init__(self, sock: socket.socket, i: int, faults: LinkFaults, clock: Callable[[], float]) -> None:
        self._sock, self._i, self._faults, self._clock = sock, i, faults, clock
        self._in: list[tuple[float, int, bytes, _Addr]] = []
        self._out: list[tuple[float, int, bytes, _Addr]] = []
        self._seq = itertools.count()
        self.send_errors = 0

    # what the link uses of a socket
    def fileno(self) -> int:
        return self._sock.fileno()

    def setblocking(self, flag: bool) -> None:
        self._sock.setblocking(flag)

    def bind(self, address: _Addr) -> None:
        self._sock.bind(address)

    def close(self) -> None:
        self._sock.close()

    def sendto(self, data: bytes, address: _Addr) -> int:
        now = self._clock()
        for t in self._faults.uplink(self._i).offer(now):
            heapq.heappush(self._out, (t, next(self._seq), bytes(data), address))
        self.flush(now)
        return len(data)

    def recvfrom(self, bufsize: int) -> tuple[bytes, _Addr]:
        now = self._clock()
        self._drain(now, bufsize)
        self.flush(now)
        if self._in and self._in[0][0] <= now:
            _, _, data, addr = heapq.heappop(self._in)
            return data, addr
        raise BlockingIOError("no datagram due")

    # the shim's own
    def _drain(self, now: float, bufsize: int) -> None:
        down = self._faults.downlink(self._i)
        for _ in range(1024):
            try:
                data, addr = self._sock.recvfrom(bufsize)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                continue  # as the link reads: an ICMP error never stops it
            for t in down.offer(now):
                heapq.heappush(self._in, (t, next(self._seq), data, addr))

    def flush(self, now: float | None = None) -> None:
        """Send the held datagrams whose time has come."""
        now = self._clock() if now is None else now
        while self._out and self._out[0][0] <= now:
            _, _, data, addr = heapq.heappop(self._out)
            try:
                self._sock.sendto(data, addr)
            except OSError:
                self.send_errors += 1

    def ready(self, now: float) -> bool:
        """A held received datagram is due at ``now``."""
        return bool(self._in) and self._in[0][0] <= now

    def due_s(self) -> float:
        """Link time the next held datagram (either way) is due; inf when none is held."""
        return min(self._in[0][0] if self._in else math.inf, self._out[0][0] if self._out else math.inf)
