"""Parametric manifolds: the ``Surface`` protocol, simple surfaces and ``check_surface``.

Batch rule (every surface, built-in or user-supplied): ``tau`` has shape ``(n, m)`` with one row per
robot; ``f(tau)`` returns ``(n, d)`` and ``jacobian(tau)`` returns ``(n, d, m)`` with
``jacobian(tau)[i, :, k] = ∂f/∂τ_k`` at row ``i``. Rows are independent: evaluating a batch equals
evaluating each row alone. Surfaces in the paper's sense have ``m = 2`` virtual coordinates and
``d = 3`` physical ones; a path (Sec. III.A) has ``m = 1``. Objects that are not 2-D surfaces say so
with integer attributes ``n_virtual`` (m) and ``n_physical`` (d); without them ``m = 2, d = 3``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ._validation import as_float_array, count, positive
from .errors import GuidanceTypeError, ParameterError, ShapeError


@runtime_checkable
class Surface(Protocol):
    """Anything with ``f`` and ``jacobian`` following the module's batch rule."""

    def f(self, tau: np.ndarray) -> np.ndarray:
        """Points on the manifold, ``(n, m) -> (n, d)``."""
        ...

    def jacobian(self, tau: np.ndarray) -> np.ndarray:
        """Partial derivatives ``[∂f/∂τ_1 … ∂f/∂τ_m]``, ``(n, m) -> (n, d, m)``."""
        ...


def dims(surface: object) -> tuple[int, int]:
    """Return ``(m, d)``: virtual and physical dimensions of ``surface``."""
    if not (callable(getattr(surface, "f", None)) and callable(getattr(surface, "jacobian", None))):
        raise GuidanceTypeError(
            f"surface must have callable f(tau) and jacobian(tau); got {type(surface).__name__}"
        )
    m = int(getattr(surface, "n_virtual", 2))
    d = int(getattr(surface, "n_physical", 3))
    if m < 1 or d < 1:
        raise GuidanceTypeError(f"surface dimensions must be >= 1, got n_virtual={m}, n_physical={d}")
    return m, d


def _finite(name: str, value: object) -> float:
    """``value`` as a finite float of any sign (``name`` in the error otherwise)."""
    arr = as_float_array(name, value, ())
    return float(arr)


def _tau(tau: object, m: int = 2) -> np.ndarray:
    return as_float_array("tau", tau, (None, m))


@dataclass(frozen=True)
class Cylinder:
    """Cylinder of eq. (12): ``x = R cos τ1, y = τ2, z = R sin τ1`` (axis along y)."""

    radius: float = 1.0  # m

    def __post_init__(self) -> None:
        positive("radius", self.radius)

    def f(self, tau: np.ndarray) -> np.ndarray:
        t = _tau(tau)
        r = self.radius
        return np.stack([r * np.cos(t[:, 0]), t[:, 1], r * np.sin(t[:, 0])], axis=1)

    def jacobian(self, tau: np.ndarray) -> np.ndarray:
        t = _tau(tau)
        r = self.radius
        j = np.zeros((t.shape[0], 3, 2))
        j[:, 0, 0] = -r * np.sin(t[:, 0])
        j[:, 2, 0] = r * np.cos(t[:, 0])
        j[:, 1, 1] = 1.0
        return j


