"""Fly a :class:`~missions.config.flight.FlightMission` over any :class:`~missions.link.Link` and log it.

The runner builds the client's :class:`~missions.client.MissionPlan` from the mission, watches the
link through its observer hooks (:class:`~missions.link.base.LinkObserver`: a recorder samples
telemetry at the log rate while the vehicles climb and transition), and logs every guidance tick
(the client ticks guidance at ``rate_hz`` and integrates the virtual coordinates τ, its own state,
on RK4 sub-steps between ticks). It never knows which link it has: :func:`make_link` builds one (a
lockstep in-process world, or MAVLink UDP to an endpoint) and the same :meth:`Runner.run` flies
either.
"""

from __future__ import annotations

import math
import signal
import threading
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any
from urllib.parse import urlparse

import numpy as np

from autopilot.validation import is_positive_number
from guidance.separation import SeparationParams
from missions.client import (
    EndAction,
    GuidanceSpec,
    GuidanceTick,
    MissionClient,
    MissionPlan,
    Stage,
)
from missions.config.flight import EndKind, FlightMission, PlannedFlight, TurbulenceKind
from missions.link import InProcessLink, Link, MavlinkLink, Telemetry
from missions.link.base import LinkObserver, Quat
from missions.link.faults import FaultEvent, FaultWatch, LinkFaults, fault_rng
from missions.logs import FlightLog, RunStatus, Setpoint, TickSample, prepare_run_dir

if TYPE_CHECKING:
    from sim.world import World

__all__ = ["PlanNotClearError", "Progress", "RunResult", "Runner", "RunnerError", "Terminated",
           "endpoint_ports", "make_link", "make_plan", "make_world", "parse_endpoint", "plan_flight",
           "sigterm_interrupts"]


def _floats3(v: Iterable[float]) -> tuple[float, float, float]:
    """A 3-vector (e.g. a row of an ``(n, 3)`` array) as three Python floats."""
    x, y, z = (float(c) for c in v)
    return x, y, z


class RunnerError(ValueError):
    """A run was set up with invalid arguments (endpoint, link size)."""


class PlanNotClearError(RunnerError):
    """The mission's obstacles are not cleared by the planned strip: nothing is flown."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised by :func:`sigterm_interrupts`: a run stops as on Ctrl-C (logs closed, summary
    ``interrupted``); a ``KeyboardInterrupt`` so that every Ctrl-C path handles it too."""


@contextmanager
def sigterm_interrupts() -> Iterator[None]:
    """While inside, SIGTERM raises :class:`Terminated` in the main thread (once: a second SIGTERM
    while the logs close is ignored); the previous handler is restored on the way out. Outside the
    main thread (where handlers cannot be set) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum: int, frame: object) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise Terminated()

    old = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@dataclass(frozen=True, slots=True)
class Progress:
    """Where a run is: the stage, link time, and the formation phase's completed fraction."""

    stage: Stage
    time_s: float
    formation_fraction: float


@dataclass(frozen=True)
class RunResult:
    status: RunStatus
    out_dir: Path
    summary: dict[str, Any]


# -- building ------------------------------------------------------------------------------------


def plan_flight(mission: FlightMission,
                progress: Callable[[int], None] | None = None) -> PlannedFlight | None:
    """Plan the strip of a mission with [planning] (None without); refuse one that is not clear.
    ``progress`` is called with the planner's iteration count; nothing is cached: plan once, pass it on."""
    planned = mission.planned(progress)
    if planned is None:
        return None
    r = planned.result
    if not r.clear:
        still = "; ".join(f"{c.obstacle} {c.clearance_m:.2f} m at τr {c.tau_r_min:.0f}–{c.tau_r_max:.0f}"
                          for c in r.collisions)
        raise PlanNotClearError(f"{mission.path}: the planned surface does not clear the obstacles by "
                                f"d_safe = {r.d_safe:g} m ({r.status}: {r.message})"
                                + (f"; still colliding: {still}" if still else "")
                                + "; not flying (see dngvf plan)")
    return planned


