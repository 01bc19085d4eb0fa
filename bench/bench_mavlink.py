"""MAVLink at speed: 8 vehicles served by ``sim.server.SimServer`` (a child process) and flown in
OFFBOARD by a :class:`missions.link.MavlinkLink` client (this process), one trial per speed factor.

Per trial the vehicles start airborne in fixed-wing loiter, 200 m apart (each its own home); the client
streams SET_ATTITUDE_TARGET (a new setpoint at the 5 Hz guidance rate, re-sent at the link's 20 Hz),
raises the ATTITUDE_TARGET echo to 50 Hz (SET_MESSAGE_INTERVAL) and switches every vehicle to OFFBOARD.
Then, for a window of wall time W (simulated T = W × speed), it measures:

* stream rates at the client, per vehicle and message type: count / T against the configured rate;
  a stream keeps its rate when |count − rate·T| ≤ 1 + 5 % of rate·T;
* setpoint lateness at the server: the simulated time stamp of the first ATTITUDE_TARGET echoing a new
  setpoint minus the server's simulated time when it was sent (the server's clock is estimated from the
  telemetry time stamps: sim ≈ a + speed·wall, a the tightest bound over the ATTITUDEs of the last
  0.5 simulated seconds, so a lagging server is followed; the echo interval, 20 ms, is included).
  It must stay within one guidance period (0.2 s); every setpoint must be echoed;
* setpoint-to-actuation latency: send → echo received (wall ms), and send → the vehicle's ATTITUDE
  roll crossing the middle of a ±15° roll reversal (simulated ms: link plus the vehicle's response).

Speeds are tried in increasing order until one does not hold (``--all`` tries them all). Each speed is
tried ``--repeat`` times (default 3): the table shows, per speed, how many tries held and the median
over the tries of every figure, and the speed holds when a strict majority of its tries do (one lucky
try on a machine that preempts the server is not a speed held, nor is one unlucky try a failure).
The server's CPU per 1x of simulated time is printed too: its ceiling on a free core. Every child is
stopped (event, then terminate, then kill) and every socket closed.

    PYTHONPATH=. python bench/bench_mavlink.py [--speeds 1,2,5,8,12,16] [--window 3] [--repeat 3] [--all]
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import statistics
import struct
import time
from collections import deque
from dataclasses import dataclass, field, fields
from multiprocessing.synchronize import Event as EventT
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from autopilot.frames import euler_to_quat
from autopilot.modes import Mode
from missions.link import MavlinkLink
from sim.endpoint import StreamRates
from sim.ports import free_port_block
from sim.server import ServerConfig, SimServer
from sim.world import Placement, WorldConfig

N = 8
GUIDANCE_HZ = 5.0
ECHO_HZ = 50.0  # ATTITUDE_TARGET, raised from its default 10 Hz for the lateness measurement
ROLL_DEG = 15.0
FLIP_TICKS = 5  # roll reverses every 5 guidance ticks (1 s simulated)
PITCH_DEG, THRUST = 3.0, 0.62  # near the quadplane's cruise trim
RATE_TOL = 0.05
OFFSET_WINDOW_S = 0.5  # simulated seconds of ATTITUDE time stamps behind the server-clock estimate

# message type -> StreamRates field
STREAMS = {f.name.upper(): f.name for f in fields(StreamRates)}


def _serve(cfg: ServerConfig, stop: EventT, ready: EventT, out: Any, max_wall_s: float,
           profile: bool) -> None:
    """The child: serve until ``stop`` (or ``max_wall_s``), then report stats (and a profile)."""
    prof = None
    if profile:
        import cProfile

        prof = cProfile.Profile(time.process_time)  # CPU, not waits
    with SimServer(cfg) as srv:
        ready.set()
        cpu0 = time.process_time()
        if prof is not None:
            prof.enable()
        st = srv.run(None, stop=stop.is_set, max_wall_s=max_wall_s)
        if prof is not None:
            prof.disable()
        cpu = time.process_time() - cpu0
        report = {"achieved": st.achieved_speed, "max_lag_s": st.max_lag_s, "sent": st.sent,
                  "datagrams": st.datagrams, "dropped": st.dropped, "cpu_s": cpu, "wall_s": st.wall_time_s,
                  "setpoints": [ep.stats.setpoints for ep in srv.endpoints], "profile": ""}
        if prof is not None:
            import io
            import pstats

            buf = io.StringIO()
            pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(18)
            report["profile"] = buf.getvalue()
        out.put(report)


def _f32(q: tuple[float, ...]) -> tuple[float, ...]:
    return struct.unpack("<4f", struct.pack("<4f", *q))


@dataclass
class _Sent:
    vehicle: int
    wall: float
    flip: int  # sign of the new roll if this tick reverses it, else 0
    server_sim: float  # the server's simulated time when it was sent (estimated)
    echo_sim: float | None = None
    echo_wall: float | None = None
    cross_sim: float | None = None


@dataclass
class _Probe:
    """What the bench records from the client's receive path."""

    speed: float
    n: int
    counting: bool = False
    counts: dict[tuple[int, str], int] = field(default_factory=dict)
    recent: deque[tuple[float, float]] = field(default_factory=deque)  # (wall, sim − speed · wall)
    pending: dict[tuple[int, tuple[float, ...]], _Sent] = field(default_factory=dict)
    flips: dict[int, _Sent] = field(default_factory=dict)

    def server_time(self, wall: float) -> float:
        """The server's simulated time at ``wall``: the tightest bound over the recent ATTITUDEs (a
        message is never received before it was sent), so a lagging server is followed."""
        if not self.recent:
            return math.nan
        return max(off for _, off in self.recent) + self.speed * wall

    def on(self, i: int, m: mavlink.MAVLink_message, wall: float) -> None:
        kind = m.get_type()
        if self.counting:
            key = (i, kind)
            self.counts[key] = self.counts.get(key, 0) + 1
        if kind == "ATTITUDE":
            t = m.time_boot_ms / 1000.0
            rec = self.recent
            rec.append((wall, t - self.speed * wall))
            while rec[0][0] < wall - OFFSET_WINDOW_S / self.speed:
                rec.popleft()
            f = self.flips.get(i)
            if f is not None and f.cross_sim is None and m.roll * f.flip >= 0.0:
                f.cross_sim = t
                del self.flips[i]
        elif kind == "ATTITUDE_TARGET":
            s = self.pending.pop((i, _f32(tuple(m.q))), None)
            if s is not None:
                s.echo_sim, s.echo_wall = m.time_boot_ms / 1000.0, wall


