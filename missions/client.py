"""The mission sequence on top of a :class:`~missions.link.Link`: from the ground to formation flight.

    wait for heartbeat + position → arm (retrying) → VTOL takeoff to the mission altitude →
    transition to fixed-wing → setpoint stream, then OFFBOARD → guidance at its rate → hold / RTL

Guidance, per tick (``guidance_hz``): the field ``χ̂`` at ``ξ = [x, τ]`` (x from telemetry, ENU, in
the field's frame) → its physical velocity ``χ̂^ph`` (ENU) → :class:`autopilot.FwVelocityController`
(heading, coordinated-turn roll (37), TECS (38)) → SET_ATTITUDE_TARGET. ENU ↔ NED happens in
:meth:`MissionClient._enu` and nowhere else.

The virtual coordinates τ are this guidance computer's own state. Between two ticks they are
integrated on sub-steps with classic RK4, ``x`` moving at the measured ground velocity: the
normalized fields multiply the consensus rate by ``≈ v_c / ‖χt^ph + χn^ph‖``, so one Euler step per
tick is unstable at 5 Hz; the sub-step count is chosen from a bound on the consensus' fastest rate
(``k_c · max(scale · r) · 2 · max in-degree``) so that ``h' · rate ≤ 2`` (RK4's real-axis limit is 2.78).
A tick whose bound asks more than ``max_tau_substeps`` is flown with the maximum, counted
(:attr:`MissionResult.tau_substep_limit_hits`) and, the first time, warned in the events.

A vehicle whose telemetry goes stale leaves the team: its setpoint stream is stopped (its own
offboard-loss failsafe takes over, RTL on PX4), the field is rebuilt on the remaining vehicles'
sub-graph and formation (a warning in the events when that sub-graph has no spanning tree), and the
others go on. When it is heard again, armed and in fixed-wing flight, it rejoins (:meth:`_rejoin`):
its τ re-projected onto the surface point nearest it, OFFBOARD asked again after ``offboard_lead_s``
of setpoints, and, until its coordination error is under ``REJOIN_EC``, it hears its neighbours but
they do not hear it — the team does not wait for the one that was lost. A vehicle that left OFFBOARD
while it was heard (a pilot, its own failsafe with the link up) is not fought for.

Separation (:class:`guidance.separation.VerticalSeparation`, ``MissionPlan.separation``): the take-off
grid leaves in alternate height layers, and over the field any two vehicles closing in are layered
apart vertically (docs/missions.md, "Separation").
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from types import MappingProxyType

import numpy as np

import guidance as g
from autopilot import (
    AirframeParams,
    FwVelocityController,
    LateralParams,
    TecsParams,
    ned_to_enu,
    px4_values,
    with_px4_values,
)
from autopilot.errors import ParameterError
from autopilot.modes import LandedState, Mode, VtolState
from autopilot.validation import is_finite_number, is_positive_number
from autopilot.wind import WindEstimator
from guidance.separation import SeparationParams, VerticalSeparation
from missions.link.base import Link, LinkAck, Telemetry

__all__ = [
    "VEHICLE_PARAMS",
    "ClientError",
    "EndAction",
    "GuidanceSpec",
    "GuidanceTick",
    "MissionClient",
    "MissionPlan",
    "MissionResult",
    "Stage",
    "rk4_tau",
    "tau_consensus_rate",
]

Vec3 = tuple[float, float, float]

# The PX4 parameters read from every vehicle at connect: the airframe's envelope and trims that the
# client's TECS (38) and roll law (37) use. The laws' gains and time constants stay the client's own
# (tuned with these laws, not PX4's); MIS_TAKEOFF_ALT is read and recorded, the mission's altitude flown.
VEHICLE_PARAMS = (
    "FW_AIRSPD_STALL", "FW_AIRSPD_MIN", "FW_AIRSPD_TRIM", "FW_AIRSPD_MAX",
    "FW_THR_MIN", "FW_THR_TRIM", "FW_THR_MAX", "FW_P_LIM_MIN", "FW_P_LIM_MAX",
    "FW_T_CLMB_MAX", "FW_T_SINK_MIN", "FW_T_SINK_MAX", "FW_T_CLMB_R_SP", "FW_T_SINK_R_SP",
    "FW_T_RLL2THR", "FW_T_VERT_ACC", "FW_R_LIM", "FW_PN_R_SLEW_MAX", "MIS_TAKEOFF_ALT",
)


# How long after an accepted mode change a HEARTBEAT may still show the old mode: PX4 ACKs the command
# before its commander has switched and sends HEARTBEAT at 1 Hz (measured: OFFBOARD shown up to 1 s
# after the ACK, and once a HOLD HEARTBEAT 0.2 s after it). A vehicle seen in the new mode is judged
# at once from then on.
REJOIN_EC = 0.1  # [τ units] a rejoining vehicle's coordination error at which the others hear it again
REJOIN_TIMEOUT_S = 10.0  # [s] a vehicle heard again that is not in OFFBOARD by then is dropped again
MODE_SETTLE_S = 2.0

_SEVERITY = {0: "EMERGENCY", 1: "ALERT", 2: "CRITICAL", 3: "ERROR", 4: "WARNING", 5: "NOTICE", 6: "INFO",
             7: "DEBUG"}  # MAV_SEVERITY


class ClientError(ValueError):
    """A mission plan is inconsistent with its link or out of range."""


class Stage(Enum):
    """Where the mission sequence is (per team)."""

    CONNECT = "connect"
    ARM = "arm"
    TAKEOFF = "takeoff"
    TRANSITION = "transition"
    OFFBOARD = "offboard"
    GUIDANCE = "guidance"
    END = "end"
    DONE = "done"


class EndAction(Enum):
    """What the team does when the formation phase ends: loiter where it is, or return home."""

    HOLD = "hold"
    RTL = "rtl"

    @property
    def mode(self) -> Mode:
        """The flight mode that does it (HOLD or RTL)."""
        return Mode.HOLD if self is EndAction.HOLD else Mode.RTL


@dataclass(frozen=True)
class GuidanceSpec:
    """What builds the field for any subset of the team: surface, graph, formation, gains.

    ``offset_enu`` is where the field's origin lies in the mission frame (ENU, m): the field sees
    ``x = position_enu - offset_enu``.
    """

    surface: g.Surface
    graph: g.Graph
    formation: g.Formation
    name: str = "dngvf"
    # gains are multiplied by v_c in the normalized field: k·v_c ≈ 0.1 /s keeps a 15 m/s fixed-wing's
    # cross-track closure slower than its turn (k = 0.05 made it overshoot by ±100 m)
    k: tuple[float, ...] = (0.005, 0.005, 0.01)
    kc: tuple[float, ...] = (0.05, 0.05)
    v: tuple[float, ...] = (1.0, 0.0)
    vc: float = 15.0
    singular_threshold: float = 0.1
    offset_enu: Vec3 = (0.0, 0.0, 0.0)

    def build(self, members: Sequence[int], muted: Sequence[int] = ()) -> g.GuidingField:
        """The field on the sub-graph and sub-formation of ``members`` (team indices); no member
        hears the ``muted`` ones (their columns of the adjacency are zero: they still hear theirs)."""
        idx = np.asarray(members, dtype=int)
        if idx.size == 0:
            raise ClientError("a field needs at least one vehicle")
        adj = self.graph.adjacency[np.ix_(idx, idx)].copy()
        for m in muted:
            adj[:, list(members).index(m)] = 0.0
        deltas = [d[np.ix_(idx, idx)] for d in self.formation.deltas]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", g.SpanningTreeWarning)  # a split team still flies
            return g.make_field(self.name, surface=self.surface, graph=g.Graph(adj),
                                formation=g.Formation(*deltas), k=self.k, kc=self.kc, v=self.v, vc=self.vc,
                                singular_threshold=self.singular_threshold, allow_no_spanning_tree=True)


def _airframe_tecs() -> TecsParams:
    return AirframeParams().tecs  # our quadplane's trims; for another airframe pass its own


@dataclass(frozen=True)
class MissionPlan:
    """The whole mission: guidance, initial τ (n, m), altitude, rates, timeouts, what to do at the end."""

    guidance: GuidanceSpec
    tau0: tuple[tuple[float, ...], ...]
    altitude_m: float = 80.0
    guidance_hz: float = 5.0
    duration_s: float = 60.0  # guidance phase
    end: EndAction = EndAction.HOLD
    min_tau_substeps: int = 2
    max_tau_substeps: int = 400
    command_attempts: int = 10  # tries of each arm, take-off, transition and OFFBOARD command
    retry_s: float = 1.0  # between attempts of arm/takeoff/transition/offboard (link time)
    connect_timeout_s: float = 30.0
    climb_timeout_s: float = 120.0
    transition_timeout_s: float = 40.0
    offboard_lead_s: float = 1.5  # setpoints flowing before OFFBOARD is asked (PX4 needs ~1.5 s)
    project_tau: bool = True  # start guidance from the surface points nearest the vehicles
    altitude_tolerance_m: float = 1.0
    lateral: LateralParams = field(default_factory=LateralParams)
    tecs: TecsParams = field(default_factory=_airframe_tecs)
    # PX4-named values that override what the vehicles answer (names of VEHICLE_PARAMS)
    vehicle_params: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}), hash=False)
    read_params: bool = True  # read VEHICLE_PARAMS from every vehicle at connect
    wind_aware: bool = True  # fly the air-relative velocity χ̂^ph − w with each vehicle's wind estimate
    # vertical conflict resolution over the field (guidance.separation); None: the field alone
    separation: SeparationParams | None = field(default_factory=SeparationParams)
    ready_timeout_s: float = 60.0  # how long a vehicle that reports "not ready to arm" is waited for

    def __post_init__(self) -> None:
        for n in ("altitude_m", "guidance_hz", "duration_s", "retry_s", "connect_timeout_s",
                  "climb_timeout_s", "transition_timeout_s", "offboard_lead_s", "altitude_tolerance_m",
                  "ready_timeout_s"):
            v = getattr(self, n)
            if not is_positive_number(v):
                raise ClientError(f"MissionPlan.{n} must be a finite number > 0, got {v!r}")
        for n in ("min_tau_substeps", "max_tau_substeps", "command_attempts"):
            v = getattr(self, n)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ClientError(f"MissionPlan.{n} must be an int >= 1, got {v!r}")
        if not isinstance(self.guidance, GuidanceSpec):
            raise ClientError("MissionPlan.guidance must be a GuidanceSpec")
        if not isinstance(self.end, EndAction):
            raise ClientError(f"MissionPlan.end must be an EndAction, got {self.end!r}")
        if not isinstance(self.vehicle_params, Mapping):
            raise ClientError(f"MissionPlan.vehicle_params must be a mapping, got {self.vehicle_params!r}")
        if self.separation is not None and not isinstance(self.separation, SeparationParams):
            raise ClientError(f"MissionPlan.separation must be SeparationParams or None, "
                              f"got {type(self.separation).__name__}")
        try:
            _check_names(self.vehicle_params)
            laws_with(self, {})
        except (ClientError, ParameterError) as exc:
            raise ClientError(f"MissionPlan.vehicle_params: {exc}") from exc
        tau = np.asarray(self.tau0, dtype=float)
        if tau.ndim != 2 or tau.shape[0] != self.guidance.graph.n or not np.all(np.isfinite(tau)):
            raise ClientError(f"MissionPlan.tau0 must be finite, shape (n={self.guidance.graph.n}, m), "
                              f"got {tau.shape}")


def default_vehicle_params(plan: MissionPlan) -> dict[str, float]:
    """The values flown for a vehicle that does not answer: the plan's laws' (our airframe's unless
    the caller gave others) and its take-off altitude as MIS_TAKEOFF_ALT."""
    out = px4_values(plan.lateral, VEHICLE_PARAMS) | px4_values(plan.tecs, VEHICLE_PARAMS)
    out["MIS_TAKEOFF_ALT"] = plan.altitude_m
    return out


def _check_names(values: Mapping[str, float]) -> None:
    for name, value in values.items():
        if name not in VEHICLE_PARAMS:
            raise ClientError(f"{name!r} is not a parameter the client reads (one of "
                              f"{', '.join(VEHICLE_PARAMS)})")
        if not is_finite_number(value):
            raise ClientError(f"{name} must be a finite number, got {value!r}")


def check_vehicle_params(values: Mapping[str, float]) -> None:
    """Refuse ``values`` (PX4 name → value) that are not VEHICLE_PARAMS, not finite, or out of range
    with our airframe's other values (:class:`ClientError`, naming the parameter)."""
    _check_names(values)
    try:
        with_px4_values(LateralParams(), values)
        with_px4_values(_airframe_tecs(), values)
    except ParameterError as exc:
        raise ClientError(str(exc)) from exc


