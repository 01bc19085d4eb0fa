"""Obstacle-aware PT-frame surfaces: the planning workflow of Remark 5 (Sec. III.C).

Starting from ``k = 1``, ``β = 0`` on surface (35), repeat: sample the surface densely, take the
worst point (least clearance to the obstacles, below ``d_safe``) and its ``τ_r*``, find the
``(k*, β*)`` closest to ``(k(τ_r*), β(τ_r*))`` for which the cross-section at ``τ_r*`` clears every
obstacle, insert ``(τ_r*, k*, β*)`` into the knot lists and rebuild the C² profiles; stop when the
whole sampling clears ``d_safe`` or after ``max_iterations``. See ``docs/planning.md``.

Choices beyond the paper (reasons in the docs):

- Anchors. A C² cubic spline is global: one changed knot moves the spline everywhere, most over
  long knot intervals. The profiles therefore interpolate, besides the planned knots, anchor knots
  ``k = 1, β = 0``: a background grid every ``transition_m`` metres of reference arc length, minus
  those closer than ``transition_m`` to a planned knot, plus one anchor ``transition_m`` before and
  after each run of planned knots. A change then fades over one ``transition_m`` interval, and
  what leaks past the anchors decays by about 0.27 per knot interval.
- Sampling guard. Signed distance is 1-Lipschitz and a cell's points are within half its longest
  diagonal of a corner, so a sample must clear ``d_safe`` plus the largest half-diagonal of its
  cells (second-order surface curvature inside a cell is neglected). Samples that fail only
  because of this guard are re-checked on a 6x finer local grid with its own guard.
- Cross-section problem. The feasible ``(k, β)`` set can be non-convex or split (tilt either way),
  so a grid over ``[k_lo, k_max] × [-β_max, β_max]`` finds feasible points first; SLSQP then
  polishes from the best of them and from the current values, with one constraint per obstacle and
  cross-section (the least over its τ_f samples). Candidates are verified on every sample. No
  feasible grid point and no SLSQP success: infeasible.
- A knot's ``(k, β)`` must clear all sampled cross-sections within ``window_m`` of it (the spline
  is nearly constant there), so the next worst point is not right beside it; a worst point that
  close anyway tightens the knot (margin + ``margin_m``) instead of adding a near-duplicate.
- ``k >= k_min`` must hold between knots too: an undershoot gets a floor knot on the chord of its
  neighbours (at least ``k_lo``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TypedDict

import numpy as np
from scipy.optimize import minimize

from ._validation import as_float_array, count, positive
from .curves import C2Profile, Curve
from .errors import GuidanceTypeError, ParameterError
from .obstacles import Obstacle, check_obstacles, signed_distances
from .ptframe import PTFrameSurface

__all__ = [
    "Collision",
    "PlanKnot",
    "PlanResult",
    "PlanSettings",
    "PlanStep",
    "SurfacePlanner",
    "plan_surface",
    "surface_clearance",
]


@dataclass(frozen=True)
class PlanSettings:
    """Planner parameters (lengths in metres, angles in radians).

    ``d_safe``: required clearance; ``k_min``/``k_max``: bounds on the scale (``k_min`` is also the
    surface's); ``beta_max``: bound on the knots' ``|β|`` (the C² spline between knots may exceed it by
    a fraction of a degree, docs/planning.md); ``spacing_m``: τ_r sampling step along the
    reference; ``n_tau_f``: τ_f samples per cross-section; ``transition_m``: anchor spacing (the
    length over which a change fades); ``window_m``: a knot's ``(k, β)`` must clear every sampled
    cross-section within ``window_m`` of it, and a worst point that close tightens the knot;
    ``margin_m``: clearance asked beyond ``d_safe + h`` at a new knot (and added per tightening);
    ``k_slack``: the optimizer keeps ``k >= k_min + k_slack`` so spline undershoot stays above
    ``k_min``; ``max_iterations``; ``grid_k``, ``grid_beta``: search grid of the cross-section
    problem; ``theta0``: the surface's initial frame angle.
    """

    d_safe: float = 5.0
    k_min: float = 0.3
    k_max: float = 1.0
    beta_max: float = math.pi / 2
    spacing_m: float = 1.5
    n_tau_f: int = 96
    transition_m: float = 80.0
    window_m: float = 6.0
    margin_m: float = 0.5
    k_slack: float = 0.05
    max_iterations: int = 200
    grid_k: int = 22
    grid_beta: int = 37
    theta0: float = 0.0

    def __post_init__(self) -> None:
        for name in ("d_safe", "k_slack", "margin_m"):
            object.__setattr__(self, name, positive(name, getattr(self, name), allow_zero=True))
        for name in ("k_min", "k_max", "beta_max", "spacing_m", "transition_m", "window_m"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        if not self.k_max >= self.k_min + self.k_slack:
            raise ParameterError(
                f"k_max must be >= k_min + k_slack = {self.k_min + self.k_slack!r}, got {self.k_max!r}"
            )
        if self.beta_max > math.pi:
            raise ParameterError(f"beta_max must be <= π, got {self.beta_max!r}")
        for name, lo in (("n_tau_f", 8), ("max_iterations", 0), ("grid_k", 2), ("grid_beta", 3)):
            object.__setattr__(self, name, count(name, getattr(self, name), lo))
        th = self.theta0
        if isinstance(th, bool) or not isinstance(th, int | float) or not math.isfinite(th):
            raise ParameterError(f"theta0 must be a finite number, got {th!r}")

    @property
    def k_lo(self) -> float:
        """Smallest scale the optimizer uses."""
        return self.k_min + self.k_slack


@dataclass(frozen=True)
class PlanKnot:
    """One knot of the planned profiles; ``kind`` is ``"planned"``, ``"floor"`` or ``"anchor"``."""

    tau_r: float
    k: float
    beta: float
    kind: str
    margin_m: float = 0.0


@dataclass(frozen=True)
class PlanStep:
    """One iteration: the worst point found and what was done about it.

    ``action``: ``"insert"`` (new knot at ``knot_tau_r = tau_r``), ``"tighten"`` (an existing knot
    re-solved with a larger margin), ``"floor"`` (a knot lifting ``k`` back above ``k_min``),
    ``"clear"`` (nothing to do), ``"infeasible"`` or ``"stop"`` (iteration limit).
    """

    iteration: int
    worst_clearance_m: float
    tau_r: float
    tau_f: float
    obstacle: str
    action: str
    knot_tau_r: float = math.nan
    k_before: float = math.nan
    beta_before: float = math.nan
    k: float = math.nan
    beta: float = math.nan


class _StepHead(TypedDict):
    """The fields of a :class:`PlanStep` known before the iteration acts."""

    iteration: int
    worst_clearance_m: float
    tau_r: float
    tau_f: float
    obstacle: str


@dataclass(frozen=True)
class Collision:
    """An obstacle the final sampled surface still comes closer to than ``d_safe + h``."""

    obstacle: str
    clearance_m: float
    tau_r_min: float
    tau_r_max: float
    point: tuple[float, float, float]


@dataclass(frozen=True)
class PlanResult:
    """Outcome of :func:`plan_surface`.

    ``surface`` is the planned :class:`PTFrameSurface` (the last valid one if planning failed);
    ``clear`` holds when every sample clears ``d_safe + sampling_guard_m``; ``status`` is
    ``"clear"``, ``"infeasible"`` or ``"iteration-limit"`` and ``message`` says why in words.
    Clearances are signed distances to the nearest uninflated obstacle over the planner's
    sampling (``initial_*`` for ``k = 1, β = 0``); ``reference_min_clearance_m`` is that of the
    reference curve itself. ``knots`` are all knots of ``scale`` and ``rotation`` (anchors too).
    """

    surface: PTFrameSurface
    scale: C2Profile
    rotation: C2Profile
    clear: bool
    status: str
    message: str
    d_safe: float
    min_clearance_m: float
    initial_min_clearance_m: float
    reference_min_clearance_m: float
    sampling_guard_m: float
    iterations: int
    knots: tuple[PlanKnot, ...]
    history: tuple[PlanStep, ...]
    collisions: tuple[Collision, ...]
    n_tau_r: int
    n_tau_f: int
    wall_s: float
    settings: PlanSettings = field(repr=False, default_factory=PlanSettings)

    @property
    def planned_knots(self) -> tuple[PlanKnot, ...]:
        return tuple(kn for kn in self.knots if kn.kind != "anchor")


def surface_clearance(
    surface: object, obstacles: Sequence[Obstacle], tau_r: object, tau_f: object
) -> np.ndarray:
    """Signed distance to the nearest obstacle on the grid ``tau_r × tau_f``: ``(n_r, n_f)``."""
    tr = as_float_array("tau_r", tau_r, (None,))
    tf = as_float_array("tau_f", tau_f, (None,))
    f = getattr(surface, "f", None)
    if not callable(f):
        raise GuidanceTypeError(f"surface must have f(tau); got {type(surface).__name__}")
    obs = check_obstacles(obstacles)
    grid = np.stack(np.meshgrid(tr, tf, indexing="ij"), axis=-1).reshape(-1, 2)
    out = np.full(grid.shape[0], np.inf)
    for lo in range(0, grid.shape[0], 200_000):  # bounded memory on very dense checks
        pts = f(grid[lo : lo + 200_000])
        if obs:
            out[lo : lo + 200_000] = signed_distances(obs, pts).min(axis=0)
    return out.reshape(tr.size, tf.size)


# -- the planner -------------------------------------------------------------------------------


@dataclass
class _Knot:
    s: float  # arc length along the reference
    k: float
    beta: float
    kind: str
    margin: float


class SurfacePlanner:
    """The sampling of one planning run: the reference's arc-length table, the τ_r and τ_f sample
    grids, their frames and :meth:`points`, the surface points of any scale and rotation rows, which
    :func:`plan_surface` checks against the obstacles."""

    def __init__(self, reference: Curve, formation: Curve, obstacles: tuple[Obstacle, ...],
                 st: PlanSettings) -> None:
        self.st = st
        self.reference, self.formation, self.obstacles = reference, formation, obstacles
        # k = 1, β = 0 surface: its frame is the planned surface's (k, β do not enter M)
        self.base = PTFrameSurface(reference, formation, theta0=st.theta0, k_min=st.k_min)
        a, b = self.base.domain_r
        self.a, self.b, self.closed = a, b, self.base.closed_r
        # arc length table on a fine grid (for spacing and anchors in metres)
        n_fine = 20_001
        t = np.linspace(a, b, n_fine)
        speed = np.linalg.norm(reference.derivatives(t, 1)[1], axis=1)
        s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
        self.t_fine, self.s_fine, self.length = t, s, float(s[-1])
        self.speed_ends = (float(speed[0]), float(speed[-1]))
        n_r = max(math.ceil(self.length / st.spacing_m), 4)
        s_samp = np.linspace(0.0, self.length, n_r, endpoint=False) if self.closed else np.linspace(
            0.0, self.length, n_r + 1
        )
        self.s_r = s_samp
        self.tau_r = self.tau_of(s_samp)
        fa, fb = self.base.domain_f
        closed_f = self.base.closed_f
        self.tau_f = np.linspace(fa, fb, st.n_tau_f, endpoint=not closed_f)
        self.ff = np.asarray(formation.derivatives(self.tau_f, 0)[0])  # (n_f, 3)
        self.r_f = float(np.max(np.linalg.norm(self.ff, axis=1)))
        self.r_f_bound = 1.02 * self.r_f  # between τ_f samples ‖F_f‖ may exceed the sampled max
        self.fr, self.m = self._frames(self.tau_r)
        self.ref_clear = self._clear_rows(self.fr[:, None, :])[:, 0] if obstacles else np.full(
            self.tau_r.size, np.inf
        )

    # geometry
    def tau_of(self, s: np.ndarray) -> np.ndarray:
        """τ_r at arc length ``s``; beyond an open reference's ends, along the end tangents."""
        t = np.interp(s, self.s_fine, self.t_fine)
        if not self.closed:
            t = np.where(s < 0.0, self.a + s / self.speed_ends[0], t)
            t = np.where(s > self.length, self.b + (s - self.length) / self.speed_ends[1], t)
        return t

    def s_of(self, tau: float) -> float:
        x = tau
        if self.closed:
            x = self.a + (tau - self.a) % (self.b - self.a)
        return float(np.interp(x, self.t_fine, self.s_fine))

    def _frames(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fr = np.asarray(self.reference.derivatives(tau, 0)[0])
        return fr, self.base.frame(tau)

    def points(self, fr: np.ndarray, m: np.ndarray, k: np.ndarray, beta: np.ndarray) -> np.ndarray:
        """Surface points ``(n, n_f, 3)`` for rows with ``F_r`` ``(n, 3)``, ``M`` ``(n, 3, 3)``."""
        f1, f2, f3 = self.ff[:, 0], self.ff[:, 1], self.ff[:, 2]
        c, s = np.cos(beta)[:, None], np.sin(beta)[:, None]
        g2, g3 = c * f2 - s * f3, s * f2 + c * f3  # R_x(β) F_f, (n, n_f)
        t, n1, n2 = m[:, None, :, 0], m[:, None, :, 1], m[:, None, :, 2]
        off = f1[None, :, None] * t + g2[..., None] * n1 + g3[..., None] * n2
        return fr[:, None, :] + k[:, None, None] * off

    def _clear_rows(self, pts: np.ndarray) -> np.ndarray:
        """Clearance ``(n, n_f)`` and, via :meth:`_which`, the nearest obstacle."""
        flat = pts.reshape(-1, 3)
        d = signed_distances(self.obstacles, flat)
        return d.min(axis=0).reshape(pts.shape[:2])

    def _which(self, p: np.ndarray) -> str:
        d = signed_distances(self.obstacles, p[None, :])[:, 0]
        return self.obstacles[int(np.argmin(d))].name

    def guard(self, pts: np.ndarray) -> np.ndarray:
        """Per-sample guard ``(n_r, n_f)``: the largest half-diagonal of the cells at the sample.

        Any point of a cell is within its half-diagonal of the nearest corner, so a cell whose
        corners all clear ``d_safe + guard`` clears ``d_safe`` everywhere (to second order).
        """
        q = np.concatenate([pts, pts[:, :1]], axis=1) if self.base.closed_f else pts
        if self.closed:
            q = np.concatenate([q, q[:1]], axis=0)
        d1 = np.linalg.norm(q[1:, 1:] - q[:-1, :-1], axis=-1)
        d2 = np.linalg.norm(q[1:, :-1] - q[:-1, 1:], axis=-1)
        cell = 0.5 * np.maximum(d1, d2)  # (rows - 1, cols - 1) of q
        g = np.zeros(q.shape[:2])
        for di in (0, 1):
            for dj in (0, 1):
                sl = g[di : di + cell.shape[0], dj : dj + cell.shape[1]]
                np.maximum(sl, cell, out=sl)
        if self.base.closed_f:
            g[:, 0] = np.maximum(g[:, 0], g[:, -1])
            g = g[:, :-1]
        if self.closed:
            g[0] = np.maximum(g[0], g[-1])
            g = g[:-1]
        return g

    def refine(self, ii: np.ndarray, jj: np.ndarray, scale: C2Profile, rot: C2Profile,
               factor: int = 6) -> np.ndarray:
        """Least ``clearance - guard - d_safe`` over the cells around samples ``(ii, jj)``,
        resampled ``factor`` times finer (their own, smaller guard): ``>= 0`` certifies them.

        The coarse guard is conservative where the cells are large; this keeps it from calling
        a cross-section infeasible that only the sampling made look too close.
        """
        n_r, n_f = self.tau_r.size, self.tau_f.size
        u = np.linspace(-1.0, 1.0, 2 * factor + 1)

        def around(vals: np.ndarray, idx: np.ndarray, n: int, period: float) -> np.ndarray:
            lo_i, hi_i = idx - 1, idx + 1
            if math.isfinite(period):  # wrap, shifting by a period
                lo = np.where(lo_i < 0, vals[lo_i % n] - period, vals[lo_i % n])
                hi = np.where(hi_i >= n, vals[hi_i % n] + period, vals[hi_i % n])
            else:  # an open end: the cell on that side does not exist
                lo, hi = vals[np.maximum(lo_i, 0)], vals[np.minimum(hi_i, n - 1)]
            c = vals[idx][:, None]
            return np.where(u < 0, c + u * (c - lo[:, None]), c + u * (hi[:, None] - c))

        per_r = self.b - self.a if self.closed else math.inf
        fa, fb = self.base.domain_f
        per_f = fb - fa if self.base.closed_f else math.inf
        tr = around(self.tau_r, ii, n_r, per_r)  # (n, m)
        tf = around(self.tau_f, jj, n_f, per_f)
        n, m = tr.shape
        fr, mm = self._frames(tr.ravel())
        k, beta = scale.evaluate(tr.ravel())[0], rot.evaluate(tr.ravel())[0]
        ff = np.asarray(self.formation.derivatives(tf.ravel(), 0)[0]).reshape(n, 1, m, 3)
        c, sn = np.cos(beta).reshape(n, m, 1), np.sin(beta).reshape(n, m, 1)
        f1, f2, f3 = ff[..., 0], ff[..., 1], ff[..., 2]
        g2, g3 = c * f2 - sn * f3, sn * f2 + c * f3  # (n, m, m)
        mm = mm.reshape(n, m, 1, 3, 3)
        off = f1[..., None] * mm[..., 0] + g2[..., None] * mm[..., 1] + g3[..., None] * mm[..., 2]
        pts = fr.reshape(n, m, 1, 3) + k.reshape(n, m, 1, 1) * off  # (n, m_r, m_f, 3)
        d = signed_distances(self.obstacles, pts.reshape(-1, 3)).min(axis=0).reshape(n, m, m)
        d1 = np.linalg.norm(pts[:, 1:, 1:] - pts[:, :-1, :-1], axis=-1)
        d2 = np.linalg.norm(pts[:, 1:, :-1] - pts[:, :-1, 1:], axis=-1)
        cell = 0.5 * np.maximum(d1, d2)
        g = np.zeros((n, m, m))
        for di in (0, 1):
            for dj in (0, 1):
                sl = g[:, di : di + m - 1, dj : dj + m - 1]
                np.maximum(sl, cell, out=sl)
        return (d - g - self.st.d_safe).reshape(n, -1).min(axis=1)

    def assess(self, scale: C2Profile, rot: C2Profile, every_row: bool = False) -> dict[str, np.ndarray]:
        """Points, guard, clearance and certified excess ``(n_r, n_f)`` of the current profiles.

        ``excess = clearance - guard - d_safe`` (``inf`` on rows skipped as certainly clear);
        samples failing only because of the guard are re-checked by :meth:`refine`.
        """
        st, n_r = self.st, self.tau_r.size
        k_s, b_s = scale.evaluate(self.tau_r)[0], rot.evaluate(self.tau_r)[0]
        pts = self.points(self.fr, self.m, k_s, b_s)
        guard = self.guard(pts)
        clear = np.full((n_r, st.n_tau_f), np.inf)
        excess = np.full((n_r, st.n_tau_f), np.inf)
        if self.obstacles:
            if every_row:
                rows = np.arange(n_r)
            else:  # the Lipschitz bound clears these rows by a wide margin, whatever τf
                kmax = max(float(k_s.max()), st.k_max)
                slack = self.ref_clear - 1.02 * kmax * self.r_f_bound - guard.max(axis=1) - st.d_safe
                rows = np.flatnonzero(slack < 10.0 * st.margin_m + 5.0)
            if rows.size:
                clear[rows] = self._clear_rows(pts[rows])
                excess[rows] = clear[rows] - guard[rows] - st.d_safe
            ii, jj = np.nonzero((excess < 0.0) & (clear >= st.d_safe))
            if ii.size:
                order = np.argsort(excess[ii, jj])[:4000]  # bounded work; the rest stay failing
                ii, jj = ii[order], jj[order]
                for lo in range(0, ii.size, 500):
                    sl = slice(lo, lo + 500)
                    excess[ii[sl], jj[sl]] = self.refine(ii[sl], jj[sl], scale, rot)
        return {"pts": pts, "guard": guard, "clear": clear, "excess": excess, "k": k_s, "beta": b_s}

    # profiles
    def profiles(self, knots: list[_Knot]) -> tuple[C2Profile, C2Profile, list[PlanKnot]]:
        st, length = self.st, self.length
        if not knots:
            return C2Profile.constant(1.0), C2Profile.constant(0.0), []
        w = st.transition_m
        s_p = np.array([kn.s for kn in knots])

        def dist(x: np.ndarray) -> np.ndarray:
            d = np.abs(x[:, None] - s_p[None, :])
            if self.closed:
                d = np.minimum(d, length - d)
            return d.min(axis=1)

        n_bg = max(math.ceil(length / w), 3)
        if self.closed:
            bg = np.linspace(0.0, length, n_bg, endpoint=False)
        else:
            # two more anchors past each end: the spline's not-a-knot end intervals (which damp
            # nothing) then lie outside the domain, where the surface freezes the profiles anyway
            step = length / n_bg
            bg = np.linspace(-2.0 * step, length + 2.0 * step, n_bg + 5)
        edge = np.concatenate([s_p - w, s_p + w])
        if self.closed:
            edge = np.mod(edge, length)
        else:
            edge = edge[(edge >= -2.0 * w) & (edge <= length + 2.0 * w)]
        tol = 1e-9 * max(length, 1.0)
        edge = edge[dist(edge) >= w - tol]
        if edge.size:
            edge = np.unique(np.round(edge, 9))
            de = np.abs(bg[:, None] - edge[None, :])
            if self.closed:
                de = np.minimum(de, length - de)
            bg = bg[de.min(axis=1) >= 0.5 * w]
        bg = bg[dist(bg) >= w - tol]
        anchors = np.concatenate([edge, bg])
        rows = [(float(x), 1.0, 0.0, "anchor", 0.0) for x in anchors]
        rows += [(kn.s, kn.k, kn.beta, kn.kind, kn.margin) for kn in knots]
        rows.sort(key=lambda r: r[0])
        s_all = np.array([r[0] for r in rows])
        tau = self.tau_of(s_all)
        k = np.array([r[1] for r in rows])
        beta = np.array([r[2] for r in rows])
        if self.closed:
            tau = np.append(tau, tau[0] + (self.b - self.a))
            k, beta = np.append(k, k[0]), np.append(beta, beta[0])
        scale = C2Profile(tau, k, periodic=self.closed)
        rot = C2Profile(tau, beta, periodic=self.closed)
        table = [PlanKnot(float(t_), r[1], r[2], r[3], r[4]) for t_, r in zip(tau, rows, strict=False)]
        return scale, rot, table

    # cross-section problem
    def solve(self, rows: np.ndarray, k0: float, b0: float, target: float) -> tuple[float, float] | None:
        """``(k, β)`` nearest ``(k0, b0)`` with the sampled cross-sections ``rows`` clearing
        ``target`` for the one ``(k, β)``; ``None`` if none is found."""
        st = self.st
        fr, m = self.fr[rows], self.m[rows]
        taus = rows
        reach = st.k_max * self.r_f_bound
        ref_d = signed_distances(self.obstacles, fr)  # (n_obs, len(taus))
        near = [o for o, d in zip(self.obstacles, ref_d, strict=True) if d.min() - reach < target + 1.0]
        if not near:
            return k0, b0

        def g_batch(k: np.ndarray, beta: np.ndarray) -> np.ndarray:
            """Constraint values ``(len(k), n_constraints)``, each >= 0 when satisfied."""
            n = k.size
            pts = self.points(np.repeat(fr, n, axis=0), np.repeat(m, n, axis=0),
                              np.tile(k, len(taus)), np.tile(beta, len(taus)))
            d = signed_distances(near, pts.reshape(-1, 3)) - target  # (n_obs, len(taus)*n*n_f)
            d = d.reshape(len(near), len(taus), n, -1)
            return d.transpose(2, 0, 1, 3).reshape(n, -1)

        k_grid, b_grid = np.meshgrid(np.linspace(st.k_lo, st.k_max, st.grid_k),
                                     np.linspace(-st.beta_max, st.beta_max, st.grid_beta), indexing="ij")
        kk, bb = k_grid.ravel(), b_grid.ravel()
        gmin = g_batch(kk, bb).min(axis=1)
        cost = (kk - k0) ** 2 + (bb - b0) ** 2
        starts = [(min(max(k0, st.k_lo), st.k_max), min(max(b0, -st.beta_max), st.beta_max))]
        best: tuple[float, float, float] | None = None
        feas = np.flatnonzero(gmin >= 0.0)
        if feas.size:
            j = feas[np.argmin(cost[feas])]
            best = (float(cost[j]), float(kk[j]), float(bb[j]))
            starts.insert(0, (best[1], best[2]))
        def g_rows(x: np.ndarray) -> np.ndarray:
            # one constraint per (obstacle, cross-section): the least over its τf samples. A min
            # is only piecewise smooth, but per-sample constraints (thousands) make SLSQP's
            # subproblem the bottleneck; the result is verified on every sample below anyway
            n_t = len(taus)
            return g_batch(np.array([x[0]]), np.array([x[1]]))[0].reshape(len(near) * n_t, -1).min(axis=1)

        cons = {"type": "ineq", "fun": g_rows}
        for x0 in starts:
            res = minimize(lambda x: (x[0] - k0) ** 2 + (x[1] - b0) ** 2, np.array(x0), method="SLSQP",
                           bounds=[(st.k_lo, st.k_max), (-st.beta_max, st.beta_max)],
                           constraints=[cons], options={"maxiter": 100, "ftol": 1e-10})
            x = np.clip(res.x, [st.k_lo, -st.beta_max], [st.k_max, st.beta_max])
            if g_batch(x[:1], x[1:]).min() >= -1e-6:
                c = float((x[0] - k0) ** 2 + (x[1] - b0) ** 2)
                if best is None or c < best[0]:
                    best = (c, float(x[0]), float(x[1]))
        return None if best is None else (best[1], best[2])


def plan_surface(
    reference: Curve,
    formation: Curve,
    obstacles: Sequence[Obstacle],
    settings: PlanSettings | None = None,
    progress: Callable[[int], None] | None = None,
) -> PlanResult:
    """Plan ``k(τ_r)``, ``β(τ_r)`` of surface (35) so that it clears ``obstacles`` by ``d_safe``.

    ``reference``, ``formation``: as for :class:`PTFrameSurface`; ``obstacles``: shapes with
    ``signed_distance`` (:mod:`guidance.obstacles`); ``settings``: :class:`PlanSettings`. Always
    terminates (at most ``max_iterations`` cross-section problems); ``progress``, if given, is called
    with the number of iterations done after each one.
    """
    st = PlanSettings() if settings is None else settings
    if not isinstance(st, PlanSettings):
        raise GuidanceTypeError(f"settings must be a PlanSettings, got {type(settings).__name__}")
    obs = check_obstacles(obstacles)
    start = time.perf_counter()
    pl = SurfacePlanner(reference, formation, obs, st)
    n_r = pl.tau_r.size
    knots: list[_Knot] = []
    history: list[PlanStep] = []
    scale, rot, table = pl.profiles(knots)
    valid = (scale, rot, table)
    status, message = "iteration-limit", ""
    iterations = 0
    pts0 = pl.points(pl.fr, pl.m, np.ones(n_r), np.zeros(n_r))
    initial = float(pl._clear_rows(pts0).min()) if obs else math.inf
    while True:
        ev = pl.assess(scale, rot)
        pts, guard, clear_rows, excess = ev["pts"], ev["guard"], ev["clear"], ev["excess"]
        k_s, b_s = ev["k"], ev["beta"]
        flat = int(np.argmin(excess))
        i, j = divmod(flat, st.n_tau_f)
        worst = float(clear_rows[i, j])
        need = st.d_safe + float(guard[i, j])
        name = pl._which(pts[i, j]) if obs and math.isfinite(worst) else ""
        step: _StepHead = {"iteration": iterations, "worst_clearance_m": worst,
                           "tau_r": float(pl.tau_r[i]), "tau_f": float(pl.tau_f[j]), "obstacle": name}
        if excess[i, j] >= 0.0:
            history.append(PlanStep(**step, action="clear"))
            status, message = "clear", (
                f"clear: every sample clears d_safe {st.d_safe:g} m plus its sampling guard "
                f"(at most {guard.max():.3f} m; closer ones certified on a 6x finer local grid)"
            )
            break
        if iterations >= st.max_iterations:
            history.append(PlanStep(**step, action="stop"))
            message = (f"iteration limit {st.max_iterations} reached; worst clearance {worst:.3f} m "
                       f"< {need:.3f} m at τr = {pl.tau_r[i]:.6g} ({name})")
            break
        iterations += 1
        if progress is not None:
            progress(iterations)
        tau_star = float(pl.tau_r[i])
        s_star = float(pl.s_r[i])
        near = _nearest(knots, s_star, pl.length, pl.closed)
        if near is not None and near[1] < st.window_m:
            kn = knots[near[0]]
            action, margin, s_knot = "tighten", kn.margin + st.margin_m, kn.s
            k0, b0 = kn.k, kn.beta
        else:
            kn, action, margin, s_knot = None, "insert", st.margin_m, s_star
            k0, b0 = float(k_s[i]), float(b_s[i])
        dist = np.abs(pl.s_r - s_knot)
        if pl.closed:
            dist = np.minimum(dist, pl.length - dist)
        win = np.flatnonzero(dist <= st.window_m)
        win = np.union1d(win, [i])
        target = st.d_safe + float(guard[win].max()) + margin  # the whole window's guard
        sol = pl.solve(win, k0, b0, target)
        if sol is None:  # the coarse guard may ask too much: the refined check decides later
            target = st.d_safe + float(guard[win].max()) / 6.0 + margin
            sol = pl.solve(win, k0, b0, target)
        knot_tau = float(pl.tau_of(np.array([s_knot]))[0])
        if sol is None:
            history.append(PlanStep(**step, action="infeasible", knot_tau_r=knot_tau,
                                    k_before=k0, beta_before=b0))
            status = "infeasible"
            message = _infeasible_message(pl, st, tau_star, name, target)
            break
        if kn is None:
            kn = _Knot(s_star, sol[0], sol[1], "planned", margin)
            knots.append(kn)
        else:
            kn.k, kn.beta, kn.margin, kn.kind = sol[0], sol[1], margin, "planned"
        history.append(PlanStep(**step, action=action, knot_tau_r=knot_tau, k_before=k0,
                                beta_before=b0, k=sol[0], beta=sol[1]))
        knots.sort(key=lambda x: x.s)
        ok = _keep_k_min(pl, knots, st, history, iterations)
        scale, rot, table = pl.profiles(knots)
        if not ok:
            status = "infeasible"
            message = f"could not keep k >= k_min = {st.k_min:g} between knots near τr = {tau_star:.6g}"
            scale, rot, table = valid
            break
        valid = (scale, rot, table)

    surface = PTFrameSurface(reference, formation, scale=scale, rotation=rot, theta0=st.theta0,
                             k_min=st.k_min)
    # final report on the whole sampling (every row evaluated)
    ev = pl.assess(scale, rot, every_row=True)
    guard = ev["guard"]
    collisions: tuple[Collision, ...] = ()
    final = float(ev["clear"].min())
    if obs:
        pts = ev["pts"]
        d = signed_distances(obs, pts.reshape(-1, 3)).reshape(len(obs), n_r, st.n_tau_f)
        collisions = _collisions(obs, d, pts, pl.tau_r, ev["excess"] < 0.0)
    clear = status == "clear" and not collisions
    if status == "clear" and collisions:  # cannot happen with the same sampling; be explicit
        status, message = "iteration-limit", "final check found collisions"
    if not message:
        message = status
    return PlanResult(
        surface=surface, scale=scale, rotation=rot, clear=clear, status=status, message=message,
        d_safe=st.d_safe, min_clearance_m=final, initial_min_clearance_m=initial,
        reference_min_clearance_m=float(np.min(pl.ref_clear)), sampling_guard_m=float(guard.max()),
        iterations=iterations, knots=tuple(valid[2]), history=tuple(history),
        collisions=collisions, n_tau_r=n_r, n_tau_f=st.n_tau_f,
        wall_s=time.perf_counter() - start, settings=st,
    )


def _nearest(knots: list[_Knot], s: float, length: float, closed: bool) -> tuple[int, float] | None:
    if not knots:
        return None
    d = np.abs(np.array([kn.s for kn in knots]) - s)
    if closed:
        d = np.minimum(d, length - d)
    j = int(np.argmin(d))
    return j, float(d[j])


def _keep_k_min(pl: SurfacePlanner, knots: list[_Knot], st: PlanSettings, history: list[PlanStep],
                iteration: int) -> bool:
    """Add floor knots until the spline stays >= k_min (bounded); False if it cannot.

    A floor knot takes the straight-line value between its neighbouring knots (at least ``k_lo``):
    the spline's undershoot comes from a steep step, and a knot on the chord removes it there
    without creating a new step (a knot at ``k_lo`` would, and the undershoot would move on).
    """
    for _ in range(20):
        scale, rot, table = pl.profiles(knots)
        if scale.is_constant:
            return True
        kmin, where = scale.minimum(pl.a, pl.b)
        if kmin >= st.k_min:
            return True
        s_w = pl.s_of(where)
        b_w = float(rot.evaluate(np.array([where]))[0, 0])
        taus = np.array([kn.tau_r for kn in table])
        vals = np.array([kn.k for kn in table])
        chord = float(np.interp(where, taus, vals))
        near = _nearest(knots, s_w, pl.length, pl.closed)
        if near is not None and near[1] < 0.5 * st.spacing_m:
            kn = knots[near[0]]
            if kn.k >= st.k_max:
                return False
            kn.k = min(max(kn.k, chord, st.k_lo) + st.k_slack, st.k_max)
        else:
            kn = _Knot(s_w, max(chord, st.k_lo), b_w, "floor", 0.0)
            knots.append(kn)
            knots.sort(key=lambda x: x.s)
        history.append(PlanStep(iteration=iteration, worst_clearance_m=math.nan, tau_r=float(where),
                                tau_f=math.nan, obstacle="", action="floor", knot_tau_r=float(where),
                                k_before=kmin, beta_before=b_w, k=kn.k, beta=kn.beta))
    return False


def _infeasible_message(pl: SurfacePlanner, st: PlanSettings, tau: float, name: str, target: float) -> str:
    msg = (f"infeasible at τr = {tau:.6g} ({name}): no scale k in [{st.k_lo:g}, {st.k_max:g}] and "
           f"rotation |β| <= {math.degrees(st.beta_max):.4g}° lets that cross-section clear "
           f"{target:.3f} m (d_safe {st.d_safe:g} m + guard and margin)")
    rc = float(np.min(pl.ref_clear))
    i = int(np.argmin(pl.ref_clear))
    if rc < st.d_safe:
        msg += (f"; the reference curve itself comes within {rc:.3f} m of an obstacle at τr = "
                f"{pl.tau_r[i]:.6g}: replan it first (Remark 5, step 1)")
    elif rc < st.k_lo * pl.r_f + st.d_safe:
        msg += (f"; the reference passes {rc:.3f} m from an obstacle at τr = {pl.tau_r[i]:.6g} while "
                f"the smallest cross-section (k = {st.k_lo:g}) still reaches {st.k_lo * pl.r_f:.3f} m "
                f"from it: lower k_min or replan the reference (Remark 5, step 1)")
    return msg


def _collisions(obs: tuple[Obstacle, ...], d: np.ndarray, pts: np.ndarray, tau_r: np.ndarray,
                failing: np.ndarray) -> tuple[Collision, ...]:
    """Per obstacle: the failing samples nearest to it, their τr range and the closest point."""
    nearest = np.argmin(d, axis=0)
    out = []
    for n, o in enumerate(obs):
        bad = failing & (nearest == n)
        if not bad.any():
            continue
        rows = np.flatnonzero(bad.any(axis=1))
        do = np.where(bad, d[n], np.inf)
        i, j = divmod(int(np.argmin(do)), do.shape[1])
        out.append(Collision(o.name, float(d[n, i, j]), float(tau_r[rows[0]]), float(tau_r[rows[-1]]),
                             (float(pts[i, j, 0]), float(pts[i, j, 1]), float(pts[i, j, 2]))))
    return tuple(out)