class BenchLink(MavlinkLink):
    """A :class:`MavlinkLink` whose every received message is also shown to a :class:`_Probe`."""

    def __init__(self, n: int, probe: _Probe, **kw: Any) -> None:
        super().__init__(n, **kw)
        self.probe = probe
        self._index = {id(p): i for i, p in enumerate(self._peers)}

    def _handle_message(self, p: Any, m: mavlink.MAVLink_message) -> None:
        self.probe.on(self._index[id(p)], m, time.monotonic())
        super()._handle_message(p, m)


@dataclass
class Trial:
    speed: float
    ok: bool
    reason: str
    sim_window_s: float = 0.0
    worst_rate: tuple[str, int, float, float] = ("", 0, 0.0, 0.0)  # type, vehicle, measured, expected
    worst_err: float = math.inf  # its |count − expected| over the tolerance (> 1: off rate)
    rates_ok: bool = False
    late_max_s: float = math.nan
    late_med_s: float = math.nan
    unechoed: int = 0
    setpoints_sent: int = 0
    echo_wall_ms: tuple[float, float, float] = (math.nan, math.nan, math.nan)  # median, p95, max
    actuation_sim_ms: tuple[float, float] = (math.nan, math.nan)  # median, max
    server: dict[str, Any] = field(default_factory=dict)
    client_cpu: float = math.nan


