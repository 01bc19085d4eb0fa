"""Flight missions: a TOML description of a VTOL team flight (take-off → transition → formation under a
guiding field), validated before anything flies.

Layout (every key with its default in ``docs/missions.md``)::

    [mission]    name (required), description
    [surface]    reference ("appendix-b" | "appendix-a" | list of [x, y, z] points, ENU m), closed,
                 reference_scale, reference_rotation_deg, reference_offset_m (the reference's points
                 p → scale · Rz(rotation) · p + offset: a similar copy of any reference),
                 formation ("circle-fit" | "circle" | "points"), formation_radius, formation_samples
                 (the two circles only), formation_points (list of [f1, f2, f3] in (T, N1, N2), m;
                 "points" only: their closed Hermite fit (42), e.g. Appendix A's rectangle)
    [team]       vehicles (required), graph ("ring" | "directed-ring" | "complete"), columns,
                 spacing_m, heading_deg, layout ("grid": rows of ``columns`` along east, rows along
                 north; "formation": a glyph's picture on the ground, spacing_m per cell, its columns
                 along the heading, the first last, its first row on the left)
    [formation]  kind ("even" | "offsets" | "glyph"), d1, d2 (offsets only), rows, spacing (glyph
                 only: a bitmap whose '#' cells are the vehicles, read by
                 missions.config.kinematic.glyph_offsets as the ablation's; spacing in τ units)
    [guidance]   field, rate_hz, k, kc, v, vc (k, kc, v, vc required), singular_threshold, tau0,
                 min_substeps, max_substeps
    [flight]     altitude_m, duration_s, end ("hold" | "rtl"), project_tau
    [metrics]    settle_s, window_end_s
    [sim]        seed, wind_ned_m_s, turbulence ("none" | "milspec" | "tustin"),
                 turbulence_wind_m_s, turbulence_severity
    [log]        rate_hz
    [safety]     min_separation_m (default 8; 0 turns the vertical separation off, docs/missions.md)
    [vehicle_params]  PX4 parameters (FW_AIRSPD_TRIM = 16.0, ...; names of missions.client.VEHICLE_PARAMS)
                 that override what the vehicles answer at connect
    [faults]     optional: loss, loss_burst, latency_ms, jitter_ms, duplicate, outage, dropout, gust,
                 turbulence, sensor_noise (missions/config/faults.py; ``dngvf run --fault KEY=VALUE``)
    [planning], [[obstacle]]   optional: plan the strip around obstacles (Remark 5) before flying;
                 read by missions/config/plan.py (docs/planning.md). planning.reference, closed and
                 formation_radius must describe [surface]'s strip: the surface flown is the one planned.

Any problem raises :class:`FlightConfigError` (a :class:`~missions.config.toml.ConfigError`) naming
the file, the key and the reason; the surface is built while loading, so a bad curve fails here too.
Planning takes seconds and is not cached: :meth:`FlightMission.planned` plans on each call, so a
caller plans once and passes the :class:`PlannedFlight` on (``flown_surface(planned)``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

import guidance as g
from autopilot.modes import MAX_WIND_M_S
from autopilot.validation import is_finite_number, is_number, is_positive_number
from guidance.curves import AppendixACurve, Circle, Curve, HermiteCurve, fitted_circle
from guidance.obstacles import Box, Obstacle, Sphere, VerticalCylinder
from guidance.planning import PlanResult, plan_surface, surface_clearance
from guidance.ptframe import APPENDIX_B_POINTS, PTFrameSurface
from missions.client import VEHICLE_PARAMS, check_vehicle_params
from missions.config.faults import FaultPlan, parse_faults
from missions.config.kinds import FieldKind, GraphKind
from missions.config.kinematic import glyph_offsets
from missions.config.plan import PlanConfig, PlanConfigError, parse_plan, point3
from missions.config.toml import ConfigError, Table, load_toml
from missions.data import MISSIONS_DIR

__all__ = [
    "MISSIONS_DIR",
    "EndKind",
    "FlightConfigError",
    "FlightMission",
    "FormationCurve",
    "LayoutKind",
    "PlannedFlight",
    "SpreadKind",
    "TurbulenceKind",
    "load_flight",
    "parse_flight",
    "plan_strip",
    "resolve_mission",
]


class FlightConfigError(ConfigError):
    """A flight mission file is malformed; the message is ``file: key: reason``."""


class FormationCurve(Enum):
    """The formation curve swept along the reference: the fitted circle of Appendix B or the analytic one."""

    # Appendix B: "obtained by fitting a circle", i.e. the Hermite fit (42) of circle samples, whose
    # parameter speed ‖Ff'‖ ≈ 0.1 m matches the reference's; "circle" is the analytic one (τf in rad,
    # ‖Ff'‖ = radius), see docs/missions.md for what that does to the decoupled fields
    CIRCLE_FIT = "circle-fit"
    CIRCLE = "circle"
    POINTS = "points"  # the closed Hermite fit (42) of surface.formation_points (Appendix A's rectangle)


class SpreadKind(Enum):
    """How the team is spread over the virtual coordinates (the Δ of the formation)."""

    EVEN = "even"  # Δ1 = 0, Δ2 spreads the team evenly along the (closed) formation curve
    OFFSETS = "offsets"  # per-vehicle offsets d1, d2 (Δ_k[i, j] = d_k[i] - d_k[j])
    GLYPH = "glyph"  # a bitmap of '#' cells (the ablation's TAES), offsets by glyph_offsets


class LayoutKind(Enum):
    """Where the team stands on the ground (FlightMission.ground_positions)."""

    GRID = "grid"  # rows of team.columns along east, rows along north
    FORMATION = "formation"  # the glyph's picture on the ground (formation.kind = "glyph" only)


class EndKind(Enum):
    """What the vehicles do when the formation flight ends."""

    HOLD = "hold"
    RTL = "rtl"


class TurbulenceKind(Enum):
    """JSBSim's turbulence model for the simulated air (none by default)."""

    NONE = "none"
    MILSPEC = "milspec"
    TUSTIN = "tustin"


