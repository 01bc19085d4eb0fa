"""Parametric curves in R^3 and C² profiles for the PT-frame surfaces of Sec. III.C.

Every curve follows the :class:`Curve` protocol: ``curve(tau)`` maps ``tau`` of shape ``(n,)`` to
points ``(n, 3)``; ``curve.derivatives(tau, order)`` returns ``(order + 1, n, 3)`` holding
``[F, F', F'', F''']`` (exact, analytic) up to ``order``; ``closed`` tells whether the curve is
periodic and ``domain = (a, b)`` is its parameter range. A closed curve has period ``b - a`` and
``tau`` is wrapped into ``[a, b)`` before evaluation, so values and derivatives at ``tau`` and
``tau + period`` agree.

:class:`HermiteCurve` is the piecewise cubic of the Appendix, eqs. (39)-(41), fitted to a point list
by eq. (42) in :meth:`HermiteCurve.fit`. :class:`Line`, :class:`Circle` and
:class:`AppendixACurve` are analytic curves behind the same interface. :class:`C2Profile` is the
scaling ``k(τ_r)`` or rotation ``β(τ_r)`` of eq. (35): a constant or a C² cubic spline.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.interpolate import CubicSpline

from ._validation import as_float_array, count, finite, positive
from .errors import GuidanceTypeError, ParameterError, ShapeError

__all__ = [
    "AppendixACurve",
    "C2Profile",
    "Circle",
    "Curve",
    "HermiteCurve",
    "Line",
    "as_profile",
]


@runtime_checkable
class Curve(Protocol):
    """A parametric curve ``F: R -> R^3`` with exact derivatives up to order 3."""

    closed: bool
    domain: tuple[float, float]

    def __call__(self, tau: np.ndarray) -> np.ndarray:
        """Points on the curve, ``(n,) -> (n, 3)``."""
        ...

    def derivatives(self, tau: np.ndarray, order: int = 3) -> np.ndarray:
        """``[F, F', …, F^(order)]`` at ``tau``, ``(n,) -> (order + 1, n, 3)``."""
        ...


def _tau1(tau: object) -> np.ndarray:
    return as_float_array("tau", tau, (None,))


def _order(order: object) -> int:
    if not isinstance(order, int | np.integer) or isinstance(order, bool) or not 0 <= order <= 3:
        raise ParameterError(f"order must be an integer in 0..3, got {order!r}")
    return int(order)


# d^m/ds^m s^p = _FAC[m, p] s^(p - m): derivatives of the monomial basis [1, s, s², s³]
_FAC = np.array(
    [[math.factorial(p) / math.factorial(p - m) if p >= m else 0.0 for p in range(4)] for m in range(4)]
)
_POW4 = np.arange(4.0)


class HermiteCurve:
    """Piecewise cubic Hermite curve of eqs. (39)-(41).

    Segment ``i`` runs over ``[τ_i, τ_{i+1}]`` with ``Γ_i = τ_{i+1} - τ_i`` and
    ``F(τ) = A_i [1, s, s², s³]ᵀ``, ``s = τ - τ_i``, where ``A_i`` is the coefficient matrix (40)
    (the standard cubic Hermite basis) applied to ``[p_i, v_i, p_{i+1}, v_{i+1}]``. ``F`` is C¹: it
    interpolates the points and velocities at the knots; ``F''`` jumps there.

    Arguments: ``points`` ``(N, 3)``, ``velocities`` ``(N, 3)`` (``dF/dτ`` at the knots), ``params``
    ``(N,)`` strictly increasing. A closed curve needs ``N >= 3`` and repeats its first point and
    velocity as the last ones; its ``period`` is ``params[-1] - params[0]`` (``inf`` for an open
    curve). An open curve needs ``N >= 2``; outside ``[params[0], params[-1]]`` it continues with
    the cubic of its first or last segment (polynomial extrapolation, smooth across the ends).
    """

    def __init__(
        self, points: object, velocities: object, params: object, *, closed: bool = False
    ) -> None:
        # private copies: they are made read-only below
        p = as_float_array("points", points, (None, 3)).copy()
        v = as_float_array("velocities", velocities, (None, 3)).copy()
        t = as_float_array("params", params, (None,)).copy()
        n = p.shape[0]
        if v.shape[0] != n or t.shape[0] != n:
            raise ShapeError(
                f"points, velocities and params must have the same length, got "
                f"{n}, {v.shape[0]} and {t.shape[0]}"
            )
        self.closed = bool(closed)
        need = 3 if self.closed else 2
        if n < need:
            kind = "closed" if self.closed else "open"
            raise ShapeError(f"points must hold at least {need} rows for an {kind} curve, got {n}")
        gaps = np.diff(t)
        if np.any(gaps <= 0):
            i = int(np.argmax(gaps <= 0))
            raise ParameterError(
                f"params must be strictly increasing, got params[{i}]={t[i]!r} >= "
                f"params[{i + 1}]={t[i + 1]!r}"
            )
        if self.closed:
            if not np.array_equal(p[0], p[-1]):
                raise ParameterError(
                    f"a closed curve needs points[0] == points[-1], got {p[0].tolist()} and "
                    f"{p[-1].tolist()} (append the first point, or use HermiteCurve.fit)"
                )
            if not np.array_equal(v[0], v[-1]):
                raise ParameterError(
                    f"a closed curve needs velocities[0] == velocities[-1], got {v[0].tolist()} "
                    f"and {v[-1].tolist()}"
                )
        self.points, self.velocities, self.knots = p, v, t
        for arr in (p, v, t):
            arr.flags.writeable = False
        self.domain = (float(t[0]), float(t[-1]))
        self.period = self.domain[1] - self.domain[0] if self.closed else math.inf
        # eq. (40): monomial coefficients per segment, shape (N-1, 4, 3)
        g = gaps[:, None]
        z, o = np.zeros_like(g), np.ones_like(g)
        h = np.stack(
            [
                np.hstack([o, z, z, z]),
                np.hstack([z, o, z, z]),
                np.hstack([-3 / g**2, -2 / g, 3 / g**2, -1 / g]),
                np.hstack([2 / g**3, 1 / g**2, -2 / g**3, 1 / g**2]),
            ],
            axis=1,
        )  # (N-1, 4, 4)
        pv = np.stack([p[:-1], v[:-1], p[1:], v[1:]], axis=1)  # (N-1, 4, 3)
        self.coefficients = h @ pv
        self.coefficients.flags.writeable = False
        # evaluation tables: [1, s, s², s³] @ table[i] = [F, F', …, F^(m-1)] flattened, per order
        c = self.coefficients
        full = np.zeros((n - 1, 4, 4, 3))  # (segment, power, derivative order, xyz)
        for m in range(4):
            for k in range(m, 4):
                full[:, k - m, m] = _FAC[m, k] * c[:, k]
        self._tables = [np.ascontiguousarray(full[:, :, :m].reshape(n - 1, 4, 3 * m)) for m in range(1, 5)]
        self._inner = t[1:-1] - t[0]  # interior knots, relative to the start
        self._starts = t[:-1] - t[0]

    def __repr__(self) -> str:
        return (
            f"HermiteCurve({self.points.shape[0]} points, closed={self.closed}, "
            f"domain={self.domain})"
        )

    @property
    def n_segments(self) -> int:
        """Number of cubic segments, ``N - 1``."""
        return self._starts.size

    def locate(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segment index ``(n,)`` and local parameter ``s = τ - τ_i`` ``(n,)`` for validated ``tau``.

        Closed curves wrap ``tau`` into ``[a, b)`` first; open curves use the end segments outside
        the domain (extrapolation).
        """
        x = tau - self.domain[0] if self.domain[0] else tau
        if self.closed:
            x = np.mod(x, self.period)
        # searching the interior knots gives the segment index already clamped to 0..N-2
        i = np.searchsorted(self._inner, x, side="right")
        return i, x - self._starts[i]

    def evaluate(self, tau: np.ndarray, order: int) -> np.ndarray:
        """Like :meth:`derivatives` for an already validated float ``tau`` ``(n,)``."""
        i, s = self.locate(tau)
        row = (s[:, None, None] ** _POW4 @ self._tables[order][i])[:, 0]  # (n, 3 (order + 1))
        return row.reshape(tau.shape[0], order + 1, 3).transpose(1, 0, 2)

    def __call__(self, tau: object) -> np.ndarray:
        return self.evaluate(_tau1(tau), 0)[0]

    def derivatives(self, tau: object, order: int = 3) -> np.ndarray:
        """``[F, F', …, F^(order)]`` at ``tau``, ``(n,) -> (order + 1, n, 3)``."""
        return self.evaluate(_tau1(tau), _order(order))

    @classmethod
    def fit(
        cls,
        points: object,
        *,
        closed: bool = False,
        speed_factor: float = 0.1,
        gap_factor: float = 10.0,
    ) -> HermiteCurve:
        """Fit a curve through ``points`` ``(N, 3)`` by eq. (42); parameters start at 0.

        Velocity ``v_i = speed_factor · unit(d_{i,i-1}(p_{i+1} - p_i) + d_{i+1,i}(p_i - p_{i-1}))``
        with ``d_{i+1,i} = ‖p_{i+1} - p_i‖`` (the positive denominator of (42) drops out of
        ``unit``); the direction is the bisector of the two unit chords. Gap
        ``Γ_i = gap_factor · d_{i+1,i}``. So ``‖F'‖ = speed_factor`` at the knots while the mean
        speed over a segment is ``d/Γ = 1/gap_factor``; the paper's 0.1 and 10 make them agree.

        Closed curves: neighbours wrap cyclically. ``points`` may list each point once or repeat
        the first point at the end (detected by exact equality); both give the same curve of
        ``N`` (distinct points) segments, which needs at least 3 distinct points. Open curves: the
        end velocities follow the single available chord, ``unit(p_2 - p_1)`` and
        ``unit(p_N - p_{N-1})``.
        Errors: repeated consecutive points, and points where the path reverses exactly (the
        bisector vanishes), raise :class:`ParameterError`.
        """
        p = as_float_array("points", points, (None, 3))
        speed = positive("speed_factor", speed_factor)
        gap = positive("gap_factor", gap_factor)
        if closed and p.shape[0] >= 2 and np.array_equal(p[0], p[-1]):
            p = p[:-1]
        n = p.shape[0]
        need = 3 if closed else 2
        if n < need:
            kind = "closed" if closed else "open"
            raise ShapeError(
                f"points must hold at least {need} distinct rows to fit an {kind} curve, got {n}"
            )
        ring = np.vstack([p, p[:1]]) if closed else p
        chords = np.diff(ring, axis=0)  # (M, 3), chord i = p_{i+1} - p_i
        d = np.linalg.norm(chords, axis=1)
        tiny = 1e-12 * max(float(np.max(np.abs(p))), 1.0)
        if np.any(d <= tiny):
            i = int(np.argmax(d <= tiny))
            j = (i + 1) % n
            raise ParameterError(
                f"points has repeated consecutive points at rows {i} and {j}: {p[i].tolist()}"
            )
        if closed:
            fwd, bwd = chords, np.roll(chords, 1, axis=0)
            d_f, d_b = d, np.roll(d, 1)
        else:
            fwd = np.vstack([chords, chords[-1:]])
            bwd = np.vstack([chords[:1], chords])
            d_f = np.concatenate([d, d[-1:]])
            d_b = np.concatenate([d[:1], d])
        direction = d_b[:, None] * fwd + d_f[:, None] * bwd  # eq. (42) numerator
        norm = np.linalg.norm(direction, axis=1)
        if np.any(norm <= 1e-12 * d_f * d_b):
            i = int(np.argmax(norm <= 1e-12 * d_f * d_b))
            raise ParameterError(
                f"points reverses direction at row {i} ({p[i].tolist()}): the tangent of eq. (42) "
                f"is undefined there"
            )
        vel = speed * direction / norm[:, None]
        params = np.concatenate([[0.0], np.cumsum(gap * d)])
        if closed:
            return cls(ring, np.vstack([vel, vel[:1]]), params, closed=True)
        return cls(p, vel, params, closed=False)


def _unit_vector(name: str, value: object) -> np.ndarray:
    v = as_float_array(name, value, (3,))
    n = float(np.linalg.norm(v))
    if n == 0.0:
        raise ParameterError(f"{name} must be a non-zero vector, got {v.tolist()}")
    return v / n



def fitted_circle(radius: float, samples: int = 100) -> HermiteCurve:
    """Closed Hermite fit (42) of ``samples`` points of ``radius [cos ω, sin ω, 0]``.

    This is how the paper's Appendix B obtains its formation curve ("fitting a circle"): τ then runs
    at about 10 × arc length like every fitted curve, not in radians.
    """
    radius = positive("radius", radius)
    samples = count("samples", samples, 3)
    om = 2.0 * np.pi * np.arange(samples) / samples
    pts = radius * np.stack([np.cos(om), np.sin(om), np.zeros_like(om)], axis=1)
    return HermiteCurve.fit(pts, closed=True)

class Line:
    """Straight line ``F(τ) = origin + τ · direction`` (open, any ``τ``).

    ``direction`` need not be a unit vector (its length is the speed). ``domain`` is the nominal
    parameter range, used by surfaces built on the line; evaluation is valid for every ``τ``.
    """

    closed = False

    def __init__(
        self,
        origin: object = (0.0, 0.0, 0.0),
        direction: object = (1.0, 0.0, 0.0),
        *,
        domain: tuple[float, float] = (0.0, 1.0),
    ) -> None:
        self.origin = as_float_array("origin", origin, (3,))
        self.direction = as_float_array("direction", direction, (3,))
        if not np.any(self.direction):
            raise ParameterError("direction must be a non-zero vector, got [0, 0, 0]")
        dom = as_float_array("domain", domain, (2,))
        if not dom[0] < dom[1]:
            raise ParameterError(f"domain must satisfy domain[0] < domain[1], got {dom.tolist()}")
        self.domain = (float(dom[0]), float(dom[1]))

    def __repr__(self) -> str:
        return f"Line(origin={self.origin.tolist()}, direction={self.direction.tolist()})"

    def __call__(self, tau: object) -> np.ndarray:
        return self.origin + _tau1(tau)[:, None] * self.direction

    def derivatives(self, tau: object, order: int = 3) -> np.ndarray:
        return self.evaluate(_tau1(tau), _order(order))

    def evaluate(self, t: np.ndarray, order: int) -> np.ndarray:
        """Like :meth:`derivatives` for an already validated float ``tau`` ``(n,)``."""
        m = order + 1
        out = np.zeros((m, t.shape[0], 3))
        out[0] = self.origin + t[:, None] * self.direction
        if m > 1:
            out[1] = self.direction
        return out


class Circle:
    """Circle ``F(τ) = center + R · frame @ [cos(rate τ), sin(rate τ), 0]`` (closed).

    The circle lies in the plane of the first two columns of ``frame`` (a rotation matrix,
    identity by default: the x-y plane). ``rate`` (non-zero, rad per unit ``τ``; negative reverses
    the direction) sets the period ``2π / |rate|``; ``domain = (0, 2π / |rate|)``.
    """

    closed = True

    def __init__(
        self,
        radius: float = 1.0,
        center: object = (0.0, 0.0, 0.0),
        *,
        rate: float = 1.0,
        frame: object | None = None,
    ) -> None:
        self.radius = positive("radius", radius)
        self.center = as_float_array("center", center, (3,))
        try:
            self.rate = float(rate)
        except (TypeError, ValueError) as exc:
            raise GuidanceTypeError(f"rate must be a number, got {type(rate).__name__}") from exc
        if not math.isfinite(self.rate) or self.rate == 0.0:
            raise ParameterError(f"rate must be finite and non-zero, got {rate!r}")
        r = np.eye(3) if frame is None else as_float_array("frame", frame, (3, 3))
        if not np.allclose(r.T @ r, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
            raise ParameterError(f"frame must be a rotation matrix (orthonormal, det +1), got {r.tolist()}")
        self.frame = r
        self.period = 2.0 * math.pi / abs(self.rate)
        self.domain = (0.0, self.period)
        self._axes = self.radius * r[:, :2].T  # (2, 3): R·e1, R·e2 in world coordinates

    def __repr__(self) -> str:
        return f"Circle(radius={self.radius}, center={self.center.tolist()}, rate={self.rate})"

    def __call__(self, tau: object) -> np.ndarray:
        a = self.rate * _tau1(tau)
        return self.center + np.cos(a)[:, None] * self._axes[0] + np.sin(a)[:, None] * self._axes[1]

    def derivatives(self, tau: object, order: int = 3) -> np.ndarray:
        return self.evaluate(_tau1(tau), _order(order))

    def evaluate(self, tau: np.ndarray, order: int) -> np.ndarray:
        """Like :meth:`derivatives` for an already validated float ``tau`` ``(n,)``."""
        m = order + 1
        a = self.rate * tau
        c, s = np.cos(a), np.sin(a)
        # d^k/dτ^k [cos, sin] = rate^k [cos(a + kπ/2), sin(a + kπ/2)]
        cs = (c, -s, -c, s)  # cos(a + kπ/2) = cs[k], sin(a + kπ/2) = cs[(k - 1) % 4]
        out = np.empty((m, a.shape[0], 3))
        for k in range(m):
            out[k] = self.rate**k * (
                cs[k][:, None] * self._axes[0] + cs[(k - 1) % 4][:, None] * self._axes[1]
            )
        out[0] += self.center
        return out


class AppendixACurve:
    """Reference curve of Appendix A, closed with period 2π.

    ``f(ω) = [100 cos 2ω (cos 3ω + 2), 100 sin 2ω (cos 3ω + 2), 10]``: a planar curve at height 10
    with three self-intersections. In complex form ``x + iy = 200 e^{2iω} + 50 e^{5iω} + 50 e^{-iω}``,
    which gives the exact derivatives.
    """

    closed = True
    domain = (0.0, 2.0 * math.pi)
    period = 2.0 * math.pi
    _AMP = np.array([200.0, 50.0, 50.0])
    _FREQ = np.array([2.0, 5.0, -1.0])

    def __repr__(self) -> str:
        return "AppendixACurve()"

    def __call__(self, tau: object) -> np.ndarray:
        return self.derivatives(tau, 0)[0]

    def derivatives(self, tau: object, order: int = 3) -> np.ndarray:
        return self.evaluate(_tau1(tau), _order(order))

    def evaluate(self, w: np.ndarray, order: int) -> np.ndarray:
        """Like :meth:`derivatives` for an already validated float ``tau`` ``(n,)``."""
        m = order + 1
        ph = np.exp(1j * w[:, None] * self._FREQ)  # (n, 3)
        out = np.zeros((m, w.shape[0], 3))
        for k in range(m):
            z = ph @ (self._AMP * (1j * self._FREQ) ** k)
            out[k, :, 0] = z.real
            out[k, :, 1] = z.imag
        out[0, :, 2] = 10.0
        return out


class C2Profile:
    """Scaling ``k(τ_r)`` or rotation ``β(τ_r)`` of eq. (35): a constant or a C² cubic spline.

    ``C2Profile(knots, values, periodic=False)`` interpolates ``values`` ``(K,)`` at strictly
    increasing ``knots`` ``(K,)``, ``K >= 2``, with ``scipy.interpolate.CubicSpline`` (not-a-knot
    ends, or periodic ends when ``periodic``; then ``values[0] == values[-1]`` is required and the
    period is ``knots[-1] - knots[0]``). A non-periodic spline continues with its end cubics outside
    the knots. ``C2Profile.constant(c)`` (or :func:`as_profile` on a float) is a constant profile,
    evaluated without scipy.
    """

    def __init__(self, knots: object, values: object, *, periodic: bool = False) -> None:
        x = as_float_array("knots", knots, (None,)).copy()
        y = as_float_array("values", values, (None,)).copy()
        if x.shape != y.shape:
            raise ShapeError(f"knots and values must have the same length, got {x.shape[0]} and {y.shape[0]}")
        if x.shape[0] < 2:
            raise ShapeError(f"knots must hold at least 2 entries, got {x.shape[0]}")
        if np.any(np.diff(x) <= 0):
            i = int(np.argmax(np.diff(x) <= 0))
            raise ParameterError(
                f"knots must be strictly increasing, got knots[{i}]={x[i]!r} >= knots[{i + 1}]={x[i + 1]!r}"
            )
        self.periodic = bool(periodic)
        if self.periodic and y[0] != y[-1]:
            raise ParameterError(
                f"a periodic profile needs values[0] == values[-1], got {y[0]!r} and {y[-1]!r}"
            )
        self.knots: np.ndarray | None = x  # None for a constant profile
        self.values: np.ndarray | None = y
        self.constant_value: float | None = None
        self._spline = CubicSpline(x, y, bc_type="periodic" if self.periodic else "not-a-knot")
        self.domain = (float(x[0]), float(x[-1]))
        self.period = self.domain[1] - self.domain[0] if self.periodic else math.inf
        # local monomial coefficients per knot interval, highest power first in scipy: flip them
        self._c = np.ascontiguousarray(self._spline.c[::-1].T)  # (K-1, 4): c0 + c1 s + c2 s² + c3 s³
        self._inner = x[1:-1]

    @classmethod
    def constant(cls, value: float) -> C2Profile:
        """A constant profile ``k(τ) = value``."""
        c = finite("value", value)
        self = cls.__new__(cls)
        self.periodic = False
        self.knots = self.values = None
        self.constant_value = c
        self._spline = None
        self.domain = (-math.inf, math.inf)
        self.period = math.inf
        return self

    @property
    def is_constant(self) -> bool:
        return self.constant_value is not None

    def __repr__(self) -> str:
        if self.constant_value is not None:
            return f"C2Profile.constant({self.constant_value!r})"
        assert self.knots is not None  # set whenever constant_value is None
        return f"C2Profile({len(self.knots)} knots, periodic={self.periodic}, domain={self.domain})"

    def __call__(self, tau: object, nu: int = 0) -> np.ndarray:
        """Value (``nu = 0``) or ``nu``-th derivative (1, 2) at ``tau``, ``(n,) -> (n,)``."""
        if isinstance(nu, bool) or not isinstance(nu, int | np.integer) or not 0 <= nu <= 2:
            raise ParameterError(f"nu must be 0, 1 or 2, got {nu!r}")
        t = _tau1(tau)
        if self.constant_value is not None:
            return np.full(t.shape, self.constant_value if nu == 0 else 0.0)
        return self.evaluate(t)[nu]

    def evaluate(self, tau: np.ndarray) -> np.ndarray:
        """``[k, k', k'']`` at validated ``tau`` ``(n,)``, shape ``(3, n)`` (numpy Horner)."""
        if self.constant_value is not None:
            out = np.zeros((3, tau.shape[0]))
            out[0] = self.constant_value
            return out
        x0 = self.domain[0]
        if self.periodic:
            tau = x0 + np.mod(tau - x0, self.period)
        i = np.searchsorted(self._inner, tau, side="right")  # clamped to the end intervals
        assert self.knots is not None  # set whenever constant_value is None
        s = tau - self.knots[i]
        c = self._c[i].T  # (4, n)
        return np.stack(
            [
                c[0] + s * (c[1] + s * (c[2] + s * c[3])),
                c[1] + s * (2 * c[2] + 3 * s * c[3]),
                2 * c[2] + 6 * s * c[3],
            ]
        )

    def minimum(self, lo: float | None = None, hi: float | None = None) -> tuple[float, float]:
        """Exact minimum over ``[lo, hi]`` (default: the knot range) and where it is reached.

        Candidates are the interval ends and the real roots of ``k'`` (a piecewise quadratic), so
        the result is exact to rounding. A periodic profile is minimised over one period whatever
        ``lo`` and ``hi`` are, when ``[lo, hi]`` spans a period. A constant profile returns
        ``(value, lo)`` (``lo`` may be ``nan`` when unbounded).
        """
        if self.constant_value is not None:
            where = lo if lo is not None and math.isfinite(lo) else math.nan
            return self.constant_value, float(where)
        a = self.domain[0] if lo is None else float(lo)
        b = self.domain[1] if hi is None else float(hi)
        if not a <= b:
            raise ParameterError(f"minimum needs lo <= hi, got lo={lo!r}, hi={hi!r}")
        if self.periodic and b - a >= self.period:
            a, b = self.domain
        # non-periodic: the end cubics continue outside the knots, so their roots count too
        roots = np.asarray(
            self._spline.derivative().roots(discontinuity=False, extrapolate=not self.periodic),
            dtype=float,
        )
        if self.periodic:
            # roots of one period, shifted into every period copy met in [a, b]
            base = roots[(roots >= self.domain[0]) & (roots <= self.domain[1])]
            k0 = math.floor((a - self.domain[0]) / self.period)
            k1 = math.ceil((b - self.domain[0]) / self.period)
            roots = np.concatenate([base + k * self.period for k in range(k0, k1 + 1)])
        cand = np.concatenate([[a, b], roots[(roots >= a) & (roots <= b)]])
        vals = self.evaluate(cand)[0]
        j = int(np.argmin(vals))
        return float(vals[j]), float(cand[j])


def as_profile(name: str, value: object) -> C2Profile:
    """``value`` as a :class:`C2Profile`: profiles pass through, numbers become constants."""
    if isinstance(value, C2Profile):
        return value
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise GuidanceTypeError(
            f"{name} must be a C2Profile or a number, got {type(value).__name__}"
        )
    if not math.isfinite(float(value)):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return C2Profile.constant(float(value))
