"""Kinematic runner: ``n`` robots following ``ξ̇ = χ̂(ξ)`` under a guidance computer running at a
fixed rate (the paper's "10 Hz guidance signal"), with phases that switch the field at given times.

Two readings of "10 Hz guidance" (:class:`Scheme`):

* ``HOLD_FIELD`` (a), the literal one: the whole field ``χ̂(ξ_k)`` is held for one period,
  ``ξ_{k+1} = ξ_k + h χ̂(ξ_k)``. It is explicit Euler at ``h``; with the normalized fields the
  consensus part of ``τ̇`` has rates ``≈ k_c λ(L) v_c r / ‖χt^ph + χn^ph‖``, which exceed ``2/h``
  on surfaces with a small ``‖∂f/∂τ‖`` (Appendix A: about 180/s against 20/s), and it diverges.
* ``HOLD_VELOCITY`` (b), the default: the robots' physical velocity ``χ̂^ph(ξ_k)`` is held for one
  period, while the virtual coordinates τ, the guidance computer's own state, are integrated finely
  in between from ``τ̇ = χ̂^vi([x(t), τ])`` with ``x(t)`` moving at the held velocity.

How τ is integrated under ``HOLD_VELOCITY`` (:class:`TauIntegrator`):

* ``EXPONENTIAL_EULER``: exponential Euler on sub-steps of ``h' = h / substeps``. The virtual
  rate is split as ``τ̇ = F = A τ + N`` with the stiff linear consensus part ``A = -k_c D L``,
  ``D = diag(scale · r)`` frozen at the start of the guidance period (one symmetric
  eigen-decomposition per period), and ``τ ← τ + h' φ1(h' A) F``, ``φ1(z) = (e^z - 1)/z``: exact
  for the consensus, explicit for the rest. One field evaluation per sub-step.
* ``EXPONENTIAL`` (default): the second-order exponential Runge-Kutta method ETD2RK with the same
  ``A``: the exponential-Euler step is a predictor ``τ_p``; the field is evaluated again at
  ``[x(t + h'), τ_p]`` and ``τ ← τ_p + h' φ2(h' A) (N(τ_p) - N(τ))``, ``φ2(z) = (e^z - 1 - z)/z²``.
  Because the correction is evaluated at the end of the sub-step, the fast consensus modes settle
  onto the slow manifold of the *end* state (stiff accuracy), which first-order and midpoint
  exponential rules miss by O(h). Two evaluations per sub-step.
* Both exponential integrators add sub-steps in the guidance periods where some robot is near
  ``‖χt^ph + χn^ph‖ = 0`` (see :func:`racing_substeps`).
* ``RK4``: classic fixed-step RK4 on the sub-steps (four field evaluations each): the fine-step
  reference the exponential scheme is checked against.

Metrics are taken at the guidance instants exactly as in Sec. IV.A: ``mean‖e_s‖``, ``mean|e_ck|``
over robots at each instant, their time averages ``avg_a^b`` (trapezoidal rule over the instants in
``[a, b]``), the interaction ratio ``r_n^c`` and the reference points ``ξ*`` per robot.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import TypeVar

import numpy as np

from . import _kernels
from ._kernels import FastField
from ._validation import as_float_array, count, positive
from .errors import GuidanceTypeError, NonFiniteError, ParameterError, ShapeError
from .fields import FieldTerms, GuidingField
from .integrators import rk4_substeps
from .surfaces import Surface

# state entries beyond this magnitude count as divergence (the run stops there)
_BLOWUP = 1e9


class Scheme(Enum):
    """How the guidance computer's output is applied between two guidance instants."""

    HOLD_FIELD = "hold-field"  # (a) ξ_{k+1} = ξ_k + h χ̂(ξ_k)
    HOLD_VELOCITY = "hold-velocity"  # (b) physical velocity held, τ integrated finely

    @classmethod
    def parse(cls, value: object) -> Scheme:
        return _parse_enum(cls, value, "scheme")