@dataclass(frozen=True)
class PlannedFlight:
    """The planned strip as flown.

    ``result`` is the planner's (on the analytic ``Circle(formation_radius)``); ``surface`` sweeps
    the mission's formation curve (the fitted circle: same geometry, τf in its own units) with the
    planner's reference, ``k(τr)``, ``β(τr)`` and θ0, the profiles being functions of τr only.
    ``flown_min_clearance_m`` is that surface's least clearance on a grid twice the planner's
    density in τr and τf (the fitted circle differs from the analytic one by millimetres).
    """

    result: PlanResult
    surface: PTFrameSurface
    flown_min_clearance_m: float

    def to_dict(self) -> dict[str, Any]:
        r = self.result
        return {"clear": bool(r.clear), "status": r.status, "message": r.message, "d_safe": r.d_safe,
                "iterations": r.iterations, "planned_knots": len(r.planned_knots),
                "initial_min_clearance_m": r.initial_min_clearance_m,
                "min_clearance_m": r.min_clearance_m,
                "flown_min_clearance_m": self.flown_min_clearance_m, "wall_s": r.wall_s}


@dataclass(frozen=True)
class FlightMission:
    """A validated flight mission (see the module docstring for the file layout)."""

    path: Path
    name: str
    description: str
    # surface
    reference: tuple[tuple[float, float, float], ...]  # the points flown (after the transform below)
    reference_name: str  # "appendix-b", "appendix-a" or "points"
    closed: bool
    formation_curve: FormationCurve
    formation_radius: float
    formation_samples: int
    # team
    vehicles: int
    graph: GraphKind
    columns: int
    spacing_m: float
    heading_deg: float
    # formation
    spread: SpreadKind
    d1: tuple[float, ...]
    d2: tuple[float, ...]
    # guidance
    field: FieldKind
    rate_hz: float
    k: tuple[float, float, float]
    kc: tuple[float, float]
    v: tuple[float, float]
    vc: float
    singular_threshold: float
    tau0: tuple[float, float]
    min_substeps: int
    max_substeps: int
    # flight
    altitude_m: float
    duration_s: float
    end: EndKind
    project_tau: bool
    # metrics: the window starts settle_s after the formation phase starts
    settle_s: float
    window_end_s: float | None
    # sim
    seed: int
    wind_ned_m_s: tuple[float, float, float]
    turbulence: TurbulenceKind
    turbulence_wind_m_s: float
    turbulence_severity: int
    # log
    log_rate_hz: float
    # [vehicle_params]: PX4 name → value, laid over what each vehicle answers
    vehicle_params: tuple[tuple[str, float], ...] = ()
    # [safety]: the separation kept between aircraft (m; 0: none), guidance.separation
    min_separation_m: float = 8.0
    # [planning] and [[obstacle]] (None without them): the strip is planned before flying
    plan: PlanConfig | None = None
    # [faults] (none by default): what is done to the links and the air (missions/config/faults.py)
    faults: FaultPlan = dataclasses.field(default_factory=FaultPlan)
    # [surface]: the similarity applied to the named reference's points (identity by default)
    reference_scale: float = 1.0
    reference_rotation_deg: float = 0.0
    reference_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # [surface] formation = "points": the formation curve's points in (T, N1, N2), m
    formation_points: tuple[tuple[float, float, float], ...] = ()
    # [formation] kind = "glyph": the bitmap and its spacing (τ units per cell); d1, d2 hold its offsets
    glyph_rows: tuple[str, ...] = ()
    glyph_spacing: tuple[float, float] = (0.0, 0.0)
    # [team] layout: the ground grid, or the glyph's picture on the ground
    layout: LayoutKind = LayoutKind.GRID

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        return () if self.plan is None else self.plan.obstacles

    # ------------------------------------------------------------------ derived
    def build_surface(self) -> PTFrameSurface:
        """Surface (35): the Hermite fit (42) of the reference points swept by the formation curve in
        the PT frame's (T, N1) plane (f3 = 0), scale 1, rotation 0."""
        ref = HermiteCurve.fit(np.asarray(self.reference, dtype=float), closed=self.closed)
        return PTFrameSurface(ref, self.build_formation_curve(), scale=1.0, rotation=0.0, theta0=0.0)

    def build_formation_curve(self) -> Curve:
        """The formation curve Ff: the analytic circle, the fitted one, or the closed fit (42) of
        ``formation_points``."""
        if self.formation_curve is FormationCurve.CIRCLE:
            return Circle(self.formation_radius)
        if self.formation_curve is FormationCurve.POINTS:
            return HermiteCurve.fit(np.asarray(self.formation_points, dtype=float), closed=True)
        return fitted_circle(self.formation_radius, self.formation_samples)

    def planned(self, progress: Callable[[int], None] | None = None) -> PlannedFlight | None:
        """The planned strip, None without [planning]; it plans on each call (seconds), calling
        ``progress`` with the planner's iteration count."""
        return plan_strip(self, progress)

    def flown_surface(self, planned: PlannedFlight | None = None) -> PTFrameSurface:
        """The surface the vehicles fly: ``planned``'s strip, else (planned now with [planning]) the
        mission's plan, else :meth:`build_surface`."""
        if planned is None:
            planned = self.planned()
        return self.build_surface() if planned is None else planned.surface

    def formation_period(self, surface: PTFrameSurface | None = None) -> float:
        s = surface if surface is not None else self.build_surface()
        lo, hi = s.domain_f
        return float(hi - lo)

    def build_graph(self) -> g.Graph:
        return self.graph.build(self.vehicles)

    def build_formation(self, surface: PTFrameSurface | None = None) -> g.Formation:
        n = self.vehicles
        if self.spread is SpreadKind.EVEN:
            return g.Formation.from_offsets(np.zeros(n), self.formation_period(surface) * np.arange(n) / n)
        return g.Formation.from_offsets(np.asarray(self.d1[:n]), np.asarray(self.d2[:n]))  # offsets, glyph

    def ground_positions(self) -> tuple[tuple[float, float], ...]:
        """Each vehicle's place on the ground (north, east m about the mission origin). "grid": rows of
        ``columns`` abreast along east, ``spacing_m`` apart, rows along north. "formation": the glyph's
        picture seen from above with the direction of flight to its right, laid with that direction
        along ``heading_deg``: glyph column c (the first is the last, at the origin) ``c · spacing_m``
        along the heading, row r (the first on the left) ``r · spacing_m`` to the right of it."""
        c, s = self.columns, self.spacing_m
        if self.layout is LayoutKind.GRID:
            return tuple((s * (i // c), s * (i % c)) for i in range(self.vehicles))
        # the glyph's cells back from its offsets (column c ↔ d1 = -(c - mid) s1, row r ↔ d2 = -(r - mid) s2)
        d1, d2 = np.asarray(self.d1[:self.vehicles]), np.asarray(self.d2[:self.vehicles])
        col = np.rint((np.max(self.d1) - d1) / self.glyph_spacing[0])
        row = np.rint((np.max(self.d2) - d2) / self.glyph_spacing[1])
        h = math.radians(self.heading_deg)
        ahead, right = (math.cos(h), math.sin(h)), (-math.sin(h), math.cos(h))  # (north, east)
        return tuple((float(s * (a * ahead[0] + b * right[0])), float(s * (a * ahead[1] + b * right[1])))
                     for a, b in zip(col, row, strict=True))

    def window(self) -> tuple[float, float]:
        """The metrics window in seconds of formation flight."""
        end = self.duration_s if self.window_end_s is None else min(self.window_end_s, self.duration_s)
        return (self.settle_s, end)

    def with_overrides(self, *, field: FieldKind | None = None, vehicles: int | None = None,
                       duration_s: float | None = None, seed: int | None = None,
                       wind_ned_m_s: tuple[float, float, float] | None = None,
                       faults: Sequence[str] | None = None) -> FlightMission:
        """The mission with command-line overrides, validated as the file is (key ``--option``;
        ``faults``: the ``--fault KEY=VALUE`` flags, laid over [faults] key by key)."""
        m = self
        if field is not None:
            if not isinstance(field, FieldKind):
                raise FlightConfigError(self.path, "--field", f"expected a FieldKind, got {field!r}")
            m = replace(m, field=field)
        if vehicles is not None:
            bad = isinstance(vehicles, bool) or not isinstance(vehicles, int)
            if bad or not 1 <= vehicles <= self.vehicles:
                raise FlightConfigError(self.path, "--vehicles",
                                        f"must be an integer in [1, {self.vehicles}], got {vehicles!r}")
            m = replace(m, vehicles=vehicles)  # the first N; an even spread re-spreads over N
            for key, v in m.faults.vehicles():
                if v >= vehicles:
                    raise FlightConfigError(self.path, "--vehicles", f"faults.{key} names vehicle {v}, "
                                            f"not among the first {vehicles}")
        if duration_s is not None:
            if not is_positive_number(duration_s):
                raise FlightConfigError(self.path, "--duration", f"must be > 0, got {duration_s!r}")
            m = replace(m, duration_s=float(duration_s))
            if m.settle_s >= m.duration_s:
                # a short flight keeps a window: its second half
                m = replace(m, settle_s=0.5 * m.duration_s)
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
                raise FlightConfigError(self.path, "--seed", f"must be an integer >= 0, got {seed!r}")
            m = replace(m, seed=seed)
        if wind_ned_m_s is not None:
            w = tuple(float(x) for x in wind_ned_m_s)
            if len(w) != 3 or not all(math.isfinite(x) and abs(x) <= MAX_WIND_M_S for x in w):
                raise FlightConfigError(self.path, "--wind", f"expected 3 finite numbers of at most "
                                        f"{MAX_WIND_M_S:g} m/s each, got {wind_ned_m_s!r}")
            m = replace(m, wind_ned_m_s=w)
        if faults:
            m = replace(m, faults=m.faults.with_flags(self.path, faults, vehicles=m.vehicles,
                                                      error=FlightConfigError))
            _check_turbulence(m, "--fault turbulence")
        return m

    def to_dict(self) -> dict[str, Any]:
        """The resolved mission as TOML-shaped tables (what :func:`parse_flight` reads back)."""
        named = self.reference_name in ("appendix-a", "appendix-b")
        surface: dict[str, Any] = {
            # a point list is written as flown, so its transform is the identity
            "reference": self.reference_name if named else [list(p) for p in self.reference],
            "closed": self.closed, "formation": self.formation_curve.value}
        if named:
            surface.update(reference_scale=self.reference_scale,
                           reference_rotation_deg=self.reference_rotation_deg,
                           reference_offset_m=list(self.reference_offset_m))
        if self.formation_curve is FormationCurve.POINTS:
            surface["formation_points"] = [list(p) for p in self.formation_points]
        else:
            surface.update(formation_radius=self.formation_radius, formation_samples=self.formation_samples)
        n = self.vehicles
        if self.spread is SpreadKind.EVEN:
            formation: dict[str, Any] = {"kind": "even"}
        elif self.spread is SpreadKind.GLYPH and len(self.d1) == n:
            formation = {"kind": "glyph", "rows": list(self.glyph_rows), "spacing": list(self.glyph_spacing)}
        else:  # offsets, or the first N of a glyph (--vehicles N): its offsets as flown
            formation = {"kind": "offsets", "d1": list(self.d1[:n]), "d2": list(self.d2[:n])}
        return {
            "mission": {"name": self.name, "description": self.description},
            "surface": surface,
            "team": {"vehicles": self.vehicles, "graph": self.graph.value, "columns": self.columns,
                     "spacing_m": self.spacing_m, "heading_deg": self.heading_deg,
                     **({} if self.layout is LayoutKind.GRID else {"layout": self.layout.value})},
            "formation": formation,
            "guidance": {"field": self.field.value, "rate_hz": self.rate_hz, "k": list(self.k),
                         "kc": list(self.kc), "v": list(self.v), "vc": self.vc,
                         "singular_threshold": self.singular_threshold, "tau0": list(self.tau0),
                         "min_substeps": self.min_substeps, "max_substeps": self.max_substeps},
            "flight": {"altitude_m": self.altitude_m, "duration_s": self.duration_s,
                       "end": self.end.value, "project_tau": self.project_tau},
            "metrics": {"settle_s": self.settle_s,
                        **({} if self.window_end_s is None else {"window_end_s": self.window_end_s})},
            "sim": {"seed": self.seed, "wind_ned_m_s": list(self.wind_ned_m_s),
                    "turbulence": self.turbulence.value, "turbulence_wind_m_s": self.turbulence_wind_m_s,
                    "turbulence_severity": self.turbulence_severity},
            "log": {"rate_hz": self.log_rate_hz},
            "safety": {"min_separation_m": self.min_separation_m},
            **({"vehicle_params": dict(self.vehicle_params)} if self.vehicle_params else {}),
            **({"faults": self.faults.to_dict()} if self.faults.any else {}),
            **({} if self.plan is None else _plan_tables(self.plan)),
        }


def _check_turbulence(mission: FlightMission, key: str) -> None:
    """[faults] turbulence names the model by level: refused beside [sim]'s own turbulence."""
    if mission.faults.turbulence is not None and mission.turbulence is not TurbulenceKind.NONE:
        raise FlightConfigError(mission.path, key, f"sets the turbulence by level "
                               f"({mission.faults.turbulence.value}), but sim.turbulence = "
                               f"{mission.turbulence.value!r} sets it too: give one of them")


def plan_strip(mission: FlightMission, progress: Callable[[int], None] | None = None) -> PlannedFlight | None:
    """Plan the strip of a mission with [planning] around its obstacles (Remark 5), None without one;
    it takes seconds, so callers plan once and pass the result on (``progress``: as plan_surface's)."""
    plan = mission.plan
    if plan is None:
        return None
    st = plan.settings
    ref = plan.build_reference()
    res = plan_surface(ref, plan.build_formation(), plan.obstacles, st, progress=progress)
    radius, samples = mission.formation_radius, mission.formation_samples
    form: Curve = (Circle(radius) if mission.formation_curve is FormationCurve.CIRCLE
                   else fitted_circle(radius, samples))
    surface = PTFrameSurface(ref, form, scale=res.scale, rotation=res.rotation,
                             theta0=st.theta0, k_min=st.k_min)
    flown = math.inf
    if plan.obstacles:
        a, b = surface.domain_r
        fa, fb = surface.domain_f
        tr = np.linspace(a, b, 2 * res.n_tau_r, endpoint=not surface.closed_r)
        tf = np.linspace(fa, fb, 2 * res.n_tau_f, endpoint=not surface.closed_f)
        flown = float(surface_clearance(surface, plan.obstacles, tr, tf).min())
    return PlannedFlight(res, surface, flown)


def _plan_tables(plan: PlanConfig) -> dict[str, Any]:
    """[planning] and [[obstacle]] as TOML-shaped tables (what :func:`parse_plan` reads back)."""
    st = plan.settings
    planning = {"reference": [list(p) for p in plan.reference_points], "closed": plan.closed,
                "formation_radius": plan.formation_radius, "d_safe": st.d_safe, "k_min": st.k_min,
                "k_max": st.k_max, "beta_max_deg": math.degrees(st.beta_max), "spacing_m": st.spacing_m,
                "n_tau_f": st.n_tau_f, "transition_m": st.transition_m, "window_m": st.window_m,
                "margin_m": st.margin_m, "k_slack": st.k_slack, "max_iterations": st.max_iterations,
                "theta0_deg": math.degrees(st.theta0)}
    obstacles: list[dict[str, Any]] = []
    for o in plan.obstacles:
        if isinstance(o, Sphere):
            obstacles.append({"kind": "sphere", "name": o.name, "center": list(o.center), "radius": o.radius})
        elif isinstance(o, VerticalCylinder):
            obstacles.append({"kind": "cylinder", "name": o.name, "center": list(o.center_xy),
                              "radius": o.radius, "z_max": o.z_max, "z_min": o.z_min})
        elif isinstance(o, Box):
            obstacles.append({"kind": "box", "name": o.name, "lo": list(o.lo), "hi": list(o.hi)})
    return {"planning": planning, "obstacle": obstacles}


#: Appendix A's reference samples (n = 100, ω = 2π(i − 1)/n, z = 10 m), as guidance.ptframe.appendix_a_surface
APPENDIX_A_POINTS = AppendixACurve()(2.0 * np.pi * np.arange(100) / 100)


def similar(points: np.ndarray, scale: float, rotation_deg: float,
            offset: Sequence[float]) -> np.ndarray:
    """``points`` (n, 3) → ``scale · Rz(rotation) · p + offset``: rotated about the vertical axis through
    the origin (counter-clockwise seen from above, ENU), scaled about the origin, translated."""
    a = math.radians(rotation_deg)
    c, s = math.cos(a), math.sin(a)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return scale * np.asarray(points, dtype=float) @ rz.T + np.asarray(offset, dtype=float)


def _formation_points(st: Table) -> tuple[tuple[float, float, float], ...]:
    """surface.formation_points: at least three finite [f1, f2, f3] whose closed fit (42) exists."""
    raw = st.raw("formation_points")
    ok = (isinstance(raw, list) and len(raw) >= 3
          and all(isinstance(r, list) and len(r) == 3 and all(is_finite_number(x) for x in r) for r in raw))
    if not ok:
        raise st.error("formation_points", f"expected a list of at least three finite [f1, f2, f3] points "
                       f"(m, in the frame's T, N1, N2), got {raw!r}")
    arr = np.asarray(raw, dtype=float)
    try:
        HermiteCurve.fit(arr, closed=True)
    except (ValueError, TypeError) as exc:
        raise st.error("formation_points", f"cannot fit the closed formation curve: {exc}") from exc
    return tuple(point3(r) for r in arr)


def _parse_planning(data: dict[str, Any], p: Path, reference: tuple[tuple[float, float, float], ...],
                    closed: bool, radius: float) -> PlanConfig | None:
    """The optional [planning]/[[obstacle]] tables, read by missions/config/plan.py; they must plan
    the strip of [surface] (same points, closure and radius), else the plan would not be what flies."""
    if "planning" not in data and "obstacle" not in data:
        return None
    sub: dict[str, Any] = {k: data[k] for k in ("mission", "planning", "obstacle") if k in data}
    try:
        plan = parse_plan(sub, p)
    except PlanConfigError as exc:  # one error type for flight files, same file/key/reason
        raise FlightConfigError(p, exc.key, exc.reason) from None
    pts = np.asarray(plan.reference_points)
    if pts.shape != np.asarray(reference).shape or not np.allclose(pts, reference, rtol=0.0, atol=1e-9):
        raise FlightConfigError(p, "planning.reference", "must be surface.reference's points (the surface "
                                "flown is the one planned); write them as a list of [x, y, z]")
    if plan.closed != closed:
        raise FlightConfigError(p, "planning.closed", f"must equal surface.closed = {str(closed).lower()} "
                                "(the surface flown is the one planned)")
    if plan.formation_radius != radius:
        raise FlightConfigError(p, "planning.formation_radius",
                                f"must equal surface.formation_radius = {radius:g}, got "
                                f"{plan.formation_radius:g}")
    return plan


# -- reading -------------------------------------------------------------------------------------


def resolve_mission(name: str | Path) -> Path:
    """A path as given, else the bundled ``missions/data/<name>.toml``."""
    p = Path(name)
    if p.exists() or p.suffix:
        return p
    return MISSIONS_DIR / f"{name}.toml"


def load_flight(path: str | Path) -> FlightMission:
    """Read and validate the flight mission at ``path``; raises :class:`FlightConfigError`."""
    p = Path(path)
    return parse_flight(load_toml(p, FlightConfigError), p)


def parse_flight(data: dict[str, Any], path: Path | str = "<mission>") -> FlightMission:
    """Validate an already parsed TOML document (``path`` is used in messages only)."""
    p = Path(path)
    if not isinstance(data, dict):
        raise FlightConfigError(p, "(file)", "expected TOML tables")
    top = Table(p, "", data, FlightConfigError)

    mt = top.table("mission")
    name = mt.string("name")
    if not name.strip():
        raise mt.error("name", "must not be empty")
    description = mt.string("description", "")
    mt.done()

    st = top.table("surface", {})
    ref_raw = st.raw("reference", "appendix-b")
    if ref_raw == "appendix-b":
        raw_ref = np.asarray(APPENDIX_B_POINTS, dtype=float)
        ref_name = "appendix-b"
    elif ref_raw == "appendix-a":
        raw_ref = APPENDIX_A_POINTS
        ref_name = "appendix-a"
    else:
        def numeric(row: object) -> bool:
            return isinstance(row, list) and all(is_number(x) for x in row)

        if not isinstance(ref_raw, list) or not all(numeric(row) for row in ref_raw):
            raise st.error("reference", f"expected \"appendix-b\", \"appendix-a\" or a list of [x, y, z] "
                           f"points (numbers), got {ref_raw!r}")
        try:
            arr = np.asarray(ref_raw, dtype=float)
        except ValueError:  # ragged rows
            raise st.error("reference", f"expected a list of [x, y, z] points, got {ref_raw!r}") from None
        if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 2 or not np.all(np.isfinite(arr)):
            raise st.error("reference", f"expected a list of at least two finite [x, y, z] points, "
                           f"got shape {arr.shape}")
        raw_ref = arr
        ref_name = "points"
    closed = st.boolean("closed", False)
    if ref_name == "appendix-a" and not closed:
        raise st.error("closed", "must be true with reference = \"appendix-a\" (a closed curve: its 100 "
                       "samples ring the origin)")
    ref_scale = st.number("reference_scale", 1.0, positive=True)
    ref_rot = st.number("reference_rotation_deg", 0.0)
    ref_off = st.vector("reference_offset_m", [0.0, 0.0, 0.0], length=3)
    reference = tuple(point3(row) for row in similar(raw_ref, ref_scale, ref_rot, ref_off))
    formation_curve = st.choice("formation", FormationCurve, FormationCurve.CIRCLE_FIT)
    form_points: tuple[tuple[float, float, float], ...] = ()
    if formation_curve is FormationCurve.POINTS:
        for key in ("formation_radius", "formation_samples"):
            if st.has(key):
                raise st.error(key, "only with formation = \"circle-fit\" or \"circle\" (\"points\" "
                               "fits surface.formation_points)")
        radius, samples = 30.0, 100  # unused: the defaults, so that the mission compares equal
        form_points = _formation_points(st)
    else:
        if st.has("formation_points"):
            raise st.error("formation_points", f"only with formation = \"points\", got formation = "
                           f"{formation_curve.value!r}")
        radius = st.number("formation_radius", 30.0, positive=True)
        samples = st.integer("formation_samples", 100, minimum=3)
    st.done()

    tt = top.table("team")
    vehicles = tt.integer("vehicles", minimum=1)
    graph = tt.choice("graph", GraphKind, GraphKind.RING)
    columns = tt.integer("columns", 4, minimum=1)
    spacing = tt.number("spacing_m", 15.0, positive=True)
    heading = tt.number("heading_deg", 0.0)
    layout = tt.choice("layout", LayoutKind, LayoutKind.GRID)
    tt.done()

    ft = top.table("formation", {})
    spread = ft.choice("kind", SpreadKind, SpreadKind.EVEN)
    d1: tuple[float, ...] = ()
    d2: tuple[float, ...] = ()
    glyph_rows: tuple[str, ...] = ()
    glyph_spacing: tuple[float, float] = (0.0, 0.0)
    if spread is SpreadKind.OFFSETS:
        d1 = ft.vector("d1", length=vehicles, fill=True)
        d2 = ft.vector("d2", length=vehicles, fill=True)
    elif spread is SpreadKind.GLYPH:
        rows = ft.raw("rows")
        if not isinstance(rows, list) or not rows or not all(isinstance(r, str) for r in rows):
            raise ft.error("rows", f"expected a non-empty list of strings ('#' = a vehicle), got {rows!r}")
        glyph_rows = tuple(rows)
        glyph_spacing = ft.vector("spacing", length=2, positive=True, fill=True)
        o1, o2 = glyph_offsets(list(glyph_rows), glyph_spacing)
        if o1.size != vehicles:
            raise ft.error("rows", f"the glyph has {o1.size} '#' cells but team.vehicles = {vehicles}")
        d1, d2 = tuple(float(x) for x in o1), tuple(float(x) for x in o2)
    if layout is LayoutKind.FORMATION and spread is not SpreadKind.GLYPH:
        raise tt.error("layout", f"\"formation\" needs formation.kind = \"glyph\", got {spread.value!r}")
    ft.done()

    gt = top.table("guidance")
    field = gt.choice("field", FieldKind, FieldKind.DNGVF)
    rate = gt.number("rate_hz", 5.0, positive=True)
    k = gt.vector("k", length=3, positive=True, fill=True)
    kc = gt.vector("kc", length=2, positive=True, fill=True)
    v = gt.vector("v", length=2, fill=True)
    if not any(v):
        raise gt.error("v", "must not be all zero (the propagation term would vanish)")
    vc = gt.number("vc", positive=True)
    eps = gt.number("singular_threshold", 0.1, positive=True)
    if not eps < 1:
        raise gt.error("singular_threshold", f"must be in (0, 1), got {eps}")
    tau0 = gt.vector("tau0", [0.0, 0.0], length=2, fill=True)
    min_sub = gt.integer("min_substeps", 2, minimum=1)
    max_sub = gt.integer("max_substeps", 400, minimum=1)
    if max_sub < min_sub:
        raise gt.error("max_substeps", f"must be >= min_substeps = {min_sub}, got {max_sub}")
    gt.done()

    fl = top.table("flight", {})
    altitude = fl.number("altitude_m", 80.0, positive=True)
    duration = fl.number("duration_s", 400.0, positive=True)
    end = fl.choice("end", EndKind, EndKind.HOLD)
    project_tau = fl.boolean("project_tau", False)
    fl.done()

    me = top.table("metrics", {})
    settle = me.number("settle_s", 50.0, nonneg=True)
    if settle >= duration:
        raise me.error("settle_s", f"must be < flight.duration_s = {duration}, got {settle}")
    wend: float | None = None
    if me.has("window_end_s"):
        wend = me.number("window_end_s", positive=True)
        if not settle < wend:
            raise me.error("window_end_s", f"must be > settle_s = {settle}, got {wend}")
    me.done()

    si = top.table("sim", {})
    seed = si.integer("seed", 0, minimum=0)
    wind = si.vector("wind_ned_m_s", [0.0, 0.0, 0.0], length=3, fill=True)
    if any(abs(x) > MAX_WIND_M_S for x in wind):
        raise si.error("wind_ned_m_s", f"each component must be within ±{MAX_WIND_M_S:g} m/s, got {wind}")
    turb = si.choice("turbulence", TurbulenceKind, TurbulenceKind.NONE)
    turb_wind = si.number("turbulence_wind_m_s", 0.0, nonneg=True)
    turb_sev = si.integer("turbulence_severity", 0, minimum=0)
    if turb_sev > 7:
        raise si.error("turbulence_severity", f"must be within [0, 7], got {turb_sev}")
    si.done()

    lg = top.table("log", {})
    log_rate = lg.number("rate_hz", 5.0, positive=True)
    lg.done()

    sa = top.table("safety", {})
    min_sep = sa.number("min_separation_m", 8.0, nonneg=True)
    if 0.0 < min_sep < 2.0:  # our quadplane's span is 2.0 m (sim/aircraft/quadplane)
        raise sa.error("min_separation_m", f"must be 0 (off) or at least the 2-m span, got {min_sep}")
    sa.done()

    vp = top.table("vehicle_params", {})
    vp.check_keys(VEHICLE_PARAMS)
    vehicle_params = tuple((name, vp.number(name)) for name in VEHICLE_PARAMS if vp.has(name))
    try:
        check_vehicle_params(dict(vehicle_params))
    except ValueError as exc:
        raise FlightConfigError(p, "vehicle_params", f"out of range with the airframe's other values: "
                                f"{exc}") from exc
    vp.done()
    faults = parse_faults(top.table("faults", {}), vehicles=vehicles)
    top.ignore("planning", "obstacle")  # read by _parse_planning below
    top.done()
    plan = _parse_planning(data, p, reference, closed, radius)
    if plan is not None and formation_curve is FormationCurve.POINTS:
        raise FlightConfigError(p, "planning", "needs surface.formation = \"circle-fit\" or \"circle\" "
                                "(the planner sweeps the circle of surface.formation_radius)")

    mission = FlightMission(
        path=p, name=name, description=description, reference=reference,
        reference_name=ref_name, closed=closed, formation_curve=formation_curve,
        formation_radius=radius, formation_samples=samples, vehicles=vehicles, graph=graph,
        columns=columns, spacing_m=spacing, heading_deg=heading, spread=spread, d1=d1, d2=d2,
        field=field, rate_hz=rate, k=k, kc=kc, v=v, vc=vc, singular_threshold=eps,
        tau0=tau0, min_substeps=min_sub, max_substeps=max_sub, altitude_m=altitude,
        duration_s=duration, end=end, project_tau=project_tau, settle_s=settle, window_end_s=wend,
        seed=seed, wind_ned_m_s=wind, turbulence=turb, turbulence_wind_m_s=turb_wind,
        turbulence_severity=turb_sev, log_rate_hz=log_rate, vehicle_params=vehicle_params, plan=plan,
        faults=faults,
        min_separation_m=min_sep, reference_scale=ref_scale, reference_rotation_deg=ref_rot,
        reference_offset_m=ref_off, formation_points=form_points, glyph_rows=glyph_rows,
        glyph_spacing=glyph_spacing, layout=layout,
    )
    _check_turbulence(mission, "faults.turbulence")
    try:
        surface = mission.build_surface()
    except (ValueError, TypeError) as exc:  # guidance errors subclass these
        raise FlightConfigError(p, "surface.reference", f"cannot build the surface: {exc}") from exc
    if spread is SpreadKind.EVEN and not surface.closed_f:
        raise FlightConfigError(p, "formation.kind", "\"even\" needs a closed formation curve")
    try:
        g.make_field(field.value, surface=surface, graph=mission.build_graph(),
                     formation=mission.build_formation(surface), k=k, kc=kc, v=v, vc=vc,
                     singular_threshold=eps)
    except (ValueError, TypeError) as exc:
        raise FlightConfigError(p, "guidance", f"cannot build the field: {exc}") from exc
    return mission
