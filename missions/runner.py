"""Fly a :class:`~missions.config.flight.FlightMission` over any :class:`~missions.link.Link` and log it.

The runner builds the client's :class:`~missions.client.MissionPlan` from the mission, wraps the link
in a recorder that samples telemetry at the log rate while the vehicles climb and transition, and
logs every guidance tick (the client ticks guidance at ``rate_hz`` and integrates the virtual
coordinates τ, its own state, on RK4 sub-steps between ticks). It never knows which link it has:
:func:`make_link` builds one (a lockstep in-process world, or MAVLink UDP to an endpoint) and the
same :meth:`Runner.run` flies either.
"""

from __future__ import annotations

import math
import signal
import threading
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import numpy as np

from autopilot.modes import Mode
from missions.client import (
    EndAction,
    GuidanceSpec,
    GuidanceTick,
    MissionClient,
    MissionPlan,
    Stage,
)
from missions.config.flight import EndKind, FlightMission, PlannedFlight, TurbulenceKind
from missions.link import InProcessLink, Link, LinkAck, MavlinkLink, Telemetry
from missions.logs import FlightLog, RunStatus, Setpoint, TickSample, prepare_run_dir
from sim.world import Placement, Turbulence, World, WorldConfig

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


def plan_flight(mission: FlightMission) -> PlannedFlight | None:
    """Plan the strip of a mission with [planning] (None without); refuse one that is not clear."""
    planned = mission.planned()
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


def make_plan(mission: FlightMission) -> MissionPlan:
    surface = mission.flown_surface()  # the planned strip when the mission has obstacles
    spec = GuidanceSpec(surface=surface, graph=mission.build_graph(),
                        formation=mission.build_formation(surface), name=mission.field.value,
                        k=mission.k, kc=mission.kc, v=mission.v, vc=mission.vc,
                        singular_threshold=mission.singular_threshold)
    end = EndAction.HOLD if mission.end is EndKind.HOLD else EndAction.RTL
    return MissionPlan(spec, tau0=tuple(mission.tau0 for _ in range(mission.vehicles)),
                       altitude_m=mission.altitude_m, guidance_hz=mission.rate_hz,
                       duration_s=mission.duration_s, end=end, min_tau_substeps=mission.min_substeps,
                       max_tau_substeps=mission.max_substeps, project_tau=mission.project_tau)


