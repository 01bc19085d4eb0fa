"""PT-frame surfaces of Sec. III.C, eq. (35), and the surfaces of Appendices A and B.

``F(τ_r, τ_f) = F_r(τ_r) + k(τ_r) M(τ_r) R_x(β(τ_r)) F_f(τ_f)`` with ``M = [T N1 N2]`` a
parallel-transport (rotation-minimizing) frame along the reference curve ``F_r``: ``T = F_r'/‖F_r'‖``
and ``N1' = -(T'·N1) T``, ``N2' = -(T'·N2) T`` (eq. (30)), defined wherever ``F_r' ≠ 0``, also where
the curvature vanishes (where the Frenet frame of (31)-(34) is undefined).

Construction (see ``docs/ptframe.md``): the reference domain is split into pieces (Hermite segments,
or 64 equal pieces for analytic curves), split further until a fixed helper axis ``a`` from a small
set stays away from ``T`` (``max |a·T| <= 0.9``). On a piece the base frame is
``U = unit(a - (a·T) T)``, ``V = T × U`` with twist ``ω = U'·V``, and ``N1 = cos θ U + sin θ V``,
``N2 = -sin θ U + cos θ V`` is parallel transport iff ``θ' = -ω``. ``θ`` is integrated once at
construction (Gauss-Legendre) and stored as a quintic Hermite polynomial (from ``θ, θ', θ''``) per
sub-interval, refined until the interpolation error is below ``1e-11`` rad; at piece boundaries ``θ``
jumps by the angle between the two base frames so that ``N1`` is continuous. Closed reference curves
add the holonomy correction ``h (τ_r - a)`` with constant ``h`` so the frame, hence the surface,
closes exactly.
"""

from __future__ import annotations

import math
from typing import Literal, overload

import numpy as np

from ._validation import as_float_array, positive
from .curves import AppendixACurve, C2Profile, Circle, Curve, HermiteCurve, Line, as_profile, fitted_circle
from .errors import GuidanceTypeError, ParameterError

__all__ = ["PTFrameSurface", "appendix_a_surface", "appendix_b_surface"]

