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

Any problem raises :class:`PlanConfigError` (a :class:`~missions.config.MissionConfigError`)
naming the file, the key and the reason.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, overload

from guidance.curves import Circle, HermiteCurve
from guidance.obstacles import Box, Obstacle, Sphere, VerticalCylinder
from guidance.planning import PlanSettings
from guidance.ptframe import APPENDIX_B_POINTS
from missions.config.kinematic import MissionConfigError

__all__ = ["PlanConfig", "PlanConfigError", "load_plan", "parse_plan"]


class PlanConfigError(MissionConfigError):
    """A planning section is malformed; the message names the file, the key and the reason."""


@dataclass(frozen=True)
class PlanConfig:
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


_NUM = (int, float)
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


def _tname(val: object) -> str:
    return {str: "string", bool: "boolean", int: "integer", float: "number", list: "list",
            dict: "table"}.get(type(val), type(val).__name__)


class _Reader:
    """Typed getters on one table that report ``file: key: reason``."""

    def __init__(self, path: Path, prefix: str, data: object) -> None:
        self.path, self.prefix = path, prefix
        if not isinstance(data, dict):
            raise PlanConfigError(path, prefix, f"must be a table, got {_tname(data)}")
        self.data: dict[str, Any] = data

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str, reason: str) -> PlanConfigError:
        return PlanConfigError(self.path, self.key(name), reason)

    def only(self, allowed: tuple[str, ...] | set[str]) -> None:
        extra = sorted(set(self.data) - set(allowed))
        if extra:
            raise self.error(extra[0], f"unknown key (allowed here: {', '.join(sorted(allowed))})")

    def number(self, name: str, default: float | None = None, rule: str = "") -> float:
        if name not in self.data:
            if default is None:
                raise self.error(name, "missing required key")
            return default
        val = self.data[name]
        if isinstance(val, bool) or not isinstance(val, _NUM):
            raise self.error(name, f"expected a number, got {_tname(val)} {val!r}")
        x = float(val)
        if not math.isfinite(x):
            raise self.error(name, f"must be finite, got {val!r}")
        if rule == "pos" and not x > 0:
            raise self.error(name, f"must be > 0, got {val!r}")
        if rule == "nonneg" and x < 0:
            raise self.error(name, f"must be >= 0, got {val!r}")
        return x

    def integer(self, name: str, default: int, minimum: int) -> int:
        val = self.data.get(name, default)
        if isinstance(val, bool) or not isinstance(val, int):
            raise self.error(name, f"expected an integer, got {_tname(val)} {val!r}")
        if val < minimum:
            raise self.error(name, f"must be >= {minimum}, got {val}")
        return val

    def string(self, name: str, default: str | None = None) -> str:
        if name not in self.data:
            if default is None:
                raise self.error(name, "missing required key")
            return default
        val = self.data[name]
        if not isinstance(val, str):
            raise self.error(name, f"expected a string, got {_tname(val)} {val!r}")
        return val

    def boolean(self, name: str, default: bool) -> bool:
        val = self.data.get(name, default)
        if not isinstance(val, bool):
            raise self.error(name, f"expected true or false, got {_tname(val)} {val!r}")
        return val

    @overload
    def vector(self, name: str, length: Literal[2]) -> tuple[float, float]: ...
    @overload
    def vector(self, name: str, length: Literal[3]) -> tuple[float, float, float]: ...
    def vector(self, name: str, length: int) -> tuple[float, ...]:
        """``length`` finite numbers (the length is checked: the overloads' tuples hold)."""
        if name not in self.data:
            raise self.error(name, "missing required key")
        val = self.data[name]
        if not isinstance(val, list) or not all(
            isinstance(x, _NUM) and not isinstance(x, bool) for x in val
        ):
            raise self.error(name, f"expected a list of {length} numbers, got {_tname(val)} {val!r}")
        if len(val) != length:
            raise self.error(name, f"expected {length} numbers, got {len(val)}")
        out = tuple(float(x) for x in val)
        if not all(math.isfinite(x) for x in out):
            raise self.error(name, f"entries must be finite, got {val!r}")
        return out


