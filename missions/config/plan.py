"""Planning section of a mission file: the surface to plan, planner settings and the obstacles.

Layout (documented with examples in ``docs/planning.md``)::

    [mission]      name, description (only these two are read here; the rest of the table, and
                   every other top-level table, belong to the mission schema of missions/config/kinematic.py)
    [planning]     reference ("appendix-b" or a list of [x, y, z] points), closed, formation_radius,
                   d_safe, k_min, k_max, beta_max_deg, spacing_m, n_tau_f, transition_m, window_m,
                   margin_m, k_slack, max_iterations, theta0_deg
    [[obstacle]]   kind = "sphere":   center = [x, y, z], radius
                   kind = "cylinder": center = [x, y], radius, z_max, z_min (default 0: on the ground)
                   kind = "box":      lo = [x, y, z], hi = [x, y, z]
                   and, for every kind, an optional name (default "<kind><index>")

Any problem raises :class:`PlanConfigError` (a :class:`~missions.config.toml.ConfigError`)
naming the file, the key and the reason.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autopilot.validation import is_finite_number
from guidance.curves import Circle, HermiteCurve
from guidance.obstacles import Box, Obstacle, Sphere, VerticalCylinder
from guidance.planning import PlanSettings
from guidance.ptframe import APPENDIX_B_POINTS
from missions.config.toml import ConfigError, Table, load_toml

__all__ = ["PlanConfig", "PlanConfigError", "load_plan", "parse_plan", "point3"]


class PlanConfigError(ConfigError):
    """A planning section is malformed; the message is ``file: key: reason``."""


@dataclass(frozen=True)
class PlanConfig:
    """A validated planning section: the strip to plan, the planner's settings, the obstacles."""

    path: Path
    name: str
    description: str
    reference_points: tuple[tuple[float, float, float], ...]
    closed: bool
    formation_radius: float
    settings: PlanSettings
    obstacles: tuple[Obstacle, ...]

    def build_reference(self) -> HermiteCurve:
        """Hermite fit (eq. (42)) through the reference points."""
        return HermiteCurve.fit(self.reference_points, closed=self.closed)

    def build_formation(self) -> Circle:
        """The strip formation of Appendix B: a circle in the frame's ``(T, N1)`` plane."""
        return Circle(self.formation_radius)


_PLAN_NUMBERS: dict[str, tuple[float, str]] = {
    # key: (default, rule) with rule "pos" (> 0) or "nonneg" (>= 0)
    "d_safe": (5.0, "nonneg"),
    "k_min": (0.3, "pos"),
    "k_max": (1.0, "pos"),
    "beta_max_deg": (60.0, "pos"),
    "spacing_m": (1.5, "pos"),
    "transition_m": (80.0, "pos"),
    "window_m": (6.0, "pos"),
    "margin_m": (0.5, "nonneg"),
    "k_slack": (0.05, "nonneg"),
}
_PLAN_INTS: dict[str, tuple[int, int]] = {"n_tau_f": (96, 8), "max_iterations": (200, 0)}
_OBSTACLE_KEYS = {
    "sphere": ("kind", "name", "center", "radius"),
    "cylinder": ("kind", "name", "center", "radius", "z_max", "z_min"),
    "box": ("kind", "name", "lo", "hi"),
}


def point3(row: Iterable[float]) -> tuple[float, float, float]:
    """One ``[x, y, z]`` point (a row of 3 numbers, already checked) as three floats."""
    x, y, z = (float(c) for c in row)
    return x, y, z


def load_plan(path: str | Path) -> PlanConfig:
    """Read and validate the planning section of the file at ``path``."""
    p = Path(path)
    return parse_plan(load_toml(p, PlanConfigError), p)