def laws_with(plan: MissionPlan, answered: Mapping[str, float]) -> tuple[LateralParams, TecsParams]:
    """The roll law's and TECS's parameters for a vehicle that answered ``answered``: the plan's, with
    the vehicle's values, then the mission's overrides (``plan.vehicle_params``); raises
    :class:`~autopilot.errors.ParameterError` for a combination out of range."""
    values = dict(answered) | dict(plan.vehicle_params)
    return with_px4_values(plan.lateral, values), with_px4_values(plan.tecs, values)


@dataclass(frozen=True)
class VehicleParam:
    """One parameter as flown: its value and where it came from ("vehicle", "mission" or "default")."""

    value: float
    source: str


@dataclass(frozen=True)
class GuidanceTick:
    """One guidance instant: who flew, where, with which τ, the field's errors (rows: ``members``)."""

    time_s: float
    members: tuple[int, ...]
    position_enu_m: np.ndarray  # (k, 3) in the field's frame
    tau: np.ndarray  # (k, m)
    e_s: np.ndarray  # (k, d) surface error φ
    e_c: np.ndarray  # (k, m) coordination error
    velocity_cmd_enu: np.ndarray  # (k, 3)
    substeps: int
    # the wind each member was flown with (NED, m/s; (k, 3)) and where it came from ("vehicle": its own
    # estimate, "client": the client's wind triangle); None and () when the plan is not wind-aware
    wind_ned: np.ndarray | None = None
    wind_source: tuple[str, ...] = ()