def load_plan(path: str | Path) -> PlanConfig:
    """Read and validate the planning section of the file at ``path``."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise PlanConfigError(p, "(file)", f"cannot read: {exc.strerror or exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise PlanConfigError(p, "(syntax)", str(exc)) from exc
    return parse_plan(data, p)


def parse_plan(data: dict[str, Any], path: Path | str = "<mission>") -> PlanConfig:
    """Validate an already parsed TOML document (``path`` is used in messages only)."""
    p = Path(path)
    mission = _Reader(p, "mission", data.get("mission", {}))
    name = mission.string("name", p.stem)
    description = mission.string("description", "")

    if "planning" not in data:
        raise PlanConfigError(p, "planning", "missing required table")
    pl = _Reader(p, "planning", data["planning"])
    pl.only({"reference", "closed", "formation_radius", "theta0_deg", *_PLAN_NUMBERS, *_PLAN_INTS})
    ref = pl.data.get("reference", "appendix-b")
    closed = pl.boolean("closed", False)
    if ref == "appendix-b":
        if closed:
            raise pl.error("closed", "the Appendix B reference is open; closed needs a point list")
        points = tuple(point3(row) for row in APPENDIX_B_POINTS)  # the points appendix_b_surface fits
    elif isinstance(ref, list):
        rows = []
        for i, row in enumerate(ref):
            if not isinstance(row, list) or len(row) != 3 or not all(
                isinstance(x, _NUM) and not isinstance(x, bool) and math.isfinite(x) for x in row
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
    radius = pl.number("formation_radius", 30.0, "pos")
    nums = {k: pl.number(k, d, rule) for k, (d, rule) in _PLAN_NUMBERS.items()}
    ints = {k: pl.integer(k, d, lo) for k, (d, lo) in _PLAN_INTS.items()}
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

    raw = data.get("obstacle", [])
    if not isinstance(raw, list):
        raise PlanConfigError(p, "obstacle", f"expected an array of tables [[obstacle]], got {_tname(raw)}")
    obstacles = tuple(_obstacle(p, i, item) for i, item in enumerate(raw))
    names = [o.name for o in obstacles]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise PlanConfigError(p, f"obstacle[{i}].name", f"duplicate obstacle name {n!r}")
    return PlanConfig(path=p, name=name, description=description, reference_points=points,
                      closed=closed, formation_radius=radius, settings=settings, obstacles=obstacles)


def _obstacle(path: Path, i: int, item: object) -> Obstacle:
    t = _Reader(path, f"obstacle[{i}]", item)
    kind = t.string("kind")
    if kind not in _OBSTACLE_KEYS:
        raise t.error("kind", f"unknown obstacle kind {kind!r}; expected one of "
                      f"{', '.join(repr(k) for k in _OBSTACLE_KEYS)}")
    t.only(_OBSTACLE_KEYS[kind])
    name = t.string("name", f"{kind}{i}")
    if kind == "sphere":
        return Sphere(t.vector("center", 3), t.number("radius", rule="pos"), name=name)
    if kind == "cylinder":
        center = t.vector("center", 2)
        radius = t.number("radius", rule="pos")
        z_max = t.number("z_max")
        z_min = t.number("z_min", 0.0)
        if not z_max > z_min:
            raise t.error("z_max", f"must be > z_min = {z_min:g}, got {z_max:g}")
        return VerticalCylinder(center, radius, z_max, z_min, name=name)
    lo, hi = t.vector("lo", 3), t.vector("hi", 3)
    for axis, (a, b) in enumerate(zip(lo, hi, strict=True)):
        if not b > a:
            raise t.error("hi", f"must be > lo entrywise; axis {'xyz'[axis]}: hi {b:g} <= lo {a:g}")
    return Box(lo, hi, name=name)
