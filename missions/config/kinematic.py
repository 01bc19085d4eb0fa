"""The kinematic mission schema: a TOML description of one kinematic experiment, checked before it runs.

Layout (every table and key is listed in ``docs/kinematic.md``)::

    [mission]    name, description, duration [s], window = [a, b] [s], fields = ["gvf", ...]
    [guidance]   dt [s], scheme ("hold-velocity" | "hold-field"), integrator ("exponential" |
                 "rk4"), substeps
    [surface]    kind ("circle" | "cylinder" | "torus" | "plane" | "appendix-a") and its sizes
    [team]       robots, graph ("ring" | "directed-ring" | "complete")
    [gains]      k, kc, vc, singular_threshold, normalize
    [initial]    seed, tau, tau_spread, position_spread
    [[phase]]    start [s], v, and a [phase.formation] table (kind "zeros" | "uniform" | "circle" |
                 "offsets" | "glyph" | "matrices")

Any problem (unknown key, wrong type, a Δ that violates (4a)-(4c), a non-positive gain, ...) raises
:class:`MissionConfigError` naming the file, the key and the reason.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

import guidance as g
from guidance.kinematic import Scheme, TauIntegrator
from missions.config.kinds import FieldKind, GraphKind
from missions.config.toml import ConfigError, Table, load_toml, type_name

__all__ = [
    "MAX_RECORD_BYTES",
    "FormationKind",
    "Gains",
    "Initial",
    "MissionConfig",
    "MissionConfigError",
    "PhaseSpec",
    "SurfaceKind",
    "SurfaceSpec",
    "glyph_offsets",
    "load_mission",
    "parse_mission",
]

#: largest record (bytes) a mission may ask the runner for: it keeps every guidance instant
MAX_RECORD_BYTES = 4e9


class MissionConfigError(ConfigError):
    """A kinematic mission file is malformed; the message is ``file: key: reason``."""


class SurfaceKind(Enum):
    """The surface (or path, m = 1) the team is guided along, by its ``[surface] kind``."""

    CIRCLE = "circle"  # the path of Sec. III.A (m = 1)
    CYLINDER = "cylinder"
    TORUS = "torus"
    PLANE = "plane"
    APPENDIX_A = "appendix-a"  # the ablation's PT-frame surface


class FormationKind(Enum):
    """How a ``[phase.formation]`` table gives the desired differences Δ."""

    ZEROS = "zeros"  # all Δ = 0
    UNIFORM = "uniform"  # robots evenly over `span` of one virtual coordinate
    CIRCLE = "circle"  # offsets on an ellipse in the (τ1, τ2) plane
    OFFSETS = "offsets"  # per-robot offsets d1, d2 (Δ_k[i, j] = d_k[i] - d_k[j])
    GLYPH = "glyph"  # a bitmap: '#' cells are robots, columns along τ1, rows along τ2
    MATRICES = "matrices"  # the Δ matrices themselves


@dataclass(frozen=True)
class SurfaceSpec:
    """A surface kind and its sizes as read, built on demand (the Appendix A one is costly)."""

    kind: SurfaceKind
    params: tuple[tuple[str, Any], ...]

    @property
    def m(self) -> int:
        return 1 if self.kind is SurfaceKind.CIRCLE else 2

    @property
    def d(self) -> int:
        return 2 if self.kind is SurfaceKind.CIRCLE else 3

    def build(self) -> g.Surface:
        p = dict(self.params)
        if self.kind is SurfaceKind.CIRCLE:
            return g.CirclePath(**p)
        if self.kind is SurfaceKind.CYLINDER:
            return g.Cylinder(**p)
        if self.kind is SurfaceKind.TORUS:
            return g.Torus(**p)
        if self.kind is SurfaceKind.PLANE:
            return g.Plane(**p)
        from guidance.ptframe import appendix_a_surface  # built on demand (another module's job)

        return appendix_a_surface(**p)


@dataclass(frozen=True)
class Gains:
    """The field's gains: k (d,), kc (m,), the speed vc [m/s], the singularity threshold ε."""

    k: tuple[float, ...]
    kc: tuple[float, ...]
    vc: float
    singular_threshold: float
    normalize: bool