def parse_plan(data: dict[str, Any], path: Path | str = "<mission>") -> PlanConfig:
    """Validate an already parsed TOML document (``path`` is used in messages only)."""
    p = Path(path)
    top = Table(p, "", data, PlanConfigError)  # its other tables belong to the mission's schema
    mission = top.table("mission", {})  # name and description only: the rest is the mission's
    name = mission.string("name", p.stem)
    description = mission.string("description", "")

    pl = top.table("planning")
    pl.check_keys({"reference", "closed", "formation_radius", "theta0_deg", *_PLAN_NUMBERS, *_PLAN_INTS})
    ref = pl.raw("reference", "appendix-b")
    closed = pl.boolean("closed", False)
    if ref == "appendix-b":
        if closed:
            raise pl.error("closed", "the Appendix B reference is open; closed needs a point list")
        points = tuple(point3(row) for row in APPENDIX_B_POINTS)  # the points appendix_b_surface fits
    elif isinstance(ref, list):
        rows = []
        for i, row in enumerate(ref):
            if not isinstance(row, list) or len(row) != 3 or not all(
                is_finite_number(x) for x in row
            ):
                raise pl.error(f"reference[{i}]", f"expected [x, y, z] (3 finite numbers), got {row!r}")
            rows.append(point3(row))
        if len(rows) < (3 if closed else 2):
            raise pl.error("reference", f"needs at least {3 if closed else 2} points, got {len(rows)}")
        points = tuple(rows)
        try:
            HermiteCurve.fit(points, closed=closed)
        except ValueError as exc:
            raise pl.error("reference", str(exc)) from None
    else:
        raise pl.error("reference", f"expected \"appendix-b\" or a list of [x, y, z] points, got {ref!r}")
    radius = pl.positive("formation_radius", 30.0)
    nums = {k: pl.number(k, d, positive=rule == "pos", nonneg=rule == "nonneg")
            for k, (d, rule) in _PLAN_NUMBERS.items()}
    ints = {k: pl.integer(k, d, minimum=lo) for k, (d, lo) in _PLAN_INTS.items()}
    theta0 = math.radians(pl.number("theta0_deg", 0.0))
    if nums["beta_max_deg"] > 180.0:
        raise pl.error("beta_max_deg", f"must be <= 180, got {nums['beta_max_deg']:g}")
    if nums["k_max"] < nums["k_min"] + nums["k_slack"]:
        raise pl.error("k_max", f"must be >= k_min + k_slack = {nums['k_min'] + nums['k_slack']:g}, "
                       f"got {nums['k_max']:g}")
    beta_max = math.radians(nums.pop("beta_max_deg"))
    given: dict[str, Any] = {**nums, **ints}  # PlanSettings' float and int fields by name
    try:
        settings = PlanSettings(beta_max=beta_max, theta0=theta0, **given)
    except ValueError as exc:  # cross-field rules the checks above did not cover
        raise pl.error("(settings)", str(exc)) from None

    obstacles = tuple(_obstacle(i, t) for i, t in enumerate(top.tables("obstacle", [])))
    names = [o.name for o in obstacles]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise PlanConfigError(p, f"obstacle[{i}].name", f"duplicate obstacle name {n!r}")
    return PlanConfig(path=p, name=name, description=description, reference_points=points,
                      closed=closed, formation_radius=radius, settings=settings, obstacles=obstacles)


def _obstacle(i: int, t: Table) -> Obstacle:
    kind = t.string("kind")
    if kind not in _OBSTACLE_KEYS:
        raise t.error("kind", f"unknown obstacle kind {kind!r}; expected one of "
                      f"{', '.join(repr(k) for k in _OBSTACLE_KEYS)}")
    t.check_keys(_OBSTACLE_KEYS[kind])
    name = t.string("name", f"{kind}{i}")
    if kind == "sphere":
        return Sphere(t.vector("center", length=3), t.positive("radius"), name=name)
    if kind == "cylinder":
        center = t.vector("center", length=2)
        radius = t.positive("radius")
        z_max = t.number("z_max")
        z_min = t.number("z_min", 0.0)
        if not z_max > z_min:
            raise t.error("z_max", f"must be > z_min = {z_min:g}, got {z_max:g}")
        return VerticalCylinder(center, radius, z_max, z_min, name=name)
    lo, hi = t.vector("lo", length=3), t.vector("hi", length=3)
    for axis, (a, b) in enumerate(zip(lo, hi, strict=True)):
        if not b > a:
            raise t.error("hi", f"must be > lo entrywise; axis {'xyz'[axis]}: hi {b:g} <= lo {a:g}")
    return Box(lo, hi, name=name)