@dataclass(frozen=True)
class Torus:
    """Torus around the z axis: τ1 the angle around the axis, τ2 the angle around the tube.

    ``f = [(R + r cos τ2) cos τ1, (R + r cos τ2) sin τ1, r sin τ2]`` with major radius ``R`` and
    minor (tube) radius ``r < R``.
    """

    major_radius: float = 10.0  # m
    minor_radius: float = 3.0  # m

    def __post_init__(self) -> None:
        positive("major_radius", self.major_radius)
        positive("minor_radius", self.minor_radius)
        if self.minor_radius >= self.major_radius:  # a value out of range, not an array's shape
            raise ParameterError(
                f"minor_radius must be < major_radius for a ring torus, got "
                f"{self.minor_radius} >= {self.major_radius}"
            )

    def f(self, tau: np.ndarray) -> np.ndarray:
        t = _tau(tau)
        rho = self.major_radius + self.minor_radius * np.cos(t[:, 1])
        return np.stack(
            [rho * np.cos(t[:, 0]), rho * np.sin(t[:, 0]), self.minor_radius * np.sin(t[:, 1])],
            axis=1,
        )

    def jacobian(self, tau: np.ndarray) -> np.ndarray:
        t = _tau(tau)
        c1, s1 = np.cos(t[:, 0]), np.sin(t[:, 0])
        c2, s2 = np.cos(t[:, 1]), np.sin(t[:, 1])
        rho = self.major_radius + self.minor_radius * c2
        j = np.empty((t.shape[0], 3, 2))
        j[:, 0, 0] = -rho * s1
        j[:, 1, 0] = rho * c1
        j[:, 2, 0] = 0.0
        j[:, 0, 1] = -self.minor_radius * s2 * c1
        j[:, 1, 1] = -self.minor_radius * s2 * s1
        j[:, 2, 1] = self.minor_radius * c2
        return j


class Plane:
    """Affine plane ``f = origin + τ1 u + τ2 w`` through ``origin`` spanned by ``u`` and ``w``."""

    def __init__(
        self,
        origin: object = (0.0, 0.0, 0.0),
        u: object = (1.0, 0.0, 0.0),
        w: object = (0.0, 1.0, 0.0),
    ) -> None:
        self.origin = as_float_array("origin", origin, (3,))
        self.u = as_float_array("u", u, (3,))
        self.w = as_float_array("w", w, (3,))
        if np.linalg.norm(np.cross(self.u, self.w)) < 1e-12 * (
            np.linalg.norm(self.u) * np.linalg.norm(self.w) + 1e-300
        ):
            raise ShapeError(f"u and w must be linearly independent, got u={self.u}, w={self.w}")
        self._j = np.stack([self.u, self.w], axis=1)

    def __repr__(self) -> str:
        return f"Plane(origin={self.origin.tolist()}, u={self.u.tolist()}, w={self.w.tolist()})"

    def f(self, tau: np.ndarray) -> np.ndarray:
        t = _tau(tau)
        return self.origin + t @ self._j.T

    def jacobian(self, tau: np.ndarray) -> np.ndarray:
        t = _tau(tau)
        return np.broadcast_to(self._j, (t.shape[0], 3, 2)).copy()


@dataclass(frozen=True)
class CirclePath:
    """Planar circle as a 1-D manifold (Sec. III.A): ``f(τ) = R [cos(ωτ), sin(ωτ)]``.

    ``n_virtual = 1``, ``n_physical = 2``: ``tau`` is ``(n, 1)``, ``f`` ``(n, 2)``, ``jacobian``
    ``(n, 2, 1)``. The paper's example is ``R = 1``, ``ω = 2``.
    """

    radius: float = 1.0  # m
    rate: float = 2.0  # rad per unit τ
    n_virtual: int = 1
    n_physical: int = 2

    def __post_init__(self) -> None:
        positive("radius", self.radius)
        positive("rate", self.rate)

    def f(self, tau: np.ndarray) -> np.ndarray:
        a = self.rate * _tau(tau, 1)[:, 0]
        return self.radius * np.stack([np.cos(a), np.sin(a)], axis=1)

    def jacobian(self, tau: np.ndarray) -> np.ndarray:
        a = self.rate * _tau(tau, 1)[:, 0]
        g = self.radius * self.rate
        return np.stack([-g * np.sin(a), g * np.cos(a)], axis=1)[:, :, None]


@dataclass(frozen=True)
class SurfaceCheck:
    """Result of :func:`check_surface`: worst Jacobian mismatch and where it occurred.

    ``max_rel_error`` is the largest entry error divided by the length of its Jacobian column.
    """

    max_abs_error: float
    max_rel_error: float
    worst_tau: np.ndarray
    n_points: int


class SurfaceCheckError(GuidanceTypeError):
    """A surface failed :func:`check_surface` (wrong shapes, non-finite output, bad Jacobian)."""