@dataclass(frozen=True)
class Initial:
    """Where the robots start: a seed, the virtual coordinates τ0 (m,) and the spreads."""

    seed: int
    tau: tuple[float, ...]
    tau_spread: float
    position_spread: float


@dataclass(frozen=True)
class PhaseSpec:
    """One ``[[phase]]``: from ``start`` [s] on, propagation ``v`` (m,) and this formation."""

    start: float
    v: tuple[float, ...]
    formation_kind: FormationKind
    formation: g.Formation
    label: str


@dataclass(frozen=True)
class MissionConfig:
    """A validated kinematic mission (see the module docstring for the file layout)."""

    path: Path
    name: str
    description: str
    duration: float
    window: tuple[float, float]
    fields: tuple[FieldKind, ...]
    dt: float
    scheme: Scheme
    integrator: TauIntegrator
    substeps: int
    surface: SurfaceSpec
    robots: int
    graph: GraphKind
    gains: Gains
    initial: Initial
    phases: tuple[PhaseSpec, ...]

    def build_graph(self) -> g.Graph:
        return self.graph.build(self.robots)


# -- reading -------------------------------------------------------------------------------------


_SURFACE_KEYS: dict[SurfaceKind, tuple[str, ...]] = {
    SurfaceKind.CIRCLE: ("radius", "rate"),
    SurfaceKind.CYLINDER: ("radius",),
    SurfaceKind.TORUS: ("major_radius", "minor_radius"),
    SurfaceKind.PLANE: ("origin", "u", "w"),
    SurfaceKind.APPENDIX_A: ("samples",),
}


def load_mission(path: str | Path) -> MissionConfig:
    """Read and validate the mission file at ``path``; raises :class:`MissionConfigError`."""
    p = Path(path)
    return parse_mission(load_toml(p, MissionConfigError), p)