# candidate helper axes: coordinate axes first (ties go to them), then the four cube diagonals
_AXES = np.array(
    [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [1, 1, -1], [1, -1, 1], [-1, 1, 1]], dtype=float
)
_AXES /= np.linalg.norm(_AXES, axis=1, keepdims=True)
_AXIS_LIMIT = 0.9  # max |a·T| accepted on a piece; keeps ‖a - (a·T)T‖ >= 0.43
_GL_X, _GL_W = np.polynomial.legendre.leggauss(12)
_GL_X, _GL_W = 0.5 * (_GL_X + 1.0), 0.5 * _GL_W  # on [0, 1]
_CHECK = np.array([0.1, 0.25, 0.4, 0.5, 0.6, 0.75, 0.9])  # where θ interpolation is verified
_POW6 = np.arange(6.0)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of ``(..., 3)`` arrays (cheaper than np.cross for small batches)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _cross0(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of component-major ``(3, n)`` arrays."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _twist(d: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``T``, ``ω = U'·V`` and ``ω'`` from curve derivatives ``d`` ``(4, ..., 3)`` and axes ``a``.

    With ``u = a·T`` and ``b = a·(T × T')``: ``ω = u b / (1 - u²)``, exact from ``F', F'', F'''``.
    """
    f1, f2, f3 = d[1], d[2], d[3]
    sig = np.linalg.norm(f1, axis=-1)
    t = f1 / sig[..., None]
    f2t = _dot(f2, t)[..., None]
    tp = (f2 - f2t * t) / sig[..., None]
    tpp = (f3 - (_dot(f3, t)[..., None] + _dot(f2, tp)[..., None]) * t - 2.0 * f2t * tp) / sig[..., None]
    u, up = _dot(a, t), _dot(a, tp)
    b, bp = _dot(a, _cross(t, tp)), _dot(a, _cross(t, tpp))
    q = 1.0 - u * u
    omega = u * b / q
    domega = (up * b + u * bp) / q + 2.0 * u * u * up * b / (q * q)
    return t, omega, domega


def _basis(t: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Base frame ``U = unit(a - (a·T)T)``, ``V = T × U`` for unit tangents ``t``."""
    w = a - _dot(a, t)[..., None] * t
    uu = w / np.linalg.norm(w, axis=-1, keepdims=True)
    return uu, _cross(t, uu)


def _angle_in(n1: np.ndarray, uu: np.ndarray, vv: np.ndarray) -> np.ndarray:
    """Angle of ``n1`` in the basis ``(uu, vv)`` of the normal plane."""
    return np.arctan2(_dot(n1, vv), _dot(n1, uu))


def _wrap(x: float) -> float:
    """``x`` wrapped into ``[-π, π)``."""
    return (x + math.pi) % (2.0 * math.pi) - math.pi


def _quintic(
    h: np.ndarray, y0: np.ndarray, d0: np.ndarray, s0: np.ndarray, y1: np.ndarray, d1: np.ndarray,
    s1: np.ndarray,
) -> np.ndarray:
    """Monomial coefficients ``(J, 6)`` of the quintic on ``[0, h]`` matching value, slope, curvature."""
    big_d = y1 - y0 - d0 * h - 0.5 * s0 * h * h
    e = (d1 - d0 - s0 * h) * h
    g = (s1 - s0) * h * h
    a3 = 10.0 * big_d - 4.0 * e + 0.5 * g
    a4 = -15.0 * big_d + 7.0 * e - g
    a5 = 6.0 * big_d - 3.0 * e + 0.5 * g
    return np.stack([y0, d0, 0.5 * s0, a3 / h**3, a4 / h**4, a5 / h**5], axis=1)


def _poly(c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Evaluate per-row polynomials ``c`` ``(J, 6)`` at ``s`` ``(J, K)``."""
    out = c[:, 5:6] * np.ones_like(s)
    for k in range(4, -1, -1):
        out = out * s + c[:, k : k + 1]
    return out


class PTFrameSurface:
    """Surface (35) swept by ``formation`` along ``reference`` in its parallel-transport frame.

    Batch rule of :mod:`guidance.surfaces`: ``tau`` ``(n, 2)`` with ``tau[:, 0] = τ_r`` and
    ``tau[:, 1] = τ_f``; ``f`` gives ``(n, 3)``, ``jacobian`` ``(n, 3, 2)``, ``f_and_jacobian`` both
    from shared work. ``frame(τ_r)`` gives ``M = [T N1 N2]`` ``(n, 3, 3)`` (without ``β``).

    Arguments: ``reference`` and ``formation`` are :class:`~guidance.curves.Curve` objects (the
    reference needs a finite ``domain`` and ``F_r' ≠ 0``); ``scale`` ``k`` and ``rotation`` ``β``
    (rad, about ``T``) are :class:`~guidance.curves.C2Profile` or numbers; ``theta0`` rotates ``N1``
    about ``T`` at the start ``τ_r = domain[0]`` away from the Frenet principal normal there (from
    ``U`` if the curvature vanishes there); ``k >= k_min > 0`` is enforced on the reference domain.
    ``pieces`` is the initial partition of an analytic reference's domain (Hermite references use
    their segments) and ``tol`` the θ interpolation tolerance (rad).

    Attributes: ``domain_r``, ``closed_r``, ``period_r`` (``inf`` if open), ``domain_f``,
    ``closed_f``; ``holonomy``, ``twist_rate``; ``theta_error`` (largest θ interpolation error
    found at the check points), ``n_pieces``, ``n_subintervals``.

    Closed reference: ``τ_r`` is periodic with the reference period; the PT frame's holonomy
    (``self.holonomy``, rad) is removed by the twist ``h = -holonomy / period`` (``self.twist_rate``)
    distributed linearly in ``τ_r``, so the surface closes; non-constant profiles must then be
    periodic with the same period. Open reference: beyond the domain the surface continues as a
    straight extrusion of the end cross-section along the end tangent (frame and profiles frozen,
    ``F_r`` linear): ``F`` is continuous there and ``∂F/∂τ_r`` jumps, as it does at the knots.
    """

    def __init__(
        self,
        reference: Curve,
        formation: Curve,
        *,
        scale: C2Profile | float = 1.0,
        rotation: C2Profile | float = 0.0,
        theta0: float = 0.0,
        k_min: float = 0.1,
        pieces: int = 64,
        tol: float = 1e-11,
    ) -> None:
        for name, c in (("reference", reference), ("formation", formation)):
            if not (callable(getattr(c, "derivatives", None)) and hasattr(c, "domain")
                    and hasattr(c, "closed")):
                raise GuidanceTypeError(
                    f"{name} must be a Curve (derivatives(tau, order), domain, closed); "
                    f"got {type(c).__name__}"
                )
        self.reference, self.formation = reference, formation
        a, b = (float(x) for x in reference.domain)
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            raise ParameterError(f"reference.domain must be finite with a < b, got {reference.domain}")
        self.domain_r = (a, b)
        self.closed_r = bool(reference.closed)
        self.period_r = b - a if self.closed_r else math.inf
        self.domain_f = tuple(float(x) for x in formation.domain)
        self.closed_f = bool(formation.closed)
        self.k_min = positive("k_min", k_min)
        try:
            self.theta0 = float(theta0)
        except (TypeError, ValueError) as exc:
            raise GuidanceTypeError(f"theta0 must be a number, got {type(theta0).__name__}") from exc
        if not math.isfinite(self.theta0):
            raise ParameterError(f"theta0 must be finite, got {theta0!r}")
        if not isinstance(pieces, int) or pieces < 1:
            raise ParameterError(f"pieces must be a positive integer, got {pieces!r}")
        self.tol = positive("tol", tol)
        self.scale = as_profile("scale", scale)
        self.rotation = as_profile("rotation", rotation)
        for name, prof in (("scale", self.scale), ("rotation", self.rotation)):
            if self.closed_r and not prof.is_constant and not (
                prof.periodic and abs(prof.period - self.period_r) <= 1e-9 * self.period_r
            ):
                raise ParameterError(
                    f"{name} must be constant or periodic with the reference period "
                    f"{self.period_r!r} on a closed reference curve, got {prof!r}"
                )
        kmin, where = self.scale.minimum(a, b)
        if kmin < self.k_min:
            at = "everywhere" if self.scale.is_constant else f"at τ_r = {where!r}"
            raise ParameterError(
                f"scale must be >= k_min = {self.k_min!r} on the reference domain; its minimum is "
                f"{kmin!r} {at}"
            )
        self._k_const = self.scale.constant_value
        self._b_const = self.rotation.constant_value
        # the reference as a HermiteCurve when it is one (its segments become the pieces)
        self._hermite_ref = reference if isinstance(reference, HermiteCurve) else None
        # the package's own curves skip re-validating tau (already checked here)
        own = (HermiteCurve, Line, Circle, AppendixACurve)
        self._ref_eval = reference.evaluate if isinstance(reference, own) else (
            lambda t, order: reference.derivatives(t, order)
        )
        self._form_eval = formation.evaluate if isinstance(formation, own) else (
            lambda t, order: formation.derivatives(t, order)
        )
        self._build(pieces)

    def __repr__(self) -> str:
        return (
            f"PTFrameSurface(reference={self.reference!r}, formation={self.formation!r}, "
            f"scale={self.scale!r}, rotation={self.rotation!r}, theta0={self.theta0!r})"
        )

    # -- construction ----------------------------------------------------------------------------
    def _derivs(self, tau: np.ndarray, sub: np.ndarray) -> np.ndarray:
        """Reference ``[F, F', F'', F''']`` ``(4, J, K, 3)`` at ``tau`` ``(J, K)`` of sub-intervals
        ``sub`` ``(J,)``; Hermite curves use the sub-interval's own segment (left limits at knots)."""
        ref = self._hermite_ref
        if ref is not None:
            seg = self._seg_of[sub][:, None]
            s = tau - ref.knots[seg]
            c = ref.coefficients[seg]  # (J, 1, 4, 3)
            c0, c1, c2, c3 = (c[..., k, :] for k in range(4))
            s = s[..., None]
            return np.stack(
                [
                    c0 + s * (c1 + s * (c2 + s * c3)),
                    c1 + s * (2 * c2 + 3 * s * c3),
                    2 * c2 + 6 * s * c3,
                    6 * c3 * np.ones_like(s),
                ]
            )
        return self.reference.derivatives(tau.ravel(), 3).reshape(4, *tau.shape, 3)

    def _build(self, n_pieces: int) -> None:
        a, b = self.domain_r
        ref = self._hermite_ref
        if ref is not None:
            breaks = np.asarray(ref.knots, dtype=float).copy()
        else:
            breaks = np.linspace(a, b, n_pieces + 1)
        self._seg_of = np.arange(breaks.size - 1)  # segment of each piece (Hermite)
        # 1. pieces with a fixed helper axis each
        probe = np.linspace(0.0, 1.0, 17)
        for _ in range(40):
            lo, hi = breaks[:-1], breaks[1:]
            tau = lo[:, None] + (hi - lo)[:, None] * probe
            d = self._derivs(tau, np.arange(lo.size))
            sig = np.linalg.norm(d[1], axis=-1)
            scale = float(np.max(sig))
            if not np.all(np.isfinite(sig)) or np.min(sig) <= 1e-12 * scale:
                j = np.unravel_index(np.argmin(sig), sig.shape)
                raise ParameterError(
                    f"reference has zero speed ‖F_r'‖ near τ_r = {tau[j]!r}: its tangent, hence the "
                    f"PT frame, is undefined there"
                )
            t = d[1] / sig[..., None]
            quality = np.max(np.abs(t @ _AXES.T), axis=1)  # (P, 7)
            axis = np.argmin(quality, axis=1)
            bad = quality[np.arange(axis.size), axis] > _AXIS_LIMIT
            if not np.any(bad):
                break
            breaks, (self._seg_of,) = self._split(breaks, bad, (self._seg_of,))
        else:
            raise ParameterError("reference turns too sharply: could not choose PT-frame helper axes")
        piece = np.arange(axis.size)
        # 2. sub-intervals (two per piece to start), refined until θ interpolates to tol
        br = np.empty(2 * axis.size + 1)
        br[0::2], br[1::2] = breaks, 0.5 * (breaks[:-1] + breaks[1:])
        br[-1] = breaks[-1]
        piece, seg, axis = (np.repeat(x, 2) for x in (piece, self._seg_of, axis))
        for _ in range(60):
            self._seg_of = seg
            coef, err, extra = self._theta(br, axis, piece)
            bad = err > self.tol
            if not np.any(bad):
                break
            br, (piece, seg, axis) = self._split(br, bad, (piece, seg, axis))
        else:
            raise ParameterError(f"could not integrate the PT frame to tol={self.tol!r}")
        self._seg_of = seg
        self.holonomy = 0.0
        self.twist_rate = 0.0
        if self.closed_r:
            hol = extra["holonomy"]
            self.holonomy = hol
            self.twist_rate = -hol / (b - a)
            coef[:, 0] += self.twist_rate * (br[:-1] - a)
            coef[:, 1] += self.twist_rate
        self.theta_error = float(np.max(err))
        self.n_subintervals = int(axis.size)
        self.n_pieces = int(piece[-1] + 1)
        self._breaks = br
        self._inner = br[1:-1] - a  # interior breaks relative to the start
        self._starts = br[:-1] - a
        self._length = b - a
        self._table = self._make_table(coef, _AXES[axis], br)

    @staticmethod
    def _split(
        br: np.ndarray, bad: np.ndarray, arrays: tuple[np.ndarray, ...]
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """Halve the intervals flagged ``bad``; per-interval ``arrays`` follow the split."""
        mids = 0.5 * (br[:-1] + br[1:])[bad]
        new = np.sort(np.concatenate([br, mids]))
        rep = 1 + bad.astype(int)
        return new, tuple(np.repeat(x, rep) for x in arrays)

    def _theta(
        self, br: np.ndarray, axis: np.ndarray, piece: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
        """Quintic coefficients of θ per sub-interval, their interpolation error, and holonomy."""
        lo, h = br[:-1], np.diff(br)
        j = np.arange(lo.size)
        ax = _AXES[axis][:, None, :]
        # Gauss-Legendre nodes on the whole sub-interval and on [lo, lo + f h] for the check
        frac = np.concatenate([_GL_X, (_CHECK[:, None] * _GL_X).ravel(), [0.0, 1.0]])
        tau = lo[:, None] + h[:, None] * frac
        d = self._derivs(tau, j)
        t, omega, domega = _twist(d, ax)
        ng = _GL_X.size
        integral = -h * (omega[:, :ng] @ _GL_W)  # ∫ θ' over each sub-interval
        t_lo, t_hi = t[:, -2], t[:, -1]
        # angle jumps where the helper axis changes, keeping N1 continuous
        jump = np.zeros(lo.size)
        new = np.flatnonzero(piece[1:] != piece[:-1]) + 1
        if new.size:
            u_prev, _ = _basis(t_lo[new], _AXES[axis[new - 1]])
            u_next, v_next = _basis(t_lo[new], _AXES[axis[new]])
            jump[new] = _angle_in(u_prev, u_next, v_next)
        # initial angle: Frenet principal normal at the start (U where the curvature vanishes)
        d0 = d[:, 0, -2]
        sig0 = np.linalg.norm(d0[1])
        t0 = d0[1] / sig0
        tp0 = (d0[2] - (d0[2] @ t0) * t0) / sig0
        u0, v0 = _basis(t0, _AXES[axis[0]])
        length = sig0 * (br[-1] - br[0])
        normal = tp0 if np.linalg.norm(tp0) / sig0 * length > 1e-8 else u0
        theta_start = float(_angle_in(normal, u0, v0)) + self.theta0
        theta_lo = theta_start + np.concatenate([[0.0], np.cumsum(integral[:-1] + jump[1:])])
        theta_hi = theta_lo + integral
        coef = _quintic(h, theta_lo, -omega[:, -2], -domega[:, -2], theta_hi, -omega[:, -1], -domega[:, -1])
        # check against the integral from lo to lo + f h at the check fractions
        part = omega[:, ng:-2].reshape(lo.size, _CHECK.size, ng) @ _GL_W
        exact = theta_lo[:, None] - h[:, None] * _CHECK * part
        err = np.abs(_poly(coef, h[:, None] * _CHECK) - exact).max(axis=1)
        extra = {"holonomy": 0.0}
        if self.closed_r:
            # N1 at the end, read in the start basis (same tangent: the curve closes C¹)
            u_end, v_end = _basis(t_hi[-1], _AXES[axis[-1]])
            n1_end = math.cos(theta_hi[-1]) * u_end + math.sin(theta_hi[-1]) * v_end
            extra["holonomy"] = _wrap(float(_angle_in(n1_end, u0, v0)) - theta_start)
        return coef, err, extra

    def _make_table(self, coef: np.ndarray, ax: np.ndarray, br: np.ndarray) -> np.ndarray:
        """Per sub-interval matrix ``(J, 6, K)``: ``[1, s, …, s⁵] @ table[j]`` is a row of data at
        ``s = τ_r - br[j]``.

        Hermite reference (``K = 19``): ``F_r' (0:3), a (3:6), F_r' × a (6:9), F_r (9:12)``, then
        ``‖F_r'‖², F_r'·a, F_r''·a, F_r''·F_r', F_r''·(F_r' × a), θ, θ'`` (12..18): with ``a``
        constant per sub-interval all of them are polynomials of degree <= 5 in ``s``. Analytic
        reference (``K = 5``): ``a (0:3), θ, θ'``.
        """
        j = coef.shape[0]
        dth = np.zeros((j, 6))
        dth[:, :5] = coef[:, 1:] * np.arange(1.0, 6.0)
        axis_rows = np.zeros((j, 6, 3))
        axis_rows[:, 0] = ax
        ref = self._hermite_ref
        if ref is None:
            cols = [axis_rows, coef[:, :, None], dth[:, :, None]]
            return np.ascontiguousarray(np.concatenate(cols, axis=2))
        c = ref.coefficients[self._seg_of]  # (J, 4, 3) around the segment's knot
        delta = (br[:-1] - ref.knots[self._seg_of])[:, None]
        # re-centre the cubic at the sub-interval start: d_m = F^(m)(lo) / m!
        d = np.stack(
            [
                c[:, 0] + delta * (c[:, 1] + delta * (c[:, 2] + delta * c[:, 3])),
                c[:, 1] + delta * (2 * c[:, 2] + 3 * delta * c[:, 3]),
                c[:, 2] + 3 * delta * c[:, 3],
                c[:, 3],
            ],
            axis=1,
        )  # (J, 4, 3)
        e = d[:, 1:] * np.array([1.0, 2.0, 3.0])[:, None]  # F' coefficients (J, 3, 3)
        g = d[:, 2:] * np.array([2.0, 6.0])[:, None]  # F'' coefficients (J, 2, 3)
        ea = _cross(e, ax[:, None, :])  # F' × a coefficients

        def vec(x: np.ndarray) -> np.ndarray:
            out = np.zeros((j, 6, 3))
            out[:, : x.shape[1]] = x
            return out

        def conv(x: np.ndarray, y: np.ndarray) -> np.ndarray:
            out = np.zeros((j, 6, 1))
            for p in range(x.shape[1]):
                for q in range(y.shape[1]):
                    out[:, p + q, 0] += _dot(x[:, p], y[:, q])
            return out

        a_poly = ax[:, None, :]
        cols = [
            vec(e), axis_rows, vec(ea), vec(d),
            conv(e, e), conv(e, a_poly), conv(g, a_poly), conv(g, e), conv(g, ea),
            coef[:, :, None], dth[:, :, None],
        ]
        return np.ascontiguousarray(np.concatenate(cols, axis=2))

    # -- evaluation ------------------------------------------------------------------------------
    def _core(self, tr: np.ndarray) -> tuple:
        """Reference and frame data at validated ``τ_r`` ``(n,)``, component-major.

        Returns ``C = [F_r'; a; F_r' × a; F_r]`` ``(4, 3, n)`` and the weights ``(1/‖F'‖,
        (a·T)/(‖F'‖ ρ), 1/ρ, 1/(‖F'‖ ρ))`` with ``ρ = ‖a - (a·T)T‖``: the base frame
        ``T = F'/‖F'‖, U = (a - (a·T)T)/ρ, V = T × U = (F' × a)/(‖F'‖ ρ)`` in terms of the rows of
        ``C``. Then ``θ, T'·U, T'·V, tw`` ``(n,)`` with ``tw = θ' + ω`` the implemented ``N1'·N2``
        (the holonomy twist rate, plus the θ interpolation error); the wrapped or clamped ``τ_r``;
        and for open curves the distance beyond the domain and a 0/1 inside mask (else ``None``).
        """
        a = self.domain_r[0]
        x = tr - a if a else tr
        inside = ext = None
        if self.closed_r:
            x = np.mod(x, self.period_r)
        else:
            xc = np.minimum(np.maximum(x, 0.0), self._length)
            ext = x - xc
            if ext.any():
                inside = (ext == 0.0).astype(float)
                x = xc
            else:
                ext = None
        j = np.searchsorted(self._inner, x, side="right")  # clamped to 0..J-1
        row = ((x - self._starts[j])[:, None, None] ** _POW6 @ self._table[j])[:, 0]
        r = np.ascontiguousarray(row.T)  # (K, n): rows are contiguous from here on
        if self._hermite_ref is not None:
            c = r[:12].reshape(4, 3, -1)
            sig2, f1a, f2a, f2f1, trip, th, dth = r[12:19]
        else:
            d = self._ref_eval(x + a, 2).transpose(0, 2, 1)  # (3, 3, n)
            fr, f1, f2 = d
            ax, th, dth = r[:3], r[3], r[4]
            f1xa = _cross0(f1, ax)
            c = np.stack([f1, ax, f1xa, fr])
            sig2, f1a, f2a, f2f1, trip = (
                (p * q).sum(axis=0) for p, q in ((f1, f1), (f1, ax), (f2, ax), (f2, f1), (f2, f1xa))
            )
        inv = sig2**-0.5  # 1 / ‖F'‖
        u = f1a * inv  # a·T
        rq = (1.0 - u * u) ** -0.5  # 1 / ρ
        w = inv * rq
        tpu = (f2a - f2f1 * inv * u) * w  # T'·U
        tpv = trip * w * inv  # T'·V
        tw = dth - u * rq * tpv  # θ' + ω, ω = -(a·T)(T'·V)/ρ
        if inside is not None:
            tpu, tpv, tw = tpu * inside, tpv * inside, tw * inside
        return c, (inv, u * w, rq, w), th, tpu, tpv, tw, x + a, ext, inside

    @overload
    def frame(self, tau_r: object, *, derivative: Literal[False] = False) -> np.ndarray: ...
    @overload
    def frame(self, tau_r: object, *, derivative: Literal[True]) -> tuple[np.ndarray, np.ndarray]: ...
    @overload
    def frame(self, tau_r: object, *, derivative: bool) -> np.ndarray | tuple[np.ndarray, np.ndarray]: ...
    def frame(self, tau_r: object, *, derivative: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """PT frame ``M = [T N1 N2]`` (columns) at ``tau_r`` ``(n,)``: ``(n, 3, 3)``.

        With ``derivative=True`` also ``dM/dτ_r`` ``(n, 3, 3)`` as used in the Jacobian (eq. (30)):
        ``T' = (F'' - (F''·T)T)/‖F'‖``, ``N1' = -(T'·N1)T + tw N2``, ``N2' = -(T'·N2)T - tw N1``
        with ``tw`` the holonomy twist rate (plus the θ interpolation error).
        """
        tr = as_float_array("tau_r", tau_r, (None,))
        c, (inv, uw, rq, w), th, tpu, tpv, tw, _, _, _ = self._core(tr)
        t, uu, vv = inv * c[0], rq * c[1] - uw * c[0], w * c[2]  # (3, n) each
        cs, sn = np.cos(th), np.sin(th)
        n1, n2 = cs * uu + sn * vv, cs * vv - sn * uu
        m = np.stack([t, n1, n2], axis=1).transpose(2, 0, 1)  # (n, 3 xyz, 3 columns)
        if not derivative:
            return m
        tp = tpu * uu + tpv * vv
        k1, k2 = (tp * n1).sum(axis=0), (tp * n2).sum(axis=0)
        dm = np.stack([tp, -k1 * t + tw * n2, -k2 * t - tw * n1], axis=1).transpose(2, 0, 1)
        return m, dm

    def f_and_jacobian(self, tau: object) -> tuple[np.ndarray, np.ndarray]:
        """``f(tau)`` ``(n, 3)`` and ``jacobian(tau)`` ``(n, 3, 2)`` from shared work."""
        tt = as_float_array("tau", tau, (None, 2))
        c, (inv, uw, rq, w), th, tpu, tpv, tw, tr, ext, inside = self._core(tt[:, 0])
        # formation point and slope by component: x[i] = [f_i, f_i'] (3, 2, n)
        x = np.ascontiguousarray(self._form_eval(tt[:, 1], 1).transpose(2, 0, 1))
        dk = None
        if self._k_const is not None:
            if self._k_const != 1.0:
                x *= self._k_const
        else:
            kv = self.scale.evaluate(tr)
            x *= kv[0]
            dk = kv[1] / kv[0] if inside is None else kv[1] / kv[0] * inside
        phi = th
        if self._b_const is not None:
            if self._b_const:
                phi = th + self._b_const
        else:
            bv = self.rotation.evaluate(tr)
            phi = th + bv[0]
            tw = tw + (bv[1] if inside is None else bv[1] * inside)
        cs, sn = np.cos(phi), np.sin(phi)
        # y[row, column, n]: columns [value, ∂/∂τ_r, ∂/∂τ_f] as combinations of the rows of C.
        # In (T, U, V) components the value is g = k R(θ + β) F_f and ∂g/∂τ_r = A g + (k'/k) g,
        # A the skew Cartan matrix of (T'·U, T'·V, tw + β') (eq. (30) plus the twist).
        y = np.empty((4, 3, tt.shape[0]))
        x1, x2 = x[1], x[2]
        y[0, ::2] = x[0]
        y[1, ::2] = cs * x1 - sn * x2
        y[2, ::2] = sn * x1 + cs * x2
        g0, g1, g2 = y[0, 0], y[1, 0], y[2, 0]
        y[0, 1] = -(tpu * g1 + tpv * g2)
        y[1, 1] = tpu * g0 - tw * g2
        y[2, 1] = tpv * g0 + tw * g1
        if dk is not None:
            y[:3, 1] += dk * y[:3, 0]
        # (T, U, V) -> rows [F'; a; F' × a]; the row F_r enters the value with weight 1
        y[0] *= inv
        y[0] -= uw * y[1]
        y[1] *= rq
        y[2] *= w
        y[0, 1] += 1.0  # ∂F_r/∂τ_r = F_r'
        y[3, 0] = 1.0
        y[3, 1:] = 0.0
        if ext is not None:
            y[0, 0] += ext  # straight extension beyond the ends: F_r + ext F_r'
        out = np.einsum("rkn,rcn->nkc", c, y)
        return out[:, :, 0], out[:, :, 1:]

    def f(self, tau: object) -> np.ndarray:
        """Points ``(n, 2) -> (n, 3)``."""
        return self.f_and_jacobian(tau)[0]

    def jacobian(self, tau: object) -> np.ndarray:
        """``[∂F/∂τ_r, ∂F/∂τ_f]``, ``(n, 2) -> (n, 3, 2)``."""
        return self.f_and_jacobian(tau)[1]


#: Appendix B reference points (the columns of the paper's 3 x 9 matrix), ENU metres
APPENDIX_B_POINTS = np.array(
    [
        [280, 440, 800, 910, 1000, 880, 440, 320, 240],
        [80, -40, 80, 180, 560, 880, 880, 720, 480],
        [100, 100, 100, 140, 140, 100, 100, 100, 80],
    ],
    dtype=float,
).T

_APPENDIX_A_FORMATION = np.array(
    [[0, 40, 10], [0, -40, 10], [0, -40, -10], [0, 40, -10]], dtype=float
)


def appendix_a_surface(n: int = 100) -> PTFrameSurface:
    """Ablation-study surface of Appendix A (scale 1, rotation 0, ``θ0 = 0``).

    Reference: :meth:`HermiteCurve.fit` (eq. (42), closed) of ``n = 100`` samples of
    :class:`~guidance.curves.AppendixACurve` at ``ω = 2π(i-1)/n``; ``τ_r`` is periodic with period
    ≈ 28496.37 (10 × the sample polygon's length). Formation: the closed fit of the rectangle
    ``[[0, 40, 10], [0, -40, 10], [0, -40, -10], [0, 40, -10]]``; ``τ_f`` is periodic with period
    2000 (corners at ``τ_f = 0, 800, 1000, 1800``). The reference is planar, so ``N2 = ±z`` and the
    holonomy is zero.
    """
    omega = 2.0 * np.pi * np.arange(n) / n
    reference = HermiteCurve.fit(AppendixACurve()(omega), closed=True)
    formation = HermiteCurve.fit(_APPENDIX_A_FORMATION, closed=True)
    return PTFrameSurface(reference, formation, scale=1.0, rotation=0.0, theta0=0.0)


def appendix_b_surface(*, closed: bool = False, fitted_formation: bool = True,
                       formation_samples: int = 100) -> PTFrameSurface:
    """SITL surface of Appendix B: a strip along the reference curve (scale 1, rotation 0).

    Reference: :meth:`HermiteCurve.fit` (eq. (42)) of the 9 points of Appendix B, open as printed
    (``τ_r ∈ [0, ≈ 23617.98]``, 10 × the polygon's length) or ``closed`` (the points ring the field).
    Formation: the radius-30 circle ``f = [30 cos ω, 30 sin ω, 0]`` in the frame's
    ``(f1, f2) = (T, N1)`` plane, by default "obtained by fitting a circle" as the paper says
    (:func:`~guidance.curves.fitted_circle`, ``τ_f`` period ≈ 1885, 10 × its polygon's length);
    with ``fitted_formation=False`` the analytic ``Circle(30)`` (``τ_f`` in radians, period 2π),
    whose ``‖∂F/∂τ_f‖ = 30`` is 300 × the reference's and makes the decoupled term's physical part
    (``-J Jᵀ K φ``) dominate with the paper's gains (docs/ptframe.md).
    """
    reference = HermiteCurve.fit(APPENDIX_B_POINTS, closed=closed)
    formation = fitted_circle(30.0, formation_samples) if fitted_formation else Circle(30.0)
    return PTFrameSurface(reference, formation, scale=1.0, rotation=0.0, theta0=0.0)