def make_plan(mission: FlightMission, planned: PlannedFlight | None = None) -> MissionPlan:
    """The client's plan of ``mission``, on ``planned``'s strip when given (else planned now)."""
    surface = mission.flown_surface(planned)  # the planned strip when the mission has obstacles
    spec = GuidanceSpec(surface=surface, graph=mission.build_graph(),
                        formation=mission.build_formation(surface), name=mission.field.value,
                        k=mission.k, kc=mission.kc, v=mission.v, vc=mission.vc,
                        singular_threshold=mission.singular_threshold)
    end = EndAction.HOLD if mission.end is EndKind.HOLD else EndAction.RTL
    return MissionPlan(spec, tau0=tuple(mission.tau0 for _ in range(mission.vehicles)),
                       altitude_m=mission.altitude_m, guidance_hz=mission.rate_hz,
                       duration_s=mission.duration_s, end=end, min_tau_substeps=mission.min_substeps,
                       max_tau_substeps=mission.max_substeps, project_tau=mission.project_tau,
                       vehicle_params=MappingProxyType(dict(mission.vehicle_params)),
                       separation=separation_params(mission.min_separation_m))


def separation_params(min_separation_m: float) -> SeparationParams | None:
    """The separation term for a mission's ``[safety] min_separation_m`` (None for 0): layers
    ``min + 4`` m apart (a margin for gusts and the height loop's lag), pairs watched inside twice
    the minimum; no layer below 30 m above the field's origin."""
    if min_separation_m <= 0:
        return None
    return SeparationParams(min_separation_m=min_separation_m, vertical_gap_m=min_separation_m + 4.0,
                            near_m=2.0 * min_separation_m, floor_z_m=30.0)


def make_world(mission: FlightMission) -> World:
    """The mission's team on the ground (``FlightMission.ground_positions``: ``columns`` abreast along
    east, rows ``spacing_m`` apart along north, or a glyph's picture), all facing ``heading_deg``;
    ``sim`` is imported here, only when a world is built."""
    from sim.world import Placement, Turbulence, World, WorldConfig

    pls = tuple(Placement(north_m=n, east_m=e, heading_deg=mission.heading_deg)
                for n, e in mission.ground_positions())
    turb = None
    if mission.faults.turbulence is not None:  # [faults] turbulence: MIL-F-8785C by level
        level = mission.faults.turbulence
        turb = Turbulence("milspec", level.w20_m_s, level.severity)
    elif mission.turbulence is not TurbulenceKind.NONE:
        turb = Turbulence(mission.turbulence.value, mission.turbulence_wind_m_s, mission.turbulence_severity)
    return World(WorldConfig(n_vehicles=mission.vehicles, placements=pls, wind_ned_m_s=mission.wind_ned_m_s,
                             turbulence=turb, seed=mission.seed))