def parse_mission(data: dict[str, Any], path: Path | str = "<mission>") -> MissionConfig:
    """Validate an already parsed TOML document (``path`` is used in messages only)."""
    p = Path(path)
    top = Table(p, "", data, MissionConfigError)

    mission = top.table("mission")
    name = mission.string("name")
    description = mission.string("description", "")
    duration = mission.number("duration", positive=True)
    window = mission.vector("window", [0.5 * duration, duration], length=2, fill=True)
    if not (0 <= window[0] < window[1] <= duration):
        raise mission.error("window", f"must satisfy 0 <= a < b <= duration ({duration}),"
                            f" got {list(window)}")
    fields_raw = mission.raw("fields", [f.value for f in FieldKind])
    if not isinstance(fields_raw, list) or not fields_raw:
        raise mission.error("fields", f"expected a non-empty list of field names, got {fields_raw!r}")
    fields = []
    for i, item in enumerate(fields_raw):
        try:
            fields.append(FieldKind(item))
        except ValueError:
            allowed = ", ".join(repr(f.value) for f in FieldKind)
            raise mission.error(f"fields[{i}]", f"unknown field {item!r}; expected one of"
                                f" {allowed}") from None
    mission.done()

    guidance = top.table("guidance", {})
    dt = guidance.number("dt", 0.1, positive=True)
    scheme = guidance.choice("scheme", Scheme, Scheme.HOLD_VELOCITY)
    integrator = guidance.choice("integrator", TauIntegrator, TauIntegrator.EXPONENTIAL)
    substeps = guidance.integer("substeps", 2, minimum=1)
    guidance.done()
    if abs(round(duration / dt) * dt - duration) > 1e-9 * duration:
        raise mission.error("duration", f"{duration} is not a multiple of guidance.dt = {dt}")

    surface = _surface(top.table("surface"))
    m = surface.m

    team = top.table("team")
    robots = team.integer("robots", minimum=1)
    graph = team.choice("graph", GraphKind, GraphKind.RING)
    team.done()
    # the runner records 3 (d + m) + 2 numbers per robot and guidance instant
    record = (duration / dt + 1) * robots * (3 * (surface.d + m) + 2) * 8
    if record > MAX_RECORD_BYTES:
        raise guidance.error("dt", f"{dt} s over mission.duration = {duration} s for {robots} robots"
                             f" would record {record / 1e9:.3g} GB of states; at most"
                             f" {MAX_RECORD_BYTES / 1e9:g} GB")

    gains_t = top.table("gains")
    gains = Gains(
        k=gains_t.vector("k", length=surface.d, positive=True, fill=True),
        kc=gains_t.vector("kc", length=m, positive=True, fill=True),
        vc=gains_t.number("vc", positive=True),
        singular_threshold=gains_t.number("singular_threshold", 0.1, positive=True),
        normalize=gains_t.boolean("normalize", True),
    )
    if not gains.singular_threshold < 1:
        raise gains_t.error("singular_threshold", f"must be in (0, 1), got {gains.singular_threshold}")
    gains_t.done()
    if not gains.normalize:
        bad = [f.value for f in fields if f in (FieldKind.NGVF, FieldKind.DNGVF)]
        if bad:
            raise gains_t.error("normalize", f"false applies to gvf and dgvf only; mission.fields"
                                f" also names {bad}")

    init_t = top.table("initial", {})
    initial = Initial(
        seed=init_t.integer("seed", 0, minimum=0),
        tau=init_t.vector("tau", [0.0] * m, length=m, fill=True),
        tau_spread=init_t.number("tau_spread", 0.0, nonneg=True),
        position_spread=init_t.number("position_spread", 0.0, nonneg=True),
    )
    init_t.done()

    phases: list[PhaseSpec] = []
    for i, pt in enumerate(top.tables("phase", nonempty=True)):
        start = pt.number("start", 0.0 if i == 0 else ..., nonneg=True)
        if i == 0 and start != 0:
            raise pt.error("start", f"the first phase must start at 0, got {start}")
        if i > 0 and not start > phases[-1].start:
            raise pt.error("start", f"must be after phase[{i - 1}].start = {phases[-1].start}")
        if start >= duration:
            raise pt.error("start", f"must be before mission.duration = {duration}, got {start}")
        q = start / dt
        if abs(q - round(q)) > 1e-9 * max(1.0, q):
            raise pt.error("start", f"must be a multiple of guidance.dt = {dt}, got {start}")
        v = pt.vector("v", length=m, fill=True)
        if not any(v):
            raise pt.error("v", "must not be all zero (the propagation term would vanish)")
        label = pt.string("label", f"phase {i + 1}")
        kind, formation = _formation(pt.table("formation"), robots, m)
        pt.done()
        phases.append(PhaseSpec(start, v, kind, formation, label))
    top.done()

    return MissionConfig(
        path=p, name=name, description=description, duration=duration, window=window,
        fields=tuple(fields), dt=dt, scheme=scheme, integrator=integrator, substeps=substeps,
        surface=surface, robots=robots, graph=graph, gains=gains, initial=initial,
        phases=tuple(phases),
    )


def _surface(t: Table) -> SurfaceSpec:
    kind = t.choice("kind", SurfaceKind)
    params: list[tuple[str, Any]] = []
    for key in _SURFACE_KEYS[kind]:
        if not t.has(key):
            t.ignore(key)
            continue
        if kind is SurfaceKind.PLANE:
            params.append((key, t.vector(key, length=3, fill=True)))
        elif kind is SurfaceKind.APPENDIX_A:
            params.append(("n", t.integer(key, minimum=3)))
        else:
            params.append((key, t.number(key, positive=True)))
    t.done()
    spec = SurfaceSpec(kind, tuple(params))
    if kind is not SurfaceKind.APPENDIX_A:
        try:
            spec.build()
        except (ValueError, TypeError) as exc:
            raise t.error("kind", f"invalid {kind.value} surface: {exc}") from exc
    return spec