class TauIntegrator(Enum):
    """Integrator of the virtual coordinates between guidance instants (``HOLD_VELOCITY`` only)."""

    EXPONENTIAL = "exponential"  # ETD2RK (second order, stiffly accurate), the default
    EXPONENTIAL_EULER = "exponential-euler"  # first order, one evaluation per sub-step
    RK4 = "rk4"

    @classmethod
    def parse(cls, value: object) -> TauIntegrator:
        return _parse_enum(cls, value, "integrator")


_E = TypeVar("_E", bound=Enum)


def _parse_enum(cls: type[_E], value: object, what: str) -> _E:
    try:
        return cls(value)  # a member, or the member of that value
    except ValueError:
        allowed = ", ".join(repr(m.value) for m in cls)
        raise ParameterError(f"unknown {what} {value!r}; expected one of {allowed}") from None


@dataclass(frozen=True)
class Phase:
    """From ``start`` seconds on, the team follows ``field`` (until the next phase starts).

    A phase is how a run changes ``v``, the formation Δ or the field variant: build one
    :class:`~guidance.fields.GuidingField` per phase.
    """

    start: float
    field: GuidingField
    label: str = ""


@dataclass(frozen=True)
class Averages:
    """Time averages over ``window`` of ``mean‖e_s‖`` [m] and ``mean|e_ck|`` (shape (m,))."""

    window: tuple[float, float]
    es: float
    ec: np.ndarray

    @property
    def ec1(self) -> float:
        return float(self.ec[0])

    @property
    def ec2(self) -> float:
        return float(self.ec[1]) if self.ec.shape[0] > 1 else float("nan")


@dataclass(frozen=True)
class KinematicResult:
    """A run's record at the guidance instants ``times`` (T,), ``T = steps + 1``.

    Shapes: ``states``, ``xi_star`` (T, n, d + m); ``es`` (T, n, d); ``ec`` (T, n, m) signed;
    ``r_nc``, ``gain_factor`` (T, n); ``phase`` (T,) index of the active phase. Where the run
    diverged (``diverged_at`` not None) the record stops at the last finite instant.
    """

    times: np.ndarray
    states: np.ndarray
    es: np.ndarray
    ec: np.ndarray
    r_nc: np.ndarray
    gain_factor: np.ndarray
    xi_star: np.ndarray
    phase: np.ndarray
    scheme: Scheme
    integrator: TauIntegrator
    dt: float
    substeps: int
    evaluations: int
    wall_s: float
    diverged_at: float | None = None
    labels: tuple[str, ...] = ()
    compiled: bool = False  # True when the compiled kernels ran it (False: the reference path)

    @property
    def mean_es(self) -> np.ndarray:
        """``mean‖e_s‖`` over robots at each instant, (T,)."""
        return np.linalg.norm(self.es, axis=2).mean(axis=1)

    @property
    def mean_ec(self) -> np.ndarray:
        """``mean|e_ck|`` over robots at each instant, (T, m)."""
        return np.abs(self.ec).mean(axis=1)

    def averages(self, start: float, stop: float) -> Averages:
        """``avg_a^b`` of Sec. IV.A over ``[start, stop]`` (trapezoidal rule on the instants)."""
        if not stop > start:
            raise ParameterError(f"window must have stop > start, got [{start}, {stop}]")
        if self.diverged_at is not None and self.diverged_at <= stop:
            nan = float("nan")
            return Averages((start, stop), nan, np.full(self.ec.shape[2], nan))
        tol = 1e-9 * max(1.0, abs(stop))
        if start < self.times[0] - tol or stop > self.times[-1] + tol:
            raise ParameterError(
                f"window [{start}, {stop}] lies outside the run [{self.times[0]}, {self.times[-1]}]"
            )
        sel = (self.times >= start - tol) & (self.times <= stop + tol)
        t = self.times[sel]
        if t.size < 2:
            raise ParameterError(f"window [{start}, {stop}] holds fewer than two guidance instants")
        span = t[-1] - t[0]
        es = float(_trapezoid(self.mean_es[sel], t) / span)
        ec = _trapezoid(self.mean_ec[sel], t) / span
        return Averages((start, stop), es, ec)


