"""Obstacles for surface planning (Remark 5): exact signed distances, vectorized over points.

``signed_distance(points)`` maps ``(n, 3) -> (n,)``: positive outside, negative inside, zero on the
boundary, and exact (the Euclidean distance to the boundary) everywhere. Every shape is convex, so
inflating it by ``d`` (its Minkowski sum with a ball of radius ``d``, rounded edges and corners)
has the exact signed distance ``sd - d``; :meth:`inflated` returns that shape (``inflation``
accumulates). A :class:`Box` inflated this way is a rounded box, not a bigger box.

Shapes: :class:`Sphere`, :class:`VerticalCylinder` (a pylon or building: a z-axis cylinder with a
finite height, standing on the ground by default) and :class:`Box` (axis-aligned). Each has a
``name`` used in planning reports and bounds ``lo``, ``hi`` (of the uninflated shape).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, Self, runtime_checkable

import numpy as np

from ._validation import as_float_array, finite, positive
from .errors import GuidanceTypeError, ParameterError

__all__ = [
    "Box",
    "Obstacle",
    "Sphere",
    "VerticalCylinder",
    "check_obstacles",
    "min_signed_distance",
    "signed_distances",
]


@runtime_checkable
class Obstacle(Protocol):
    """What the planner needs from an obstacle."""

    @property
    def name(self) -> str: ...

    @property
    def inflation(self) -> float: ...

    def signed_distance(self, points: object) -> np.ndarray: ...

    def inflated(self, d: float) -> Obstacle: ...

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]: ...


def _points(points: object) -> np.ndarray:
    return as_float_array("points", points, (None, 3))


def _vec(name: str, value: object, n: int) -> tuple[float, ...]:
    return tuple(float(x) for x in as_float_array(name, value, (n,)))


def _name(value: object) -> str:
    if not isinstance(value, str):
        raise GuidanceTypeError(f"name must be a string, got {type(value).__name__}")
    return value


class _Inflatable:
    """Mixin for frozen dataclasses with an ``inflation`` field."""

    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]  # set by @dataclass on the subclass
    inflation: float

    def inflated(self, d: float) -> Self:
        """This shape grown by ``d >= 0`` (exact: signed distance ``sd - d``)."""
        return dataclasses.replace(self, inflation=self.inflation + positive("d", d, allow_zero=True))


@dataclass(frozen=True)
class Sphere(_Inflatable):
    """Ball of ``radius`` about ``center`` (x, y, z)."""

    center: tuple[float, float, float]
    radius: float
    name: str = "sphere"
    inflation: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec("center", self.center, 3))
        object.__setattr__(self, "radius", positive("radius", self.radius))
        object.__setattr__(self, "name", _name(self.name))
        object.__setattr__(self, "inflation", positive("inflation", self.inflation, allow_zero=True))

    def signed_distance(self, points: object) -> np.ndarray:
        p = _points(points)
        return np.linalg.norm(p - np.asarray(self.center), axis=1) - (self.radius + self.inflation)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        c = np.asarray(self.center)
        r = self.radius + self.inflation
        return c - r, c + r


@dataclass(frozen=True)
class VerticalCylinder(_Inflatable):
    """Solid z-axis cylinder: ``‖(x, y) - center_xy‖ <= radius`` and ``z_min <= z <= z_max``.

    A pylon or a building standing on the ground has ``z_min = 0`` (the default); a suspended one
    gives its z range. Flat caps: the distance near the rim is to the rim circle (exact).
    """

    center_xy: tuple[float, float]
    radius: float
    z_max: float
    z_min: float = 0.0
    name: str = "cylinder"
    inflation: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_xy", _vec("center_xy", self.center_xy, 2))
        object.__setattr__(self, "radius", positive("radius", self.radius))
        zmin, zmax = finite("z_min", self.z_min), finite("z_max", self.z_max)
        if not zmax > zmin:
            raise ParameterError(f"z_max must be > z_min, got z_max={zmax!r}, z_min={zmin!r}")
        object.__setattr__(self, "z_min", zmin)
        object.__setattr__(self, "z_max", zmax)
        object.__setattr__(self, "name", _name(self.name))
        object.__setattr__(self, "inflation", positive("inflation", self.inflation, allow_zero=True))

    def signed_distance(self, points: object) -> np.ndarray:
        p = _points(points)
        q = np.hypot(p[:, 0] - self.center_xy[0], p[:, 1] - self.center_xy[1]) - self.radius
        h = np.abs(p[:, 2] - 0.5 * (self.z_min + self.z_max)) - 0.5 * (self.z_max - self.z_min)
        outside = np.hypot(np.maximum(q, 0.0), np.maximum(h, 0.0))
        return outside + np.minimum(np.maximum(q, h), 0.0) - self.inflation

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        x, y = self.center_xy
        r, d = self.radius + self.inflation, self.inflation
        return np.array([x - r, y - r, self.z_min - d]), np.array([x + r, y + r, self.z_max + d])


@dataclass(frozen=True)
class Box(_Inflatable):
    """Axis-aligned box with corners ``lo`` and ``hi`` (``lo < hi`` entrywise)."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    name: str = "box"
    inflation: float = 0.0

    def __post_init__(self) -> None:
        lo, hi = _vec("lo", self.lo, 3), _vec("hi", self.hi, 3)
        if not all(b > a for a, b in zip(lo, hi, strict=True)):
            raise ParameterError(f"hi must be > lo entrywise, got lo={list(lo)}, hi={list(hi)}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "name", _name(self.name))
        object.__setattr__(self, "inflation", positive("inflation", self.inflation, allow_zero=True))

    def signed_distance(self, points: object) -> np.ndarray:
        p = _points(points)
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        q = np.abs(p - 0.5 * (lo + hi)) - 0.5 * (hi - lo)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return outside + np.minimum(q.max(axis=1), 0.0) - self.inflation

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.inflation
        return np.asarray(self.lo) - d, np.asarray(self.hi) + d


def check_obstacles(obstacles: Iterable[Obstacle]) -> tuple[Obstacle, ...]:
    """``obstacles`` as a tuple, each required to have ``signed_distance(points)``."""
    obs = tuple(obstacles)
    for i, o in enumerate(obs):
        if not callable(getattr(o, "signed_distance", None)):
            raise GuidanceTypeError(
                f"obstacles[{i}] must have signed_distance(points); got {type(o).__name__}"
            )
    return obs


def signed_distances(obstacles: Sequence[Obstacle], points: object) -> np.ndarray:
    """Signed distance of every point to every obstacle, ``(n, 3) -> (n_obstacles, n)``."""
    p = _points(points)
    obs = check_obstacles(obstacles)
    if not obs:
        return np.empty((0, p.shape[0]))
    return np.stack([o.signed_distance(p) for o in obs])


def min_signed_distance(obstacles: Sequence[Obstacle], points: object) -> np.ndarray:
    """Signed distance to the nearest obstacle (``+inf`` with none), ``(n, 3) -> (n,)``."""
    p = _points(points)
    d = signed_distances(obstacles, p)
    return d.min(axis=0) if d.shape[0] else np.full(p.shape[0], np.inf)