def _formation(t: Table, n: int, m: int) -> tuple[FormationKind, g.Formation]:
    kind = t.choice("kind", FormationKind)
    build: Callable[[], g.Formation]
    if kind is FormationKind.ZEROS:
        def build() -> g.Formation:
            return g.Formation.zeros(n, m)
    elif kind is FormationKind.UNIFORM:
        coord = t.integer("coordinate", minimum=1)
        if coord > m:
            raise t.error("coordinate", f"must be 1..{m} for this surface, got {coord}")
        span = t.number("span", positive=True)
        offsets = [np.zeros(n) for _ in range(m)]
        offsets[coord - 1] = np.arange(n) * span / n

        def build() -> g.Formation:
            return g.Formation.from_offsets(*offsets)
    elif kind is FormationKind.CIRCLE:
        if m != 2:
            raise t.error("kind", "a circular formation needs two virtual coordinates")
        radius = t.vector("radius", length=2, positive=True, fill=True)
        ang = 2 * np.pi * np.arange(n) / n

        def build() -> g.Formation:
            return g.Formation.from_offsets(radius[0] * np.cos(ang), radius[1] * np.sin(ang))
    elif kind is FormationKind.OFFSETS:
        vecs = [np.array(t.vector(f"d{k + 1}", length=n, fill=True)) for k in range(m)]

        def build() -> g.Formation:
            return g.Formation.from_offsets(*vecs)
    elif kind is FormationKind.GLYPH:
        if m != 2:
            raise t.error("kind", "a glyph formation needs two virtual coordinates")
        rows = t.raw("rows")
        if not isinstance(rows, list) or not rows or not all(isinstance(r, str) for r in rows):
            raise t.error("rows", f"expected a list of strings, got {type_name(rows)}")
        spacing = t.vector("spacing", length=2, positive=True, fill=True)
        d1, d2 = glyph_offsets(rows, spacing)
        if d1.size != n:
            raise t.error("rows", f"the glyph has {d1.size} '#' cells but team.robots = {n}")

        def build() -> g.Formation:
            return g.Formation.from_offsets(d1, d2)
    else:
        mats = []
        for k in range(m):
            key = f"delta{k + 1}"
            raw = t.raw(key)
            try:
                arr = np.asarray(raw, dtype=float)
            except (TypeError, ValueError):
                raise t.error(key, "expected a matrix of numbers (a list of lists)") from None
            if arr.shape != (n, n):
                raise t.error(key, f"expected shape ({n}, {n}) for team.robots = {n},"
                              f" got {arr.shape}")
            mats.append(arr)
        try:
            formation = g.Formation(*mats)
        except (ValueError, TypeError) as exc:
            # the message names the offending entry, e.g. "delta1[0, 2] = ... violates (4c)"
            named = re.match(r"delta\d+", str(exc))
            key = named.group(0) if named else "kind"
            raise t.error(key, f"Δ inconsistent: {exc}") from exc
        t.done()
        return kind, formation
    t.done()
    try:
        formation = build()
    except (ValueError, TypeError) as exc:
        raise t.error("kind", str(exc)) from exc
    if formation.n != n:
        raise t.error("kind", f"formation is for {formation.n} robots, team.robots = {n}")
    return kind, formation


def glyph_offsets(rows: list[str], spacing: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Offsets (d1, d2), each (N,), of the ``'#'`` cells of a bitmap; any other character is empty.

    Column ``c`` maps to ``τ1 = -c · spacing[0]`` (the first column leads, since the ablation's
    ``v`` drives τ1 downward) and row ``r`` to ``τ2 = -r · spacing[1]`` (the first row is the top).
    Robots are numbered column by column, left to right, top to bottom within a column, so ring
    neighbours are neighbours in the picture. Offsets are centred on the glyph's middle.
    """
    width = max(len(r) for r in rows)
    cells = [(c, r) for c in range(width) for r, row in enumerate(rows)
             if c < len(row) and row[c] == "#"]
    if not cells:
        return np.zeros(0), np.zeros(0)
    col = np.array([c for c, _ in cells], dtype=float)
    row = np.array([r for _, r in cells], dtype=float)
    d1 = -(col - 0.5 * (width - 1)) * spacing[0]
    d2 = -(row - 0.5 * (len(rows) - 1)) * spacing[1]
    return d1, d2