def parse_endpoint(url: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` (PX4's first API port; vehicle i on PORT + i) → (host, port)."""
    u = urlparse(url)
    if u.scheme != "udp" or not u.hostname or u.port is None:
        raise RunnerError(f"--endpoint must look like udp://127.0.0.1:14540, got {url!r}")
    return u.hostname, u.port


def endpoint_ports(port: int, n: int) -> tuple[int, ...]:
    """The ports ``--endpoint udp://HOST:PORT`` flies ``n`` vehicles on: ``PORT + i`` for every i, as
    ``dngvf sim`` serves them (and PX4 SITL for its first 10 instances, the most it tells apart)."""
    if port + n - 1 > 65535:
        raise RunnerError(f"--endpoint port {port} leaves no room for {n} vehicles "
                          f"(ports {port}..{port + n - 1})")
    return tuple(range(port, port + n))


def make_link(mission: FlightMission, endpoint: str | None = None) -> Link:
    """In-process lockstep world (``endpoint`` None) or MAVLink UDP to ``endpoint`` (vehicle i on
    PORT + i, :func:`endpoint_ports`); with the mission's [faults] applied (``link.faults``, drawn
    from the mission seed), whose air faults only an in-process world can have."""
    faults = (LinkFaults(mission.faults, mission.vehicles, fault_rng(mission.seed)) if mission.faults.any
              else None)
    if endpoint is None:
        return InProcessLink(make_world(mission), faults=faults)
    host, port = parse_endpoint(endpoint)
    refuse_air_faults(mission, endpoint)
    # the link keeps the vehicles' own time (however fast a simulator runs): no speed to be told
    return MavlinkLink(mission.vehicles, ports=endpoint_ports(port, mission.vehicles), host=host,
                       faults=faults)


def refuse_air_faults(mission: FlightMission, endpoint: str | None) -> None:
    """Refuse faults of the air (gust, turbulence) on a flight over ``endpoint``: its air is its own."""
    if endpoint is not None and mission.faults.in_process_only:
        raise RunnerError(f"{mission.path}: faults {', '.join(mission.faults.in_process_only)} apply to "
                          f"in-process flights only (the endpoint {endpoint} owns its air)")


def _connect_timeout(timeout_s: float) -> float:
    """``timeout_s`` as seconds, refused unless a finite number > 0."""
    if not is_positive_number(timeout_s):
        raise RunnerError(f"connect timeout must be a finite number of seconds > 0, got {timeout_s!r}")
    return float(timeout_s)


# -- the recorder --------------------------------------------------------------------------------


_Row = tuple[float, str, tuple[Telemetry | None, ...], list[Setpoint | None]]


class _Recorder(LinkObserver):
    """Samples the team into the flight log every ``period_s`` of link time while the link advances
    (in the formation phase the guidance ticks are the log once they have begun), and keeps the
    attitude target last sent to each vehicle for the log's setpoint columns.

    A sample taken in the formation phase before its first tick is held: when the tick follows at
    the end of the same advance it is the same instant, and only the tick's row is written.
    """

    def __init__(self, link: Link, log: FlightLog, period_s: float, stage: Callable[[], Stage],
                 sampled: Callable[[float, Stage], None]) -> None:
        self.setpoints: list[Setpoint | None] = [None] * link.n
        self.ticking = False  # the formation phase's ticks have begun
        self._link, self._log = link, log
        self._period = period_s
        self._next = link.time_s
        self._stage = stage
        self._sampled = sampled
        self._held: _Row | None = None

    def next_instant_s(self) -> float:
        return self._next

    def on_advance(self, time_s: float) -> None:
        self.flush()  # the link moved on: a held sample is no tick's instant
        if time_s < self._next - 1e-9:
            return
        stage = self._stage()
        if not (self.ticking and stage is Stage.GUIDANCE):
            row = (time_s, stage.value, self._link.telemetry_all(), list(self.setpoints))
            if stage is Stage.GUIDANCE:
                self._held = row
            else:
                self._log.sample(*row)
            self._sampled(time_s, stage)
        self._next += self._period * max(1, math.floor((time_s - self._next) / self._period) + 1)

    def on_setpoint(self, i: int, q_wxyz: Quat, thrust: float) -> None:
        w, x, y, z = q_wxyz
        self.setpoints[i] = Setpoint((w, x, y, z), thrust)

    def on_stream_stopped(self, i: int) -> None:
        self.setpoints[i] = None

    def on_wire(self, i: int, frame: bytes, sent: bool) -> None:
        self._log.wire(i, frame, sent)

    def flush(self) -> None:
        """Write the held sample, if any."""
        if self._held is not None:
            row, self._held = self._held, None
            self._log.sample(*row)

    def first_tick(self) -> None:
        """The formation phase's first tick is being logged: a held sample at its instant is dropped."""
        self._held = None
        self.ticking = True


# -- the runner ----------------------------------------------------------------------------------


class Runner:
    """Fly ``mission`` over ``link``, logging into ``out_dir`` (refused if it exists and is not empty).

    ``link_name`` is recorded in the summary ("in-process" or the endpoint URL); ``progress`` is
    called at every log sample; ``connect_timeout_s`` (link time, default the plan's 30 s) is how long
    the first HEARTBEAT and position are waited for.
    """

    def __init__(self, mission: FlightMission, link: Link, out_dir: Path | str, *, link_name: str = "",
                 progress: Callable[[Progress], None] | None = None,
                 on_sample: Callable[[float, Stage], None] | None = None,
                 connect_timeout_s: float | None = None, planned: PlannedFlight | None = None) -> None:
        if not isinstance(mission, FlightMission):
            raise RunnerError(f"mission must be a FlightMission, got {type(mission).__name__}")
        if not isinstance(link, Link):
            raise RunnerError(f"link must be a missions.link.Link, got {type(link).__name__}")
        if link.n != mission.vehicles:
            raise RunnerError(f"the mission flies {mission.vehicles} vehicles, the link has {link.n}")
        self.mission, self.link, self.out_dir = mission, link, Path(out_dir)
        self.link_name = link_name or type(link).__name__
        self._progress = progress
        self._on_sample = on_sample  # test hook: called after every sample
        # the caller's plan_flight() result, else planned here; raises before anything flies if not clear
        self.planned = planned if planned is not None else plan_flight(mission)
        plan = make_plan(mission, self.planned)
        if connect_timeout_s is not None:
            plan = replace(plan, connect_timeout_s=_connect_timeout(connect_timeout_s))
        self.plan = plan

    def _header(self) -> dict[str, Any]:
        m = self.mission
        head = {"mission": m.name, "mission_file": str(m.path), "field": m.field.value, "seed": m.seed,
                "vehicles": m.vehicles, "link": self.link_name, "mission_config": m.to_dict()}
        if self.planned is not None:
            head["plan"] = self.planned.to_dict()
        return head

    def run(self) -> RunResult:
        """Fly the whole mission. Ctrl-C (or :class:`Terminated`, SIGTERM) or an exception closes the logs
        (summary ``complete: false``) and propagates."""
        m = self.mission
        log = FlightLog(self.out_dir, n=m.vehicles, header=self._header(), window=m.window(),
                        obstacles=m.obstacles, raw_tlog=self.link.carries_wire)
        client = MissionClient(self.link, self.plan, log=log.event,
                               on_tick=lambda tk: self._tick(log, rec, tk))

        def sampled(t: float, stage: Stage) -> None:
            self._report(stage, t, 0.0)
            if self._on_sample is not None:
                self._on_sample(t, stage)

        rec = _Recorder(self.link, log, 1.0 / m.log_rate_hz, lambda: client.stage, sampled)
        self._t_formation0: float | None = None  # link time the formation phase began
        self._client = client
        self.link.add_observer(rec)
        watch = self._watch_faults(log, lambda: client.stage is Stage.GUIDANCE)
        try:
            result = client.run()
        except KeyboardInterrupt as exc:
            with suppress(Exception):  # a held sample; the log may be what failed
                rec.flush()
            log.tau_substep_limit_hits = client.tau_substep_limit_hits
            log.close(RunStatus.INTERRUPTED,
                      "interrupted (SIGTERM)" if isinstance(exc, Terminated) else "interrupted (Ctrl-C)")
            raise
        except BaseException as exc:
            with suppress(Exception):
                rec.flush()
            log.tau_substep_limit_hits = client.tau_substep_limit_hits
            log.close(RunStatus.FAILED, f"{type(exc).__name__}: {exc}")
            raise
        finally:
            self.link.remove_observer(rec)
            if watch is not None:
                self.link.remove_observer(watch)
        rec.flush()
        log.tau_substep_limit_hits = result.tau_substep_limit_hits
        for i, t in result.dropped:
            log.dropped(i, t)
        log.vehicle_params = [{n: {"value": p.value, "source": p.source} for n, p in ps.items()}
                              for ps in result.vehicle_params]
        if result.partial:
            lost = ", ".join(f"{i} at {t:.1f} s" for i, t in result.dropped)
            summary = log.close(RunStatus.PARTIAL, f"flown to the end by vehicles {list(result.members)}; "
                                f"dropped: {lost} (events.log says why)")
        elif result.completed:
            summary = log.close(RunStatus.COMPLETE)
        else:
            summary = log.close(RunStatus.FAILED, f"mission ended at stage {result.stage.value}: "
                                f"{result.reason or 'no vehicle left'}")
        self._report(Stage.DONE, self.link.time_s, 1.0)
        return RunResult(RunStatus(summary["status"]), log.dir, summary)

    def _watch_faults(self, log: FlightLog, in_formation: Callable[[], bool]) -> FaultWatch | None:
        """With faults on the link: each to events.log and the summary's ``faults`` as it happens,
        the formation start told to them, the channels' counts in ``fault_packets``."""
        faults = self.link.faults
        if faults is None:
            return None

        def report(ev: FaultEvent) -> None:
            log.event(ev.line())
            log.faults.append(ev.to_dict())

        log.fault_packets = faults.stats
        watch = FaultWatch(faults, in_formation, report)
        self.link.add_observer(watch)
        return watch

    def _tick(self, log: FlightLog, rec: _Recorder, tk: GuidanceTick) -> None:
        log.tau_substep_limit_hits = self._client.tau_substep_limit_hits  # for the summaries on the way
        if self._t_formation0 is None:  # the formation phase began one guidance period before its first tick
            self._t_formation0 = tk.time_s - 1.0 / self.mission.rate_hz
            rec.first_tick()
        ticks = {}
        for row, i in enumerate(tk.members):
            ticks[i] = TickSample(_floats3(tk.position_enu_m[row]),
                                  (float(tk.tau[row, 0]), float(tk.tau[row, 1])),
                                  _floats3(np.ravel(tk.e_s[row])),
                                  (float(tk.e_c[row, 0]), float(tk.e_c[row, 1])),
                                  _floats3(tk.velocity_cmd_enu[row]),
                                  _floats3(tk.wind_ned[row]) if tk.wind_ned is not None else None,
                                  tk.wind_source[row] if tk.wind_source else "")
        t_form = tk.time_s - self._t_formation0
        log.sample(tk.time_s, Stage.GUIDANCE.value, self.link.telemetry_all(), rec.setpoints, ticks,
                   t_formation=t_form)
        frac = t_form / self.mission.duration_s
        self._report(Stage.GUIDANCE, tk.time_s, min(1.0, frac))
        if self._on_sample is not None:
            self._on_sample(tk.time_s, Stage.GUIDANCE)

    def _report(self, stage: Stage, t: float, frac: float) -> None:
        if self._progress is not None:
            self._progress(Progress(stage, t, frac))


def fly(mission: FlightMission, out_dir: Path | str, *, endpoint: str | None = None,
        progress: Callable[[Progress], None] | None = None,
        connect_timeout_s: float | None = None, planned: PlannedFlight | None = None) -> RunResult:
    """Build the link for ``endpoint`` (in-process when None), fly, close the link; ``planned`` is the
    caller's :func:`plan_flight` result (planned here when None)."""
    if endpoint is not None:
        endpoint_ports(parse_endpoint(endpoint)[1], mission.vehicles)
        refuse_air_faults(mission, endpoint)
    if planned is None:
        planned = plan_flight(mission)  # plan once and refuse before the run directory exists
    if connect_timeout_s is not None:
        _connect_timeout(connect_timeout_s)  # refuse before the run dir
    prepare_run_dir(out_dir)  # refuse before anything flies
    link = make_link(mission, endpoint)
    try:
        return Runner(mission, link, out_dir, link_name=endpoint or "in-process", progress=progress,
                      connect_timeout_s=connect_timeout_s, planned=planned).run()
    finally:
        link.close()