def check_surface(
    surface: Surface,
    tau: object | None = None,
    *,
    n_points: int = 64,
    low: float = -3.0,
    high: float = 3.0,
    step: float = 1e-6,
    rtol: float = 1e-5,
    atol: float = 1e-7,
    rng: np.random.Generator | None = None,
) -> SurfaceCheck:
    """Check ``surface`` against the batch rule and its Jacobian against central differences.

    ``tau`` (``(n, m)``) gives the test points; otherwise ``n_points`` rows are drawn uniformly in
    ``[low, high)^m`` from ``rng`` (seed 0 by default). The step ``step`` is relative to
    ``max(1, |τ|)``. Also checked: output shapes, finiteness, and that a batch equals row-wise
    evaluation. Raises :class:`SurfaceCheckError` on the first failure; returns the error figures.
    """
    m, d = dims(surface)
    step = positive("step", step)
    rtol = positive("rtol", rtol, allow_zero=True)
    atol = positive("atol", atol, allow_zero=True)
    if tau is None:
        n_points = count("n_points", n_points)
        lo, hi = _finite("low", low), _finite("high", high)
        if not lo < hi:
            raise ParameterError(f"low must be < high, got low={low!r}, high={high!r}")
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise GuidanceTypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
        gen = rng if rng is not None else np.random.default_rng(0)
        pts = gen.uniform(lo, hi, size=(n_points, m))
    else:
        pts = as_float_array("tau", tau, (None, m))
        if pts.shape[0] == 0:
            raise ShapeError("tau must hold at least one point, got shape (0, m)")
    n = pts.shape[0]
    name = type(surface).__name__
    val = np.asarray(surface.f(pts))
    jac = np.asarray(surface.jacobian(pts))
    if val.shape != (n, d):
        raise SurfaceCheckError(f"{name}.f returned shape {val.shape}, expected {(n, d)}")
    if jac.shape != (n, d, m):
        raise SurfaceCheckError(f"{name}.jacobian returned shape {jac.shape}, expected {(n, d, m)}")
    if not (np.all(np.isfinite(val)) and np.all(np.isfinite(jac))):
        raise SurfaceCheckError(f"{name} returned non-finite values")
    # batch rule: evaluating rows alone gives the same numbers
    for i in range(min(n, 4)):
        one_v = np.asarray(surface.f(pts[i : i + 1]))
        one_j = np.asarray(surface.jacobian(pts[i : i + 1]))
        if not (np.allclose(one_v[0], val[i], rtol=1e-12, atol=1e-12)
                and np.allclose(one_j[0], jac[i], rtol=1e-12, atol=1e-12)):
            raise SurfaceCheckError(f"{name}: batched evaluation differs from row {i} alone")
    fd = np.empty_like(jac)
    for k in range(m):
        h = step * np.maximum(1.0, np.abs(pts[:, k]))
        plus, minus = pts.copy(), pts.copy()
        plus[:, k] += h
        minus[:, k] -= h
        fp = np.asarray(surface.f(plus))
        fm = np.asarray(surface.f(minus))
        fd[:, :, k] = (fp - fm) / (2.0 * h)[:, None]
    err = np.abs(fd - jac)
    scale = np.maximum(np.abs(fd), np.abs(jac))
    bad = err > atol + rtol * scale
    worst = int(np.unravel_index(np.argmax(err), err.shape)[0])
    # relative to the length of the Jacobian column, so exact zeros do not read as 100 % errors
    col = np.linalg.norm(jac, axis=1, keepdims=True)
    rel = float(np.max(err / np.maximum(col, 1e-300)))
    if np.any(bad):
        i, c, k = (int(x) for x in np.argwhere(bad)[0])
        raise SurfaceCheckError(
            f"{name}.jacobian disagrees with central differences at tau={pts[i].tolist()}: "
            f"∂f{c + 1}/∂τ{k + 1} = {jac[i, c, k]:.9g}, finite difference {fd[i, c, k]:.9g}"
        )
    return SurfaceCheck(float(np.max(err)), rel, pts[worst].copy(), n)