@dataclass(frozen=True)
class MissionResult:
    """How the mission went: the last stage reached, who flew to the end, the guidance record."""

    stage: Stage
    completed: bool
    members: tuple[int, ...]  # still in the team at the end
    dropped: tuple[tuple[int, float], ...]  # (vehicle, link time it was dropped)
    ticks: tuple[GuidanceTick, ...]
    events: tuple[str, ...]
    reason: str = ""  # why it ended early ("" when completed)
    tau_substep_limit_hits: int = 0  # guidance ticks whose τ sub-steps were cut to max_tau_substeps
    # per vehicle, the VEHICLE_PARAMS flown (empty for a vehicle never connected)
    vehicle_params: tuple[dict[str, VehicleParam], ...] = ()

    @property
    def partial(self) -> bool:
        """Completed, but without every vehicle it started with."""
        return self.completed and bool(self.dropped)


class MissionClient:
    """Fly ``plan`` with the vehicles of ``link`` (team index = link index)."""

    def __init__(self, link: Link, plan: MissionPlan, *, log: Callable[[str], None] | None = None,
                 on_tick: Callable[[GuidanceTick], None] | None = None) -> None:
        if not isinstance(link, Link):
            raise ClientError(f"link must be a missions.link.Link, got {type(link).__name__}")
        if not isinstance(plan, MissionPlan):
            raise ClientError(f"plan must be a MissionPlan, got {type(plan).__name__}")
        if plan.guidance.graph.n != link.n:
            raise ClientError(f"the plan is for {plan.guidance.graph.n} vehicles, the link has {link.n}")
        self.link, self.plan = link, plan
        self._log_fn = log
        self._on_tick = on_tick
        self._events: list[str] = []
        self._members: list[int] = list(range(link.n))
        self._dropped: list[tuple[int, float]] = []
        self._ticks: list[GuidanceTick] = []
        self._tau = np.asarray(plan.tau0, dtype=float).copy()
        self._ctl = [FwVelocityController(plan.lateral, plan.tecs) for _ in range(link.n)]
        self._wind = [WindEstimator() for _ in range(link.n)]  # flown when the vehicle reports no wind
        self._separation = None if plan.separation is None else VerticalSeparation(plan.separation)
        self._rejoining: dict[int, float] = {}  # vehicle → link time its OFFBOARD request is due
        self._given_up: set[int] = set()  # dropped for a reason a rejoin cannot mend
        self._layers: dict[int, float] = {}  # separation layers as logged last
        self._wind_source: list[str | None] = [None] * link.n  # whose wind estimate each last flew with
        self._infeasible = [False] * link.n  # the last step's ground velocity could not be flown
        # the fields by (members, muted members): a rejoining vehicle hears its neighbours, they do not
        # hear it until its coordination error is back under REJOIN_EC
        self._fields: dict[tuple[tuple[int, ...], tuple[int, ...]], g.GuidingField] = {}
        self._muted: set[int] = set()
        self._reason = ""  # why the team was lost, when a step can tell better than "no vehicle left"
        # link time at which each vehicle accepted its last mode change: a mode heard no later than
        # that (a HEARTBEAT sent before the switch and read after its ACK) says nothing of the new mode
        self._mode_set_at = [-math.inf] * link.n
        self._offboard_seen = [False] * link.n  # a HEARTBEAT has shown OFFBOARD since it was accepted
        self._params: list[dict[str, VehicleParam]] = [{} for _ in range(link.n)]
        self._t_tick: float | None = None  # link time τ was last integrated to (None: guidance not begun)
        self.tau_substep_limit_hits = 0  # guidance ticks whose τ sub-steps were cut to max_tau_substeps
        self.stage = Stage.CONNECT

    def controller(self, i: int) -> FwVelocityController:
        """Vehicle ``i``'s fixed-wing controller, on the parameters set at connect."""
        if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < self.link.n:
            raise ClientError(f"no vehicle {i!r} in this team (it has {self.link.n})")
        return self._ctl[i]

    # --------------------------------------------------------------- helpers
    def _log(self, text: str) -> None:
        line = f"[{self.link.time_s:8.2f}] {text}"
        self._events.append(line)
        if self._log_fn is not None:
            self._log_fn(line)

    @staticmethod
    def _enu(v_ned: Vec3) -> np.ndarray:
        """NED → ENU, the one crossing between the vehicles' frame and the guidance's."""
        return np.asarray(ned_to_enu(v_ned), dtype=float)

    def _tel(self, i: int) -> Telemetry | None:
        return self.link.telemetry(i)

    def _advance(self, dt: float) -> None:
        """Let ``dt`` of link time pass; once guidance has begun, on guidance ticks, so that τ is
        integrated and the setpoints follow through every wait (OFFBOARD retries, a stale vehicle)."""
        if self._t_tick is None:
            self.link.advance(dt)
        else:
            end = self.link.time_s + dt
            h = 1.0 / self.plan.guidance_hz
            while (left := end - self.link.time_s) > 1e-9:
                self.link.advance(min(h, left))
                self._tick(record=False)
        self._take_status_texts()

    def _take_status_texts(self) -> None:
        for i in range(self.link.n):
            for t, severity, text in self.link.status_texts(i):
                self._log(f"vehicle {i} says ({_SEVERITY.get(severity, severity)}, at {t:.2f}): {text}")

    def _drop(self, i: int, why: str, *, for_good: bool = False) -> None:
        """Take vehicle ``i`` out of the team. Only a vehicle whose telemetry went stale (``_check_stale``)
        may rejoin when it is heard again; one that left OFFBOARD while heard was taken by someone
        else (a pilot, its own failsafe with the link up), and is not fought for."""
        if for_good or i not in self._members or self.stage is not Stage.GUIDANCE:
            self._given_up.add(i)
        if i in self._members:
            self._members.remove(i)
            self._dropped.append((i, self.link.time_s))
            self.link.stop_stream(i)  # the vehicle's own offboard-loss failsafe takes over
            self._log(f"vehicle {i} dropped: {why}")

    def _check_stale(self) -> None:
        for i in list(self._members):
            if self.link.is_stale(i):
                self._drop(i, "telemetry stale")
                continue

    def _wait(self, pred: Callable[[int], bool], timeout_s: float, what: str,
              each: Callable[[int], None] | None = None, poll_s: float = 0.1) -> None:
        """Advance until ``pred(i)`` holds for every member; members that time out are dropped."""
        t_end = self.link.time_s + timeout_s
        while True:
            if self.stage is not Stage.CONNECT:
                self._check_stale()
            waiting = [i for i in self._members if not pred(i)]
            if not waiting:
                return
            if self.link.time_s >= t_end:
                for i in waiting:
                    self._drop(i, f"{what}: timed out after {timeout_s:g} s")
                return
            if each is not None:
                for i in waiting:
                    each(i)
            self._advance(poll_s)

    def _retry(self, name: str, send: Callable[[int], LinkAck], attempts: int) -> None:
        """Send a command to every member until accepted, ``retry_s`` apart; drop who never accepts."""
        pending = list(self._members)
        for attempt in range(attempts):
            for i in list(pending):
                if i not in self._members:
                    pending.remove(i)
                    continue
                ack = send(i)
                if ack.accepted:
                    pending.remove(i)
                else:
                    why = "no answer" if ack.result is None else f"{ack.result.name} {ack.reason}".strip()
                    self._log(f"vehicle {i}: {name} attempt {attempt + 1}: {why}")
            self._take_status_texts()  # the vehicle's own reasons, next to the attempts they explain
            if not pending:
                return
            self._advance(self.plan.retry_s)
        for i in pending:
            self._drop(i, f"{name} never accepted")

    # --------------------------------------------------------------- the sequence
    def run(self) -> MissionResult:
        """The whole sequence; returns at the end (or when nobody is left)."""
        steps = (self.connect, self.arm, self.takeoff, self.transition, self.start_offboard, self.guide,
                 self.finish)
        for step in steps:
            step()
            if not self._members:
                self._log(f"no vehicle left: {self._reason}" if self._reason else "no vehicle left")
                return self.result(False)
        self.stage = Stage.DONE
        return self.result(True)

    def result(self, completed: bool) -> MissionResult:
        reason = "" if completed else (self._reason or "no vehicle left")
        return MissionResult(self.stage, completed, tuple(self._members), tuple(self._dropped),
                             tuple(self._ticks), tuple(self._events), reason, self.tau_substep_limit_hits,
                             tuple(dict(p) for p in self._params))

    def connect(self) -> None:
        self.stage = Stage.CONNECT
        timeout = self.plan.connect_timeout_s
        self._wait(lambda i: self.link.heard(i) and not self.link.is_stale(i), timeout,
                   "heartbeat and position")
        if not self._members:
            self._reason = self._connect_failure(timeout)
        self._log(f"connected: {self._members}")
        for problem in self.link.configure(tuple(range(self.link.n))):  # the lost ones stream too
            self._log(f"warning: {problem}")
        answers = (self.link.read_params_of(tuple(self._members), VEHICLE_PARAMS) if self.plan.read_params
                   else {})
        for i in list(self._members):
            self._set_vehicle_params(i, answers.get(i, {}))

    def _set_vehicle_params(self, i: int, answered: Mapping[str, float]) -> None:
        """Lay the mission's overrides over vehicle ``i``'s answers to VEHICLE_PARAMS and build its
        controller; a vehicle that did not answer flies the defaults (warned), one whose values are
        out of range is dropped."""
        missing = [n for n in VEHICLE_PARAMS if n not in answered and n not in self.plan.vehicle_params]
        if self.plan.read_params and missing:
            self._log(f"warning: vehicle {i} did not answer {len(missing)} of {len(VEHICLE_PARAMS)} "
                      f"parameters ({', '.join(missing)}): flying the defaults for them")
        try:
            lateral, tecs = laws_with(self.plan, answered)
        except ParameterError as exc:
            self._drop(i, f"its parameters are out of range: {exc}")
            return
        self._ctl[i] = FwVelocityController(lateral, tecs)
        flown = px4_values(lateral, VEHICLE_PARAMS) | px4_values(tecs, VEHICLE_PARAMS)
        flown["MIS_TAKEOFF_ALT"] = answered.get("MIS_TAKEOFF_ALT", self.plan.altitude_m)
        record: dict[str, VehicleParam] = {}
        for name in VEHICLE_PARAMS:
            source = ("mission" if name in self.plan.vehicle_params else
                      "vehicle" if name in answered else "default")
            record[name] = VehicleParam(flown[name], source)
        self._params[i] = record
        vmax = record["FW_AIRSPD_MAX"].value
        if vmax < self.plan.guidance.vc:
            self._log(f"warning: vehicle {i} flies at most FW_AIRSPD_MAX = {vmax:g} m/s, below the field's "
                      f"v_c = {self.plan.guidance.vc:g} m/s: it cannot keep its place in the formation in "
                      f"still air (set guidance.vc to about its FW_AIRSPD_TRIM, "
                      f"{record['FW_AIRSPD_TRIM'].value:g} m/s)")
        defaults = default_vehicle_params(self.plan)
        changed = {n: v.value for n, v in record.items() if v.source != "default"  # REAL32 on the wire
                   and not math.isclose(defaults.get(n, math.nan), v.value, rel_tol=1e-6, abs_tol=1e-9)}
        if changed:
            self._log(f"vehicle {i} parameters other than the defaults: "
                      + ", ".join(f"{n}={v:g}" for n, v in changed.items()))

    def _connect_failure(self, timeout_s: float) -> str:
        """What nobody sent within ``timeout_s``: a HEARTBEAT, or a position after one; and where."""
        where = self.link.describe()
        if not self.link.hears_heartbeats:
            return f"no telemetry from any vehicle of {where} within {timeout_s:g} s"
        beating = [i for i in range(self.link.n) if self.link.heartbeat_heard(i)]
        if not beating:
            return f"no HEARTBEAT from any vehicle on {where} within {timeout_s:g} s"
        return (f"no vehicle on {where} sent both a HEARTBEAT and a position (GLOBAL_POSITION_INT) "
                f"within {timeout_s:g} s (HEARTBEAT only from vehicles {beating})")

    def arm(self) -> None:
        self.stage = Stage.ARM

        def ready(i: int) -> bool:  # PX4 reports its pre-arm verdict; a vehicle that does not is tried
            t = self._tel(i)
            return t is None or t.ready_to_arm is not False

        if not all(ready(i) for i in self._members):
            self._log("waiting for the vehicles' pre-arm checks: "
                      f"{[i for i in self._members if not ready(i)]}")
            self._wait(ready, self.plan.ready_timeout_s, "pre-arm checks")
        self._retry("arm", self.link.arm, self.plan.command_attempts)
        self._log(f"armed: {self._members}")

    def takeoff(self) -> None:
        self.stage = Stage.TAKEOFF
        homes = {i: t.altitude_m for i in self._members if (t := self._tel(i)) is not None}
        alts = self._takeoff_heights(homes)
        self._retry("takeoff", lambda i: self.link.takeoff(i, alts[i]), self.plan.command_attempts)
        tol = self.plan.altitude_tolerance_m

        def up(i: int) -> bool:
            t = self._tel(i)
            return (t is not None and t.mode is Mode.HOLD and t.landed_state is LandedState.IN_AIR
                    and abs(t.altitude_m - homes.get(i, 0.0) - alts[i]) < tol + 0.5)

        self._wait(up, self.plan.climb_timeout_s, "climb")
        heights = sorted({round(alts[i], 1) for i in self._members})
        self._log(f"at {'/'.join(f'{h:g}' for h in heights)} m: {self._members}")

    def _takeoff_heights(self, homes: dict[int, float]) -> dict[int, float]:
        """Each vehicle's take-off height above its home: the mission altitude, or, with separation
        on, a layer of it (guidance.separation on the take-off grid lifted to the mission altitude:
        neighbours closer than SeparationParams.near_m take alternate layers ``vertical_gap_m``
        apart), so the team leaves the grid already apart in height. The layers are handed to the
        separation term, which holds them until each vehicle is clear of the others."""
        alt = self.plan.altitude_m
        out = {i: alt for i in self._members}
        if self._separation is None or len(self._members) < 2:
            return out
        ids = tuple(i for i in self._members if i in homes and self._tel(i) is not None)
        tels = [self._tel(i) for i in ids]
        x = np.stack([self._enu(t.position_ned_m) for t in tels if t is not None])
        x[:, 2] = alt  # the grid as it will be at the mission altitude
        grid = VerticalSeparation(self._separation.params)
        zero = np.zeros_like(x)
        grid.step(x, zero, zero, ids)
        off = self.plan.guidance.offset_enu[2]
        for i, z in grid.layers.items():
            out[i] = z
        self._separation.layers = {i: homes[i] + out[i] - off for i in grid.layers}
        return out

    def transition(self) -> None:
        self.stage = Stage.TRANSITION
        self._retry("transition", lambda i: self.link.transition(i, True), self.plan.command_attempts)

        def fw(i: int) -> bool:
            t = self._tel(i)
            return t is not None and t.vtol_state is VtolState.FW

        self._wait(fw, self.plan.transition_timeout_s, "front transition")
        self._log(f"fixed-wing: {self._members}")

    def start_offboard(self) -> None:
        self.stage = Stage.OFFBOARD
        if self.plan.project_tau:
            self._project_tau()
        self._t_tick = self.link.time_s  # guidance begins: from here τ runs through every wait
        self._tick(record=False)  # the first guidance setpoints start each stream
        hz = self.plan.guidance_hz  # the lead in whole guidance periods: ticks stay on one grid
        self._advance(math.ceil(self.plan.offboard_lead_s * hz - 1e-9) / hz)
        self._retry("offboard", self._set_offboard, self.plan.command_attempts)
        self._log(f"offboard: {self._members}")

    def _set_offboard(self, i: int) -> LinkAck:
        ack = self.link.set_mode(i, Mode.OFFBOARD)
        if ack.accepted:
            self._mode_set_at[i] = self.link.time_s
            self._offboard_seen[i] = False
        return ack

    def guide(self) -> None:
        """Guidance at ``guidance_hz`` for ``duration_s``; stale vehicles drop out."""
        self.stage = Stage.GUIDANCE
        h = 1.0 / self.plan.guidance_hz
        t_end = self.link.time_s + self.plan.duration_s
        while self.link.time_s < t_end - 1e-9 and self._members:
            self.link.advance(h)
            self._take_status_texts()
            self._check_stale()
            for i in list(self._members):
                t = self._tel(i)
                if t is None or t.mode_heard_s <= self._mode_set_at[i]:
                    continue
                if t.mode is Mode.OFFBOARD:
                    self._offboard_seen[i] = True
                elif self._offboard_seen[i] or t.mode_heard_s > self._mode_set_at[i] + MODE_SETTLE_S:
                    self._drop(i, f"left OFFBOARD (mode {getattr(t.mode, 'name', t.mode)})", for_good=True)
            self._rejoin()
            if self._members:
                self._tick()

    def _rejoin(self) -> None:
        """Bring back a dropped vehicle heard again, armed, in fixed-wing flight: its τ re-projected
        onto the surface point nearest it, it joins the field (its setpoint stream starts with the next
        tick) and, ``offboard_lead_s`` later, is asked into OFFBOARD again (one attempt per tick, for
        at most ``REJOIN_TIMEOUT_S``; then it is dropped again). Each step goes to the events."""
        now = self.link.time_s
        for i, t0 in list(self._rejoining.items()):
            if i not in self._members:
                del self._rejoining[i]
            elif now >= t0 and self._mode_set_at[i] == math.inf:
                ack = self._set_offboard(i)
                if ack.accepted:
                    self._log(f"vehicle {i} rejoined: OFFBOARD")
                    del self._rejoining[i]
                elif now > t0 + REJOIN_TIMEOUT_S:
                    del self._rejoining[i]
                    self._drop(i, f"not back in OFFBOARD {REJOIN_TIMEOUT_S:g} s after it was heard again",
                               for_good=True)
        for i, _ in list(self._dropped):
            if i in self._members or i in self._given_up:
                continue
            t = self._tel(i)
            if (t is None or self.link.is_stale(i) or not t.armed or t.vtol_state is not VtolState.FW
                    or t.landed_state is not LandedState.IN_AIR):
                continue
            self._dropped = [(j, td) for j, td in self._dropped if j != i]
            self._members = sorted([*self._members, i])
            self._mode_set_at[i] = math.inf  # no mode check until OFFBOARD is asked again
            self._offboard_seen[i] = False
            others = [j for j in self._members if j != i]
            if others:  # its slot in the team's τ (Δ_k[i, j] = desired τ_k^i − τ_k^j), then the
                # surface point nearest it from there: on the branch of the team (a closed strip's τ
                # is periodic), and Gauss-Newton starts where the surface is near
                d = self.plan.guidance.formation.deltas
                self._tau[i] = [float(np.mean([self._tau[j, k] + d[k, i, j] for j in others]))
                                for k in range(d.shape[0])]
            self._project_tau([i])
            self._ctl[i].reset(t.euler_rad[0])  # its loops' memory is of before the loss
            self._muted.add(i)  # it catches up with the team, the team does not wait for it
            self._rejoining[i] = now + self.plan.offboard_lead_s
            self._log(f"vehicle {i} heard again (mode {getattr(t.mode, 'name', t.mode)}): rejoining")

    def finish(self) -> None:
        self.stage = Stage.END
        mode = self.plan.end.mode
        for i in self._members:
            self.link.stop_stream(i)
        self._t_tick = None  # guidance is over: waits no longer tick
        self._retry(f"end ({mode.name})", lambda i: self.link.set_mode(i, mode), 3)
        self._log(f"end: {mode.name} for {self._members}")

    # --------------------------------------------------------------- guidance
    def _project_tau(self, which: Sequence[int] | None = None) -> None:
        """τ ← the surface point nearest each vehicle (Gauss-Newton from the current τ): a decoupled
        field does not pull τ toward the robot, so a τ far behind the vehicle would turn it around.
        ``which``: these vehicles only (default: every member)."""
        chosen = self._members if which is None else which
        found = {i: tel for i in chosen if (tel := self._tel(i)) is not None}
        members = list(found)
        if not members:
            return
        surf = self.plan.guidance.surface
        off = np.asarray(self.plan.guidance.offset_enu, dtype=float)
        x = np.stack([self._enu(tel.position_ned_m) for tel in found.values()]) - off
        idx = np.asarray(members)
        start = self._tau[idx].copy()
        tau = start.copy()
        with np.errstate(all="ignore"):
            for _ in range(30):
                f = np.asarray(surf.f(tau))
                jac = np.asarray(surf.jacobian(tau))
                step = np.stack([np.linalg.lstsq(jac[k], x[k] - f[k], rcond=None)[0]
                                 for k in range(len(members))])
                tau = tau + step
                if not np.all(np.isfinite(tau)) or float(np.max(np.abs(step))) < 1e-6:
                    break
            # a vehicle far from the surface can send Gauss-Newton astray (the PT frame's Jacobian is
            # ill-conditioned away from it): keep the start for any that did not come nearer
            d0 = np.linalg.norm(x - np.asarray(surf.f(start)), axis=1)
            ok = np.all(np.isfinite(tau), axis=1)
            ok[ok] &= np.linalg.norm(x[ok] - np.asarray(surf.f(tau[ok])), axis=1) <= d0[ok] + 1e-9
        tau[~ok] = start[~ok]
        self._tau[idx] = tau
        kept = [members[k] for k in np.nonzero(~ok)[0]]
        note = f" (kept for {kept}: no nearer point found)" if kept else ""
        self._log(f"τ projected{'' if which is None else f' for {list(members)}'}: "
                  f"{np.round(tau, 3).tolist()}{note}")

    def _field(self) -> g.GuidingField:
        members = tuple(self._members)
        muted = tuple(sorted(i for i in self._muted if i in members))
        fld = self._fields.get((members, muted))
        if fld is None:
            fld = self._fields[(members, muted)] = self.plan.guidance.build(members, muted)
            if len(members) < self.link.n and not fld.graph.has_spanning_tree():
                self._log(f"warning: the graph of {list(members)} has no spanning tree: the coordination "
                          f"errors cannot converge (Lemma 1); every vehicle still follows the surface")
        return fld

    def _tick(self, record: bool = True) -> None:
        """Integrate τ since the last tick (link time), then send every member its new attitude target."""
        now = self.link.time_s
        h = 0.0 if self._t_tick is None else max(0.0, now - self._t_tick)
        members = tuple(self._members)
        tels = [t for t in (self._tel(i) for i in members) if t is not None]
        if len(tels) != len(members):  # a member without telemetry yet
            return
        fld = self._field()
        off = np.asarray(self.plan.guidance.offset_enu, dtype=float)
        vel = np.stack([self._enu(t.velocity_ned_m_s) for t in tels])
        # each position brought to now along its velocity: over MAVLink a position is up to a stream
        # period (and the read order) old, in-process it is of this instant (age 0)
        age = np.array([[max(0.0, now - t.time_s)] for t in tels])
        x = np.stack([self._enu(t.position_ned_m) for t in tels]) - off + age * vel
        idx = np.asarray(members)
        tau = self._tau[idx]
        subs = 0
        if h > 0:
            tau, subs = self.integrate_tau(fld, x - h * vel, vel, tau, h)
            self._tau[idx] = tau
        self._t_tick = now
        terms = fld.terms(np.concatenate([x, tau], axis=1))
        v_cmd = terms.xi_dot[:, : fld.d]
        for row, i in enumerate(members):
            if i in self._muted and float(np.max(np.abs(terms.e_c[row]))) < REJOIN_EC:
                self._muted.discard(i)
                self._log(f"vehicle {i} back in step (|e_c| < {REJOIN_EC:g}): the others hear it again")
        if self._separation is not None and fld.d == 3:
            # layered about the heights the field flies them at (their surface points), not where
            # they are: a pair caught again on its way down is not stacked higher
            v_cmd = self._separation.step(x, vel, v_cmd, members, home_z=x[:, 2] - terms.e_s[:, 2],
                                          dt=h if h > 0 else None)
            self._log_conflicts()
        winds: list[Vec3] = []
        for row, (i, t) in enumerate(zip(members, tels, strict=True)):
            roll, pitch, yaw = t.euler_rad
            wind = None
            if self.plan.wind_aware:
                if h > 0:  # kept running: the fallback is warm when the vehicle's estimate goes quiet
                    self._wind[i].step(h, t.velocity_ned_m_s, t.airspeed_m_s, pitch, yaw)
                wind = self._wind_flown(i, t)
                winds.append(wind)
            out = self._ctl[i].step(max(h, 1e-3) if h > 0 else 1.0 / self.plan.guidance_hz,
                                    tuple(v_cmd[row]),
                                    heading=yaw, roll=roll, airspeed=t.airspeed_m_s, altitude=t.altitude_m,
                                    height_rate=-t.velocity_ned_m_s[2], wind_ned=wind)
            if out.feasible == self._infeasible[i]:  # changed: say so once per episode
                self._infeasible[i] = not out.feasible
                if out.feasible:
                    self._log(f"vehicle {i}: the field's ground velocity can be flown again")
                else:
                    self._log(f"vehicle {i}: the field's ground velocity needs {out.airspeed_sp:.1f} m/s "
                              f"of airspeed, outside [FW_AIRSPD_MIN, FW_AIRSPD_MAX]: flying the limit")
            self.link.set_attitude_target(i, out.q, out.thrust)
        if record:
            tick = GuidanceTick(self.link.time_s, members, x, tau.copy(), terms.e_s, terms.e_c, v_cmd, subs,
                                np.array(winds, dtype=float) if winds else None,
                                tuple(str(self._wind_source[i]) for i in members) if winds else ())
            self._ticks.append(tick)
            if self._on_tick is not None:
                self._on_tick(tick)

    def _log_conflicts(self) -> None:
        """Each vehicle's separation layer when it gets one and when it leaves it, to the events."""
        if self._separation is None:
            return
        now = self._separation.layers
        off = self.plan.guidance.offset_enu[2]
        got = sorted(k for k in now if k not in self._layers)
        if got:
            self._log("separation: " + ", ".join(f"vehicle {k} to {now[k] + off:.0f} m" for k in got)
                      + " (closing in)")
        left = sorted(self._layers.keys() - now.keys())
        if left:
            self._log(f"separation: {left} clear, back to the field")
        self._layers = dict(now)

    def _wind_flown(self, i: int, t: Telemetry) -> Vec3:
        """The wind vehicle ``i`` is flown with: its own estimate when it reports one (PX4's WIND_COV,
        the simulated firmware's in-process), else the client's wind triangle; each change of source
        (and the first) goes to the events."""
        own = t.wind_ned_m_s
        source = "vehicle" if own is not None else "client"
        if source != self._wind_source[i]:
            if own is not None:
                self._log(f"vehicle {i}: flying with the vehicle's own wind estimate "
                          f"(now {own[0]:.1f} N, {own[1]:.1f} E m/s)")
            else:
                was = "no longer reported" if self._wind_source[i] is not None else "not reported"
                self._log(f"vehicle {i}: the vehicle's wind estimate is {was}: flying with the client's "
                          f"own (wind triangle, τ = {self._wind[i].tau_s:g} s)")
            self._wind_source[i] = source
        return own if own is not None else self._wind[i].wind_ned

    def integrate_tau(self, fld: g.GuidingField, x0: np.ndarray, vel: np.ndarray, tau: np.ndarray,
                       h: float) -> tuple[np.ndarray, int]:
        """RK4 on sub-steps over ``[t - h, t]``, x moving from ``x0`` at ``vel`` (the measured motion);
        the sub-steps the consensus bound asks, within [min_tau_substeps, max_tau_substeps]. When the
        bound asks more than the maximum, the tick is counted (``tau_substep_limit_hits``) and the first
        one is logged as a warning: τ is then integrated with ``h' · rate > 2``, past the step RK4 was
        sized for (and past its stability limit 2.78 when ``h' · rate`` > 2.78)."""
        rate = tau_consensus_rate(fld, x0, tau)
        asked = math.ceil(h * rate / 2.0)
        n_sub = min(self.plan.max_tau_substeps, max(self.plan.min_tau_substeps, asked))
        if asked > self.plan.max_tau_substeps:
            self.tau_substep_limit_hits += 1
            if self.tau_substep_limit_hits == 1:
                self._log(f"warning: τ sub-step limit hit: the consensus bound asks {asked} sub-steps of "
                          f"the {h:g}-s tick, max_tau_substeps = {self.plan.max_tau_substeps} "
                          f"(h' · rate = {h * rate / n_sub:.3g} > 2); every such tick is counted in "
                          f"tau_substep_limit_hits, this warning is not repeated")
        return rk4_tau(fld, x0, vel, tau, h, n_sub), n_sub