def make_world(mission: FlightMission) -> World:
    """The mission's team on the ground: ``columns`` abreast along east, rows ``spacing_m`` apart
    along north, all facing ``heading_deg``."""
    c, s = mission.columns, mission.spacing_m
    pls = tuple(Placement(north_m=s * (i // c), east_m=s * (i % c), heading_deg=mission.heading_deg)
                for i in range(mission.vehicles))
    turb = None
    if mission.turbulence is not TurbulenceKind.NONE:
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


def make_link(mission: FlightMission, endpoint: str | None = None, *, time_scale: float = 1.0) -> Link:
    """In-process lockstep world (``endpoint`` None) or MAVLink UDP to ``endpoint`` (vehicle i on
    PORT + i, :func:`endpoint_ports`)."""
    if endpoint is None:
        return InProcessLink(make_world(mission))
    host, port = parse_endpoint(endpoint)
    return MavlinkLink(mission.vehicles, ports=endpoint_ports(port, mission.vehicles), host=host,
                       time_scale=time_scale)


def _with_connect_timeout(plan: MissionPlan, timeout_s: float) -> MissionPlan:
    t = timeout_s
    if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t) or t <= 0:
        raise RunnerError(f"connect timeout must be a finite number of seconds > 0, got {t!r}")
    return replace(plan, connect_timeout_s=float(t))


# -- the recorder --------------------------------------------------------------------------------


class _RecordingLink(Link):
    """Delegates everything to ``inner``; splits ``advance`` at the log instants to sample telemetry
    and remembers the attitude target last sent to each vehicle."""

    def __init__(self, inner: Link, period_s: float, sample: Callable[[float], None]) -> None:
        super().__init__(inner.n, stream_hz=20.0, stale_after_s=1.0)  # streams are the inner link's
        self.inner = inner
        self._period = period_s
        self._sample = sample
        self._next = inner.time_s
        self.setpoints: list[Setpoint | None] = [None] * inner.n

    def __getattr__(self, name: str) -> Any:  # heard(), pump(), cut(), world … of the inner link
        return getattr(self.inner, name)

    @property
    def time_s(self) -> float:
        return self.inner.time_s

    def advance(self, dt: float) -> None:
        end = self.inner.time_s + dt
        while True:
            now = self.inner.time_s
            if now >= self._next - 1e-9:
                self._sample(now)
                self._next += self._period * max(1, math.floor((now - self._next) / self._period) + 1)
            if now >= end - 1e-9:
                return
            self.inner.advance(min(end, self._next) - now)

    def telemetry(self, i: int) -> Telemetry | None:
        return self.inner.telemetry(i)

    def is_stale(self, i: int) -> bool:
        return self.inner.is_stale(i)

    def fresh(self) -> tuple[int, ...]:
        return self.inner.fresh()

    def arm(self, i: int) -> LinkAck:
        return self.inner.arm(i)

    def disarm(self, i: int, force: bool = False) -> LinkAck:
        return self.inner.disarm(i, force)

    def takeoff(self, i: int, altitude_m: float) -> LinkAck:
        return self.inner.takeoff(i, altitude_m)

    def transition(self, i: int, to_fw: bool) -> LinkAck:
        return self.inner.transition(i, to_fw)

    def set_mode(self, i: int, mode: Mode) -> LinkAck:
        return self.inner.set_mode(i, mode)

    def set_attitude_target(self, i: int, q_wxyz: tuple[float, float, float, float], thrust: float) -> None:
        self.inner.set_attitude_target(i, q_wxyz, thrust)
        w, x, y, z = (float(c) for c in q_wxyz)
        self.setpoints[i] = Setpoint((w, x, y, z), float(thrust))

    def stop_stream(self, i: int) -> None:
        self.inner.stop_stream(i)
        self.setpoints[i] = None

    def streaming(self, i: int) -> bool:
        return self.inner.streaming(i)

    def _send_attitude(self, i: int, q: tuple[float, float, float, float], thrust: float) -> None:
        raise AssertionError("the inner link streams")  # pragma: no cover

    def describe(self) -> str:
        return self.inner.describe()

    def close(self) -> None:
        self.inner.close()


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
                 connect_timeout_s: float | None = None) -> None:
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
        self.planned = plan_flight(mission)  # raises before anything flies if not clear
        plan = make_plan(mission)
        if connect_timeout_s is not None:
            plan = _with_connect_timeout(plan, connect_timeout_s)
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
                        obstacles=m.obstacles)
        rec = _RecordingLink(self.link, 1.0 / m.log_rate_hz, lambda t: None)
        client = MissionClient(rec, self.plan, log=log.event, on_tick=lambda tk: self._tick(log, rec, tk))
        t_guidance: list[float] = []

        def sample(t: float) -> None:
            if client.stage is Stage.GUIDANCE and t_guidance:
                return  # guidance ticks log themselves
            log.sample(t, client.stage.value, self.link.telemetry_all(), rec.setpoints)
            self._report(client.stage, t, 0.0)
            if self._on_sample is not None:
                self._on_sample(t, client.stage)

        rec._sample = sample
        self._t_guidance = t_guidance
        self._client = client
        try:
            result = client.run()
        except KeyboardInterrupt as exc:
            log.tau_substep_limit_hits = client.tau_substep_limit_hits
            log.close(RunStatus.INTERRUPTED,
                      "interrupted (SIGTERM)" if isinstance(exc, Terminated) else "interrupted (Ctrl-C)")
            raise
        except BaseException as exc:
            log.tau_substep_limit_hits = client.tau_substep_limit_hits
            log.close(RunStatus.FAILED, f"{type(exc).__name__}: {exc}")
            raise
        log.tau_substep_limit_hits = result.tau_substep_limit_hits
        for i, t in result.dropped:
            log.dropped(i, t)
        if result.completed:
            summary = log.close(RunStatus.COMPLETE)
        else:
            summary = log.close(RunStatus.FAILED, f"mission ended at stage {result.stage.value}: "
                                f"{result.reason or 'no vehicle left'}")
        self._report(Stage.DONE, self.link.time_s, 1.0)
        return RunResult(RunStatus(summary["status"]), log.dir, summary)

    def _tick(self, log: FlightLog, rec: _RecordingLink, tk: GuidanceTick) -> None:
        log.tau_substep_limit_hits = self._client.tau_substep_limit_hits  # for the summaries on the way
        if not self._t_guidance:  # the formation phase began one guidance period before its first tick
            self._t_guidance.append(tk.time_s - 1.0 / self.mission.rate_hz)
        ticks = {}
        for row, i in enumerate(tk.members):
            ticks[i] = TickSample(_floats3(tk.position_enu_m[row]),
                                  (float(tk.tau[row, 0]), float(tk.tau[row, 1])),
                                  _floats3(np.ravel(tk.e_s[row])),
                                  (float(tk.e_c[row, 0]), float(tk.e_c[row, 1])),
                                  _floats3(tk.velocity_cmd_enu[row]))
        t_form = tk.time_s - self._t_guidance[0]
        log.sample(tk.time_s, Stage.GUIDANCE.value, self.link.telemetry_all(), rec.setpoints, ticks,
                   t_formation=t_form)
        frac = t_form / self.mission.duration_s
        self._report(Stage.GUIDANCE, tk.time_s, min(1.0, frac))
        if self._on_sample is not None:
            self._on_sample(tk.time_s, Stage.GUIDANCE)

    def _report(self, stage: Stage, t: float, frac: float) -> None:
        if self._progress is not None:
            self._progress(Progress(stage, t, frac))


def fly(mission: FlightMission, out_dir: Path | str, *, endpoint: str | None = None, time_scale: float = 1.0,
        progress: Callable[[Progress], None] | None = None,
        connect_timeout_s: float | None = None) -> RunResult:
    """Build the link for ``endpoint`` (in-process when None), fly, close the link."""
    if endpoint is not None:
        endpoint_ports(parse_endpoint(endpoint)[1], mission.vehicles)
    if connect_timeout_s is not None:
        _with_connect_timeout(make_plan(mission), connect_timeout_s)  # refuse before the run directory
    plan_flight(mission)  # plan (cached) and refuse before the run directory exists
    prepare_run_dir(out_dir)  # refuse before anything flies
    link = make_link(mission, endpoint, time_scale=time_scale)
    try:
        return Runner(mission, link, out_dir, link_name=endpoint or "in-process", progress=progress,
                      connect_timeout_s=connect_timeout_s).run()
    finally:
        link.close()