def _trapezoid(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """∫ y dt over the first axis by the trapezoidal rule; ``y`` (T, ...) and ``t`` (T,)."""
    w = np.diff(t).reshape((-1,) + (1,) * (y.ndim - 1))
    return np.sum(0.5 * w * (y[1:] + y[:-1]), axis=0)


def scatter_positions(
    surface: Surface, tau0: object, rng: np.random.Generator, spread: float
) -> np.ndarray:
    """Initial states ``[f(τ0) + U(-spread, spread)^d, τ0]``, shape (n, d + m), drawn from ``rng``.

    ``tau0`` has shape (n, m). ``spread`` (m) is the half-width of the uniform cube; 0 puts every
    robot on the manifold.
    """
    if not isinstance(rng, np.random.Generator):
        raise GuidanceTypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
    tau = as_float_array("tau0", tau0, (None, None))
    f0 = np.asarray(surface.f(tau), dtype=np.float64)
    width = positive("spread", spread, allow_zero=True)
    x0 = f0 + rng.uniform(-width, width, size=f0.shape)
    return np.concatenate([x0, tau], axis=1)


# -- integration ----------------------------------------------------------------------------------


class Consensus:
    """Exact flow of the linear consensus part ``τ̇ = -k_c D L τ`` over a step, via one eigh.

    For a symmetric Laplacian ``L`` (undirected graphs) ``D L`` is similar to the symmetric
    ``S = D^½ L D^½``; otherwise a dense matrix exponential of the augmented system is used.
    """

    def __init__(self, fld: GuidingField) -> None:
        self.lap = fld.graph.laplacian()
        self.kc = fld.kc
        self.symmetric = bool(np.allclose(self.lap, self.lap.T))

    def apply(self, d: np.ndarray, vec: np.ndarray) -> np.ndarray:
        """``A vec = -k_c D L vec`` per column, ``vec`` (n, m)."""
        return -(d[:, None] * (self.lap @ vec)) * self.kc[None, :]

    def flow(self, d: np.ndarray, h: float) -> ConsensusFlow:
        """Prepare ``h φ1(hA)`` and ``h φ2(hA)`` for ``A = -k_c D L``, ``d`` (n,) > 0."""
        return ConsensusFlow(self, d, h)


class ConsensusFlow:
    """``h φ1(hA)`` and ``h φ2(hA)`` of one frozen ``A = -k_c D L``, applied to (n, m) arrays."""

    def __init__(self, cons: Consensus, d: np.ndarray, h: float) -> None:
        self.cons, self.d, self.h = cons, d, h
        if not cons.symmetric:
            return
        self.sq = np.sqrt(d)
        lam, self.u = np.linalg.eigh(self.sq[:, None] * cons.lap * self.sq[None, :])
        z = -h * np.maximum(lam, 0.0)[:, None] * cons.kc[None, :]  # (n, m), <= 0
        small = np.abs(z) < 1e-4
        zs = np.where(small, -1.0, z)
        # series below 1e-4 avoids cancellation: φ1 ≈ 1 + z/2, φ2 ≈ 1/2 + z/6
        self.phi1 = h * np.where(small, 1.0 + z / 2.0, np.expm1(zs) / zs)
        self.phi2 = h * np.where(small, 0.5 + z / 6.0, (np.expm1(zs) - zs) / (zs * zs))

    def apply(self, vec: np.ndarray) -> np.ndarray:
        """``A vec`` per column."""
        return self.cons.apply(self.d, vec)

    def phi(self, rhs: np.ndarray, order: int = 1) -> np.ndarray:
        """``h φ_order(hA) rhs`` (order 1 or 2), ``rhs`` (n, m) -> (n, m)."""
        if self.cons.symmetric:
            coef = self.phi1 if order == 1 else self.phi2
            return self.sq[:, None] * (self.u @ (coef * (self.u.T @ (rhs / self.sq[:, None]))))
        from scipy.linalg import expm  # directed graphs: augmented exponential

        # y' = M y + b1 s + b2 with s(t) = t, s'(t) = 1: y(1) = φ2(M) b1 + φ1(M) b2
        n = self.d.shape[0]
        out = np.empty_like(rhs)
        for k in range(rhs.shape[1]):
            aug = np.zeros((n + 2, n + 2))
            aug[:n, :n] = -self.h * self.cons.kc[k] * self.d[:, None] * self.cons.lap
            aug[:n, n if order == 2 else n + 1] = self.h * rhs[:, k]
            aug[n, n + 1] = 1.0
            out[:, k] = expm(aug)[:n, n + 1]
        return out


@dataclass
class _Counter:
    evaluations: int = 0


def _tau_rate(fld: GuidingField, x: np.ndarray, tau: np.ndarray, counter: _Counter) -> np.ndarray:
    counter.evaluations += 1
    return fld(np.concatenate([x, tau], axis=1))[:, fld.d:]


# near the adaptation floor, sub-steps per guidance period are raised until h' · (racing rate)
# is below _RACING_LIMIT; robots whose denominator exceeds _RACING_BAND · ε ‖J w‖ do not count
_RACING_LIMIT = 4.0
_RACING_BAND = 2.0
_MAX_SUBSTEPS = 16


def racing_substeps(fld: GuidingField, t: FieldTerms, h: float) -> int:
    """Sub-steps needed for the nonlinear "racing" mode near ``‖χt^ph + χn^ph‖ = 0``.

    There ``τ̇ ≈ v_c r (w + c) / den(τ)`` with ``den = ‖J w - K (x - f(τ))‖`` and
    ``|∂den/∂τ| ≲ k ‖J‖``, so ``∂τ̇/∂τ`` is up to ``scale² r k ‖J w‖ / v_c``: ≈ 900/s at the
    adaptation floor ``den = ε ‖J w‖`` on the Appendix A surface, where the adapted field is also
    only piecewise smooth. That feedback is not part of the linear consensus the exponential step
    treats exactly; it is resolved by sub-stepping the guidance periods in which some robot is
    within ``_RACING_BAND · ε ‖J w‖`` of the set.
    """
    jw = np.linalg.norm(t.chi_t[:, : fld.d], axis=1)
    near = t.denominator < _RACING_BAND * fld.singular_threshold * jw
    if not np.any(near):
        return 1
    rate = float(np.max((t.scale**2 * t.r * jw)[near])) * float(np.max(fld.k)) / fld.vc
    return min(_MAX_SUBSTEPS, int(np.ceil(h * rate / _RACING_LIMIT)))


def _hold_velocity_step(
    fld: GuidingField,
    terms0: FieldTerms,
    xi: np.ndarray,
    h: float,
    substeps: int,
    integrator: TauIntegrator,
    consensus: Consensus,
    counter: _Counter,
) -> np.ndarray:
    d = fld.d
    x0, tau = xi[:, :d], xi[:, d:].copy()
    vel = terms0.xi_dot[:, :d]
    if integrator is TauIntegrator.RK4:
        tau = rk4_substeps(lambda x, tt: _tau_rate(fld, x, tt, counter), x0, vel, tau, h, substeps)
        return np.concatenate([x0 + h * vel, tau], axis=1)
    substeps = max(substeps, racing_substeps(fld, terms0, h))
    hs = h / substeps
    # one A = -k_c D L per guidance step, D = scale · r at its start; the remainder N absorbs
    # D's drift over the step
    flow = consensus.flow(terms0.scale * terms0.r, hs)
    for j in range(substeps):
        x_start = x0 + (j * hs) * vel
        f0 = terms0.xi_dot[:, d:] if j == 0 else _tau_rate(fld, x_start, tau, counter)
        tau_p = tau + flow.phi(f0)
        if integrator is TauIntegrator.EXPONENTIAL_EULER:
            tau = tau_p
            continue
        f_p = _tau_rate(fld, x_start + hs * vel, tau_p, counter)
        dn = f_p - f0 - flow.apply(tau_p - tau)  # N(τ_p) - N(τ), N = F - A τ
        tau = tau_p + flow.phi(dn, order=2)
    return np.concatenate([x0 + h * vel, tau], axis=1)


def run(
    xi0: object,
    phases: Sequence[Phase],
    duration: float,
    *,
    dt: float = 0.1,
    scheme: Scheme = Scheme.HOLD_VELOCITY,
    integrator: TauIntegrator = TauIntegrator.EXPONENTIAL,
    substeps: int = 2,
    progress: Callable[[float], None] | None = None,
    reference: bool = False,
) -> KinematicResult:
    """Integrate the team from ``xi0`` (n, d + m) for ``duration`` s at guidance period ``dt``.

    ``phases`` start at 0 and increase; each start must be a multiple of ``dt``. ``substeps``
    splits each guidance period for the τ integration (``HOLD_VELOCITY`` only; 2 is the smallest
    count at which ETD2RK's metrics are step-independent to < 5 %, see ``docs/kinematic.md``). ``progress`` is
    called with the completed fraction about a hundred times. Divergence (non-finite or
    ``|ξ| > 1e9``) ends the run early with ``diverged_at`` set; it is not an exception.

    By default the run uses the compiled kernels of :mod:`guidance._kernels` (numba, the ``fast``
    extra) where they cover the phases' surfaces and graph, else, and with ``reference=True``, the
    numpy reference implementation; both give the same numbers to rounding (docs/kinematic.md).
    """
    scheme = Scheme.parse(scheme)
    integrator = TauIntegrator.parse(integrator)
    h = positive("dt", dt)
    total = positive("duration", duration)
    substeps = count("substeps", substeps)
    steps = round(total / h)
    if abs(steps * h - total) > 1e-9 * max(1.0, total):
        raise ParameterError(f"duration {duration} is not a multiple of dt {dt}")
    plist = _check_phases(phases, h, total)
    fld0 = plist[0].field
    n, width = fld0.n, fld0.d + fld0.m
    xi = as_float_array("xi0", xi0, (n, width)).copy()
    starts = [round(p.start / h) for p in plist]
    plans = None if reference else _fast_plans(plist, scheme, integrator)
    if plans is not None:
        return _run_fast(xi, plist, plans, starts, steps, h, scheme, integrator, substeps, progress)
    return _run_reference(xi, plist, starts, steps, h, scheme, integrator, substeps, progress)


def _run_reference(
    xi: np.ndarray,
    plist: list[Phase],
    starts: list[int],
    steps: int,
    h: float,
    scheme: Scheme,
    integrator: TauIntegrator,
    substeps: int,
    progress: Callable[[float], None] | None,
) -> KinematicResult:
    """The reference runner (numpy, one field call per evaluation) on validated input:
    ``xi`` (n, d + m), phases from step ``starts[i]``, ``steps`` guidance periods of ``h`` s."""
    fld0 = plist[0].field
    n, width = fld0.n, fld0.d + fld0.m
    consensus = {id(p.field): Consensus(p.field) for p in plist}

    times = np.arange(steps + 1) * h
    states = np.empty((steps + 1, n, width))
    es = np.empty((steps + 1, n, fld0.d))
    ec = np.empty((steps + 1, n, fld0.m))
    r_nc = np.empty((steps + 1, n))
    gain = np.empty((steps + 1, n))
    xstar = np.empty((steps + 1, n, width))
    phase_idx = np.empty(steps + 1, dtype=np.intp)
    counter = _Counter()
    diverged: float | None = None
    last = steps
    ticks = max(1, steps // 100)
    clock = time.perf_counter()
    active = 0
    for k in range(steps + 1):
        while active + 1 < len(plist) and k >= starts[active + 1]:
            active += 1
        fld = plist[active].field
        try:
            counter.evaluations += 1
            t = fld.terms(xi)
        except NonFiniteError:
            diverged, last = k * h, k - 1
            break
        states[k], es[k], ec[k] = xi, t.e_s, t.e_c
        r_nc[k], gain[k], xstar[k], phase_idx[k] = t.r_nc, t.gain_factor, t.xi_star, active
        if k == steps:
            break
        if scheme is Scheme.HOLD_FIELD:
            nxt = xi + h * t.xi_dot
        else:
            nxt = _hold_velocity_step(fld, t, xi, h, substeps, integrator,
                                      consensus[id(fld)], counter)
        if not np.all(np.abs(nxt) < _BLOWUP):  # also catches NaN
            diverged, last = (k + 1) * h, k
            break
        xi = nxt
        if progress is not None and k % ticks == 0:
            progress(k / steps)
    if progress is not None:
        progress(1.0)
    sl = slice(0, last + 1)
    return KinematicResult(
        times=times[sl], states=states[sl], es=es[sl], ec=ec[sl], r_nc=r_nc[sl],
        gain_factor=gain[sl], xi_star=xstar[sl], phase=phase_idx[sl], scheme=scheme,
        integrator=integrator, dt=h, substeps=int(substeps), evaluations=counter.evaluations,
        wall_s=time.perf_counter() - clock, diverged_at=diverged,
        labels=tuple(p.label for p in plist),
    )


def _fast_plans(plist: list[Phase], scheme: Scheme, integrator: TauIntegrator) -> list[FastField] | None:
    """Kernel arrays per phase, or None when the fast path does not cover the run (numba missing,
    a surface without a kernel, or a directed graph under an exponential integrator)."""
    if not _kernels.available():
        return None
    plans = []
    exponential = scheme is Scheme.HOLD_VELOCITY and integrator is not TauIntegrator.RK4
    for p in plist:
        pf = _kernels.plan(p.field)
        if pf is None or (exponential and not pf.symmetric):
            return None
        plans.append(pf)
    return plans


def _raise_like_reference(fld: GuidingField, state: np.ndarray, code: int) -> None:
    """Raise the exception the reference evaluation raises at ``state`` (kernel error ``code``)."""
    fld.terms(state.copy())
    raise NonFiniteError(f"the field evaluation failed (kernel code {code}) at a state the "
                         "reference evaluates; this is a bug of the fast path")


def _run_fast(
    xi: np.ndarray,
    plist: list[Phase],
    plans: list[FastField],
    starts: list[int],
    steps: int,
    h: float,
    scheme: Scheme,
    integrator: TauIntegrator,
    substeps: int,
    progress: Callable[[float], None] | None,
) -> KinematicResult:
    """:func:`_run_reference` with the compiled kernels: one call per field evaluation with
    diagnostics (each guidance instant) and one per guidance period (its sub-steps); the
    consensus flow's ``eigh`` is the reference's own (:class:`ConsensusFlow`)."""
    kern = _kernels.kernels()
    fld0 = plist[0].field
    n, d, m = fld0.n, fld0.d, fld0.m
    width = d + m
    times = np.arange(steps + 1) * h
    states = np.empty((steps + 1, n, width))
    es = np.empty((steps + 1, n, d))
    ec = np.empty((steps + 1, n, m))
    r_nc = np.empty((steps + 1, n))
    gain = np.empty((steps + 1, n))
    xstar = np.empty((steps + 1, n, width))
    phase_idx = np.empty(steps + 1, dtype=np.intp)
    # scratch of the kernels, allocated once per run
    taus, fs, js = np.empty((2 * n, m)), np.empty((2 * n, d)), np.empty((2 * n, d, m))
    jw, jwn = np.empty((2 * n, d)), np.empty(2 * n)
    xdot, dvec, info = np.empty((n, width)), np.empty(n), np.empty(1)
    work, rate = np.empty((n, width)), np.empty((n, width))
    counts = np.zeros(1, dtype=np.int64)
    no_u, no_v = np.zeros((1, 1)), np.zeros(1)
    smat, sq = np.empty((n, n)), np.empty(n)
    integ = {TauIntegrator.EXPONENTIAL_EULER: _kernels.EXP_EULER,
             TauIntegrator.EXPONENTIAL: _kernels.ETD2RK, TauIntegrator.RK4: _kernels.RK4}[integrator]
    evaluations = 0
    diverged: float | None = None
    last = steps
    ticks = max(1, steps // 100)
    clock = time.perf_counter()
    active = 0
    kmax = [float(np.max(p.field.k)) for p in plist]
    states[0] = xi
    for k in range(steps + 1):
        while active + 1 < len(plist) and k >= starts[active + 1]:
            active += 1
        pf = plans[active]
        fld = pf.field
        xi = states[k]  # the kernels write each next state into the record directly
        evaluations += 1
        code = kern.field(True, xi, d, *pf.args, taus, fs, js, jw, jwn, xdot, es[k], ec[k],
                          r_nc[k], gain[k], xstar[k], dvec, info)
        if code in (_kernels.NONFINITE_STATE, _kernels.NONFINITE_DEN):
            diverged, last = k * h, k - 1
            break
        if code != _kernels.OK:
            _raise_like_reference(fld, xi, code)
        phase_idx[k] = active
        if k == steps:
            break
        if scheme is Scheme.HOLD_FIELD:
            nxt = xi + h * xdot
            states[k + 1] = nxt
            blown = not np.all(np.abs(nxt) < _BLOWUP)  # also catches NaN
        else:
            sub = substeps
            u, lam = no_u, no_v
            if integrator is not TauIntegrator.RK4:
                if info[0] >= 0.0:  # some robot near the singular set: racing sub-steps
                    racing = float(info[0]) * kmax[active] / fld.vc
                    sub = max(sub, min(_MAX_SUBSTEPS, int(np.ceil(h * racing / _RACING_LIMIT))))
                kern.flow_matrix(pf.lap, dvec, smat, sq)
                lam, u = np.linalg.eigh(smat)  # the reference's decomposition of the same matrix
            code = kern.period(integ, sub, h, xi, xdot, d, u, sq, lam, dvec, *pf.args, taus, fs,
                               js, jw, jwn, work, rate, states[k + 1], counts, _BLOWUP)
            evaluations += int(counts[0])
            blown = code == _kernels.BLOWUP
            if code != _kernels.OK and not blown:
                _raise_like_reference(fld, work, code)
        if blown:
            diverged, last = (k + 1) * h, k
            break
        if progress is not None and k % ticks == 0:
            progress(k / steps)
    if progress is not None:
        progress(1.0)
    sl = slice(0, last + 1)
    return KinematicResult(
        times=times[sl], states=states[sl], es=es[sl], ec=ec[sl], r_nc=r_nc[sl],
        gain_factor=gain[sl], xi_star=xstar[sl], phase=phase_idx[sl], scheme=scheme,
        integrator=integrator, dt=h, substeps=int(substeps), evaluations=evaluations,
        wall_s=time.perf_counter() - clock, diverged_at=diverged,
        labels=tuple(p.label for p in plist), compiled=True,
    )


def _check_phases(phases: Sequence[Phase], h: float, total: float) -> list[Phase]:
    plist = list(phases)
    if not plist:
        raise ParameterError("a run needs at least one phase")
    for i, p in enumerate(plist):
        if not isinstance(p, Phase):
            raise GuidanceTypeError(f"phases[{i}] must be a Phase, got {type(p).__name__}")
        if not isinstance(p.field, GuidingField):
            raise GuidanceTypeError(
                f"phases[{i}].field must be a GuidingField, got {type(p.field).__name__}"
            )
    if plist[0].start != 0:
        raise ParameterError(f"the first phase must start at 0, got {plist[0].start}")
    ref = plist[0].field
    for i, p in enumerate(plist[1:], start=1):
        if not p.start > plist[i - 1].start:
            raise ParameterError(
                f"phase starts must increase: phases[{i}].start = {p.start} after "
                f"{plist[i - 1].start}"
            )
        if p.start >= total:
            raise ParameterError(f"phases[{i}] starts at {p.start}, at or after the end {total}")
        if (p.field.n, p.field.d, p.field.m) != (ref.n, ref.d, ref.m):
            raise ShapeError(
                f"phases[{i}].field is for (n, d, m) = {(p.field.n, p.field.d, p.field.m)}, "
                f"phase 0 for {(ref.n, ref.d, ref.m)}"
            )
        q = p.start / h
        if abs(q - round(q)) > 1e-9 * max(1.0, q):
            raise ParameterError(f"phases[{i}].start = {p.start} is not a multiple of dt = {h}")
    return plist