def _pct(xs: list[float], q: float) -> float:
    if not xs:
        return math.nan
    xs = sorted(xs)
    return xs[min(len(xs) - 1, round(q * (len(xs) - 1)))]


def trial(speed: float, window_s: float, profile: bool = False) -> Trial:
    base = free_port_block(2 * N)
    rates = StreamRates()
    placements = tuple(Placement(east_m=200.0 * i, alt_agl_m=100.0, airspeed_m_s=15.0, pitch_deg=3.4)
                       for i in range(N))
    # the API link alone (no GCS link): the figures stay those of the link the client flies
    cfg = ServerConfig(world=WorldConfig(placements=placements), port=base, local_port=base + N,
                       speed=speed, rates=rates, gcs=False)
    sim_window = max(window_s * speed, 10.0)
    wall_window = sim_window / speed
    probe = _Probe(speed, N)
    ctx = mp.get_context("spawn")
    stop, ready, out = ctx.Event(), ctx.Event(), ctx.Queue()
    link = BenchLink(N, probe, ports=tuple(range(base, base + N)), time_scale=speed, stream_rates={},
                     command_timeout_s=0.5)
    child = ctx.Process(target=_serve, args=(cfg, stop, ready, out, wall_window + 60.0, profile),
                        daemon=True)
    res = Trial(speed, False, "")
    report: dict[str, Any] = {}
    try:
        child.start()
        if not ready.wait(60.0):
            res.reason = "server did not start"
            return res
        end = time.monotonic() + 10.0
        while not all(link.heard(i) for i in range(N)) and time.monotonic() < end:
            link.advance(0.05 * speed)
        if not all(link.heard(i) for i in range(N)):
            res.reason = "not every vehicle heard"
            return res
        k = 0

        def tick(record: bool) -> None:
            nonlocal k
            sign = 1.0 if (k // FLIP_TICKS) % 2 == 0 else -1.0
            flip = int(sign) if k % FLIP_TICKS == 0 and k > 0 else 0
            # yaw is ignored in fixed-wing attitude flight: it makes every tick's setpoint unique
            yaw = 0.001 * (k % 1000)
            q = euler_to_quat(math.radians(sign * ROLL_DEG), math.radians(PITCH_DEG), yaw)
            for i in range(N):
                wall = time.monotonic()
                link.set_attitude_target(i, q, THRUST)
                if record:
                    s = _Sent(i, wall, flip, probe.server_time(wall))
                    probe.pending[(i, _f32(q))] = s
                    sent.append(s)
                    if flip:
                        probe.flips[i] = s
            k += 1

        sent: list[_Sent] = []
        tick(False)
        for i in range(N):
            link.command(i, "echo rate", mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                         (float(mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET), 1e6 / ECHO_HZ))
        t_next = link.time_s
        period = 1.0 / GUIDANCE_HZ

        def run_ticks(until: float, record: bool) -> None:
            nonlocal t_next
            while link.time_s < until:
                t_next += period
                link.advance(max(0.0, min(t_next, until) - link.time_s))
                if link.time_s >= t_next:
                    tick(record)

        run_ticks(link.time_s + 1.0, False)  # the stream is older than OFFBOARD's 0.5 s
        todo = list(range(N))
        for _ in range(10):  # a lagging server may not have seen 0.5 s of stream yet: retry
            todo = [i for i in todo if not link.set_mode(i, Mode.OFFBOARD).accepted]
            if not todo:
                break
            run_ticks(link.time_s + 0.5, False)
        if todo:
            res.reason = f"vehicles {todo} refused OFFBOARD"
            return res
        run_ticks(link.time_s + 1.0, False)
        probe.counting = True
        cpu0, w0 = time.process_time(), time.monotonic()
        run_ticks(link.time_s + sim_window, True)
        w1 = time.monotonic()
        probe.counting = False
        res.client_cpu = (time.process_time() - cpu0) / (w1 - w0)
        link.advance(0.5 * speed)  # late echoes of the last ticks
        stop.set()
        try:
            report = out.get(timeout=30.0)
        except Exception:
            report = {}
        res.server = report
        # ---------------------------------------------------------------- evaluation
        t_sim = (w1 - w0) * speed
        res.sim_window_s = t_sim
        worst = ("", 0, 0.0, 0.0, -math.inf)
        rates_ok = True
        for kind, name in STREAMS.items():
            hz = ECHO_HZ if name == "attitude_target" else getattr(rates, name)
            if hz <= 0:
                continue
            exp = hz * t_sim
            for i in range(N):
                got = probe.counts.get((i, kind), 0)
                err = abs(got - exp) / (1.0 + RATE_TOL * exp)
                if err > 1.0:
                    rates_ok = False
                if err > worst[4]:
                    worst = (kind, i, got / t_sim, hz, err)
        res.worst_rate, res.worst_err = worst[:4], worst[4]
        res.rates_ok = rates_ok
        late = [s.echo_sim - s.server_sim for s in sent if s.echo_sim is not None]
        res.setpoints_sent = len(sent)
        res.unechoed = sum(s.echo_sim is None for s in sent[: len(sent) - 2 * N])  # the last ticks may be cut
        if late:
            res.late_max_s, res.late_med_s = max(late), statistics.median(late)
        echo = [1000.0 * (s.echo_wall - s.wall) for s in sent if s.echo_wall is not None]
        res.echo_wall_ms = (_pct(echo, 0.5), _pct(echo, 0.95), max(echo, default=math.nan))
        act = [1000.0 * (s.cross_sim - s.server_sim) for s in sent if s.flip and s.cross_sim]
        res.actuation_sim_ms = (_pct(act, 0.5), max(act, default=math.nan))
        reasons = []
        if not rates_ok:
            kind, i, rate, hz = res.worst_rate
            reasons.append(f"{kind} of vehicle {i} at {rate:.1f} Hz (want {hz:g})")
        if not late or res.late_max_s > period:
            reasons.append(f"setpoint {res.late_max_s * 1000:.0f} ms late (> {period * 1000:.0f})")
        if res.unechoed:
            reasons.append(f"{res.unechoed} setpoints never echoed")
        res.ok = not reasons
        res.reason = "; ".join(reasons)
        return res
    finally:
        stop.set()
        child.join(10.0)
        if child.is_alive():
            child.terminate()
            child.join(5.0)
        if child.is_alive():
            child.kill()
            child.join(5.0)
        link.close()
        out.close()
        if report.get("profile"):
            print(report["profile"])


def _median(xs: list[float]) -> float:
    """The median of the finite values of ``xs`` (NaN if none)."""
    ok = [x for x in xs if math.isfinite(x)]
    return statistics.median(ok) if ok else math.nan


def _server_cpu(r: Trial) -> tuple[float, float, float]:
    """The server's CPU share of one core, that per 1x of simulated time, and 1 / that: its ceiling
    (speed factor) on a free core."""
    srv = r.server
    cpu = srv["cpu_s"] / srv["wall_s"] if srv.get("wall_s") else math.nan
    per_x = cpu / srv["achieved"] if srv.get("achieved") else math.nan
    return cpu, per_x, (1.0 / per_x if per_x > 0 else math.nan)


@dataclass
class SpeedResult:
    """Every try at one speed: it holds when a strict majority of them does."""

    speed: float
    tries: list[Trial]

    @property
    def held(self) -> int:
        return sum(r.ok for r in self.tries)

    @property
    def ok(self) -> bool:
        return 2 * self.held > len(self.tries)

    def median(self, get: Any) -> float:
        return _median([float(get(r)) for r in self.tries])

    def row(self) -> str:
        ts = self.tries
        m = self.median
        # the worst stream of the median try (by how far its worst stream is off)
        mid = sorted(ts, key=lambda r: r.worst_err)[(len(ts) - 1) // 2]
        kind, i, got, hz = mid.worst_rate
        worst = f"{kind}[{i}] {got:.2f}/{hz:g}"
        late = f"{1000 * m(lambda r: r.late_med_s):.0f}/{1000 * m(lambda r: r.late_max_s):.0f}"
        echo = "/".join(f"{m(lambda r, k=k: r.echo_wall_ms[k]):.1f}" for k in range(3))
        act = "/".join(f"{m(lambda r, k=k: r.actuation_sim_ms[k]):.0f}" for k in range(2))
        cpu = f"{m(lambda r: _server_cpu(r)[0]):.0%}/{m(lambda r: r.client_cpu):.0%}"
        per_x = f"{m(lambda r: _server_cpu(r)[1]):.1%}"
        fails = [f"try {k + 1}: {r.reason}" for k, r in enumerate(ts) if not r.ok]
        return (f"{self.speed:>6g} {f'{self.held}/{len(ts)}':>5} {'yes' if self.ok else 'NO':>4} "
                f"{m(lambda r: r.server.get('achieved', math.nan)):>8.2f} "
                f"{m(lambda r: 1000 * r.server.get('max_lag_s', math.nan)):>7.1f} "
                f"{worst:>34} {late:>16} {echo:>25} {act:>13} {cpu:>11} {per_x:>10}"
                + (f"  ({' | '.join(fails)})" if fails else ""))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", default="1,2,5,8,12,16,20,24",
                        help="speed factors to try, increasing (default 1,2,5,8,12,16,20,24)")
    parser.add_argument("--window", type=float, default=3.0,
                        help="wall seconds measured per speed (at least 10 simulated seconds)")
    parser.add_argument("--all", action="store_true", help="go on past the first speed that does not hold")
    parser.add_argument("--repeat", type=int, default=3,
                        help="tries per speed (default 3); a speed holds when most of them do, and the "
                        "table shows the median over them")
    parser.add_argument("--profile", action="store_true", help="cProfile the server child (top 18)")
    args = parser.parse_args()
    speeds = [float(s) for s in args.speeds.split(",")]
    if args.repeat < 1:
        parser.error(f"--repeat must be >= 1, got {args.repeat}")
    per = sum(r for r in (getattr(StreamRates(), f.name) for f in fields(StreamRates)))
    print(f"{N} vehicles, SimServer child process, MavlinkLink client; guidance {GUIDANCE_HZ:g} Hz, "
          f"stream 20 Hz, ATTITUDE_TARGET echo {ECHO_HZ:g} Hz; {per - 10 + ECHO_HZ:g} messages per "
          f"simulated second per vehicle; rate tolerance ±(1 + {RATE_TOL:.0%}); {args.repeat} tries per "
          f"speed: medians over them, 'held' the tries that held, 'ok' when most did")
    print(f"{'speed':>6} {'held':>5} {'ok':>4} {'server x':>8} {'lag ms':>7} {'worst stream (Hz/want)':>34} "
          f"{'late med/max ms':>16} {'echo wall ms med/p95/max':>25} {'actuation ms':>13} "
          f"{'cpu srv/cli':>11} {'srv cpu/1x':>10}")
    best = None
    ceiling: list[float] = []
    for sp in speeds:
        res = SpeedResult(sp, [trial(sp, args.window, args.profile) for _ in range(args.repeat)])
        ceiling += [_server_cpu(r)[2] for r in res.tries]
        print(res.row(), flush=True)
        if res.ok:
            best = sp
        elif not args.all:
            break
    print(f"highest speed factor at which most tries kept every stream at its rate and no setpoint late "
          f"by more than {1000 / GUIDANCE_HZ:.0f} ms: {best if best is not None else 'none'}"
          f"{'x' if best is not None else ''} ({N} vehicles; target 5x); the server alone on a free core "
          f"would keep up to ~{_median(ceiling):.0f}x (median over every try)")


if __name__ == "__main__":
    main()