def tau_consensus_rate(fld: g.GuidingField, x0: np.ndarray, tau: np.ndarray) -> float:
    """A bound (1/s) on the consensus' fastest rate at ``[x0, τ]``: ``k_c · max(scale · r) · 2 · max
    in-degree`` (Gershgorin on the Laplacian). The client takes ``ceil(h · rate / 2)`` sub-steps of a
    tick ``h``, so that ``h' · rate <= 2``."""
    t0 = fld.terms(np.concatenate([x0, tau], axis=1))
    lap = fld.graph.laplacian()
    lam = 2.0 * float(np.max(np.diag(lap))) if lap.size else 0.0  # Gershgorin bound on λmax(L)
    return float(np.max(fld.kc)) * float(np.max(t0.scale * t0.r)) * lam


def rk4_tau(fld: g.GuidingField, x0: np.ndarray, vel: np.ndarray, tau: np.ndarray, h: float,
            n_sub: int) -> np.ndarray:
    """τ after ``h`` seconds of ``τ̇ = χ̂(x0 + s · vel, τ)[d:]``: classic RK4 on ``n_sub`` equal sub-steps."""
    d = fld.d

    def f(x: np.ndarray, tt: np.ndarray) -> np.ndarray:
        return fld(np.concatenate([x, tt], axis=1))[:, d:]

    return g.rk4_substeps(f, x0, vel, tau, h, n_sub)

