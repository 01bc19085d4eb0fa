"""Guiding vector fields on a manifold with ``m`` virtual coordinates: GVF, DGVF, NGVF and DNGVF.

State of ``n`` robots: ``xi`` of shape ``(n, d + m)``, rows ``[x_1 … x_d, τ_1 … τ_m]`` (the paper's
surface case: ``d = 3``, ``m = 2``; its path example of Sec. III.A: ``d = 2``, ``m = 1``). With
``φ = x - f(τ)`` and ``J = ∂f/∂τ`` (``d × m``), every term of the paper is written once:

* gradients (10): ``∇φ_i = [e_i, -J[i, :]]``
* propagation (14a): ``χt = [J w, w]``, with the virtual velocity ``w = (-v5, v4)`` for ``m = 2``
  (eq. 11) and ``w = (v,)`` (default 1) for ``m = 1`` (the wedge product of ``∇φ_1, ∇φ_2``)
* convergence (14b): ``χn = -Σ k_i φ_i ∇φ_i = [-Kφ, Jᵀ K φ]``
* coordination errors (16) and consensus (17): ``e_c = L τ - b`` with ``b_i = Σ_j a_ij Δ[i, j]``,
  ``c = -k_c e_c``
* baseline coordination (15): ``χc° = [0, c]``; decoupled (20): ``χc^d = Σ_k (c_k - χn[d+k]) s_k``
  with ``s_k = [J[:, k], e_k]`` (19)
* non-uniform speed ratio (22)-(24): ``r = ‖J(τ) w‖ / ‖J(τ*) w‖``, ``τ* = τ - Δ*``

and the four variants of (36), scaled so that the robots' nominal speed is ``v_c``::

    GVF   = v_c (χt + χn + χc°) / ‖χt^ph + χn^ph‖
    DGVF  = v_c (χt + χn + χc^d) / ‖χt^ph + χn^ph‖
    NGVF  = v_c (r χt + χn + [0, r c]) / ‖χt^ph + χn^ph‖
    DNGVF = v_c (r χt + χn + Σ_k (r c_k - χn[d+k]) s_k) / ‖χt^ph + χn^ph‖        (26)

Choices where the paper is inconsistent (see ``docs/fields.md``):

* (15) prints ``+k_c e_c``; (17) and the text that follows define ``c = -k_c e_c`` and say (15) is
  ``[0, 0, 0, c1, c2]``. The ``+`` sign makes consensus unstable; we use ``c = -k_c e_c``.
* (21) writes the decoupled term as ``-(c(τ) - χn[3]) s`` with ``c(τ) = k_c e_c``, i.e.
  ``(c + χn[3]) s`` in the notation of (17). That does not cancel the convergence term's virtual
  component (the proof of Theorem 2 needs ``τ̇ = w + c``); we use (20), ``(c - χn[3]) s``, for the
  path as for the surface.
* Near ``‖χt^ph + χn^ph‖ → 0`` the paper says to adapt the convergence gain. We scale all ``k_i``
  by the factor ``α`` nearest 1 for which ``‖J w - α K φ‖ = ε ‖J w‖`` whenever the unadapted norm
  falls below ``ε ‖J w‖`` (``ε = singular_threshold``). The root used satisfies
  ``|α - 1| ≤ ε / √(1 - ε²)`` (docs/fields.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, overload

import numpy as np
from numpy.typing import ArrayLike
from scipy import sparse

from ._validation import as_float_array, positive, positive_vector
from .errors import (
    AssumptionViolation,
    FormationError,
    GuidanceTypeError,
    NonFiniteError,
    ParameterError,
    ShapeError,
    UnknownFieldError,
)
from .graph import Formation, Graph
from .surfaces import Surface, dims

FIELD_NAMES = ("gvf", "dgvf", "ngvf", "dngvf")
_VARIANTS = {  # name -> (decoupled coordination, non-uniform speed)
    "gvf": (False, False),
    "dgvf": (True, False),
    "ngvf": (False, True),
    "dngvf": (True, True),
}

# ‖J w‖ below this (relative to ‖J‖ ‖w‖) counts as a violation of Assumption 1
_ASSUMPTION_RTOL = 1e-10


@dataclass(frozen=True)
class FieldTerms:
    """Every term of a field evaluation; arrays have one row per robot.

    Shapes: ``e_s`` (n, d); ``e_c``, ``c`` (n, m); ``chi_t``, ``chi_n``, ``chi_c``, ``xi_dot``,
    ``xi_star`` (n, d + m); ``r``, ``scale``, ``gain_factor``, ``denominator``, ``r_nc`` (n,).

    ``chi_n`` uses the adapted gains (``gain_factor * k``); ``chi_c`` is the coordination term as it
    enters the numerator (``[0, r c]`` or ``Σ (r c_k - χn[d+k]) s_k``; ``r = 1`` for GVF and DGVF);
    ``scale = v_c / denominator`` and ``xi_dot = scale * (r chi_t + chi_n + chi_c)``.
    ``r_nc = 1 + (χn·χc)/(χn·χn)`` (Sec. III.A) is NaN where ``χn = 0`` (on the surface), where it
    is undefined.
    """

    e_s: np.ndarray
    e_c: np.ndarray
    c: np.ndarray
    r: np.ndarray
    chi_t: np.ndarray
    chi_n: np.ndarray
    chi_c: np.ndarray
    denominator: np.ndarray
    scale: np.ndarray
    gain_factor: np.ndarray
    xi_star: np.ndarray
    r_nc: np.ndarray
    xi_dot: np.ndarray


class GuidingField:
    """One guiding vector field for a team; call it on a state ``(n, d + m)`` to get ``ξ̇``.

    Build it with :func:`make_field`. Robot ``i``'s row of the output depends only on its own row
    of the state and on the virtual coordinates of the robots it receives from.
    """

    def __init__(
        self,
        name: str,
        surface: Surface,
        graph: Graph,
        formation: Formation,
        *,
        k: ArrayLike,
        kc: ArrayLike,
        v: ArrayLike,
        vc: float,
        singular_threshold: float = 0.1,
        allow_no_spanning_tree: bool = False,
        normalize: bool = True,
    ) -> None:
        key = str(name).lower()
        if key not in _VARIANTS:
            raise UnknownFieldError(f"unknown field name {name!r}; expected one of {FIELD_NAMES}")
        self.name = key
        self.decoupled, self.nonuniform = _VARIANTS[key]
        self.normalize = bool(normalize)
        if self.nonuniform and not self.normalize:
            raise ParameterError(
                f"normalize=False applies to 'gvf' and 'dgvf' only (the raw field (13)); got {key!r}"
            )
        m, d = dims(surface)
        self.surface = surface
        self.m, self.d = m, d
        self._f_and_j: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = getattr(
            surface, "f_and_jacobian", None
        )
        if not isinstance(graph, Graph):
            raise GuidanceTypeError(f"graph must be a guidance.Graph, got {type(graph).__name__}")
        if not isinstance(formation, Formation):
            raise GuidanceTypeError(
                f"formation must be a guidance.Formation, got {type(formation).__name__}"
            )
        if formation.n != graph.n:
            raise FormationError(
                f"formation is for {formation.n} robots but graph has {graph.n}"
            )
        if formation.m != m:
            raise FormationError(
                f"formation has {formation.m} Δ matrices but the surface has {m} virtual coordinates"
            )
        graph.require_spanning_tree(allow_no_spanning_tree)
        self.graph, self.formation, self.n = graph, formation, graph.n
        self.k = positive_vector("k", _vec(k, d), d)
        self.kc = positive_vector("kc", _vec(kc, m), m)
        self.vc = positive("vc", vc)
        self.singular_threshold = positive("singular_threshold", singular_threshold)
        if self.singular_threshold >= 1.0:
            raise ParameterError(
                f"singular_threshold must be in (0, 1), got {singular_threshold!r}"
            )
        self.v = as_float_array("v", v, (m,)) if np.ndim(v) else as_float_array("v", [v], (1,))
        if self.v.shape != (m,):
            raise ShapeError(f"v must have {m} entries for this surface, got {self.v.shape}")
        # virtual velocity of the propagation term (eq. 11 for m = 2)
        self.w = np.array([-self.v[1], self.v[0]]) if m == 2 else self.v.copy()
        if not np.any(self.w):
            raise ParameterError(f"v must not be all zero (the propagation term vanishes): {v!r}")
        self.delta_star = formation.delta_star()  # (n, m)
        # e_c = L τ - b, b_i = Σ_j a_ij Δ[i, j] (16), using the graph's edges only
        self._lap = graph.laplacian_sparse()
        rec, snd, wgt = graph.receivers, graph.senders, graph.weights
        self._b = np.stack(
            [np.bincount(rec, weights=wgt * formation.deltas[k][rec, snd], minlength=self.n)
             for k in range(m)],
            axis=1,
        )

    def __repr__(self) -> str:
        return (
            f"GuidingField({self.name!r}, surface={type(self.surface).__name__}, n={self.n},"
            f" k={self.k.tolist()}, kc={self.kc.tolist()}, v={self.v.tolist()}, vc={self.vc})"
        )

    # -- evaluation --------------------------------------------------------------------------
    def __call__(self, xi: object) -> np.ndarray:
        """``ξ̇`` of shape (n, d + m) at the state ``xi`` of shape (n, d + m)."""
        return self._evaluate(xi, full=False)

    def terms(self, xi: object) -> FieldTerms:
        """All terms and diagnostics at ``xi`` (see :class:`FieldTerms`)."""
        return self._evaluate(xi, full=True)

    def coordination_arrays(self) -> tuple[sparse.csr_array, np.ndarray]:
        """The sparse Laplacian ``L`` (n, n) and ``b`` (n, m) with ``e_c = L τ - b`` (16), as
        evaluated (read-only: the fast kinematic kernels replay the same sums)."""
        return self._lap, self._b

    def coordination_error(self, tau: object) -> np.ndarray:
        """``e_c`` of eq. (16), shape (n, m), from virtual coordinates ``tau`` of shape (n, m)."""
        t = as_float_array("tau", tau, (self.n, self.m))
        return self._lap @ t - self._b

    def _surface_eval(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._f_and_j is not None:
            f, jac = self._f_and_j(tau)
        else:
            f, jac = self.surface.f(tau), self.surface.jacobian(tau)
        f, jac = np.asarray(f, dtype=float), np.asarray(jac, dtype=float)
        n = tau.shape[0]
        if f.shape != (n, self.d) or jac.shape != (n, self.d, self.m):
            raise ShapeError(
                f"surface {type(self.surface).__name__} returned f {f.shape} and jacobian"
                f" {jac.shape} for tau {tau.shape}; expected {(n, self.d)} and {(n, self.d, self.m)}"
            )
        return f, jac

    def _assumption(self, jw: np.ndarray, jac: np.ndarray, tau: np.ndarray, what: str) -> np.ndarray:
        norm = np.sqrt(np.einsum("nd,nd->n", jw, jw))
        if norm.min() > 1e-6 * norm.max():
            return norm  # no robot is near a violation: skip the per-robot test
        tol = _ASSUMPTION_RTOL * np.sqrt(np.einsum("ndm,ndm->n", jac, jac)) * np.linalg.norm(self.w)
        bad = ~(norm > tol)
        if np.any(bad):
            idx = np.flatnonzero(bad)
            raise AssumptionViolation(
                f"Assumption 1 fails at {what} of robot(s) {idx[:8].tolist()}: ‖J w‖ = "
                f"{norm[idx[0]]:.3g} at tau = {tau[idx[0]].tolist()} (the propagation term vanishes)"
            )
        return norm

    @overload
    def _evaluate(self, xi_in: object, full: Literal[False]) -> np.ndarray: ...
    @overload
    def _evaluate(self, xi_in: object, full: Literal[True]) -> FieldTerms: ...
    def _evaluate(self, xi_in: object, full: bool) -> np.ndarray | FieldTerms:
        d, m, n = self.d, self.m, self.n
        xi = as_float_array("xi", xi_in, (n, d + m))
        x, tau = xi[:, :d], xi[:, d:]
        if self.nonuniform:
            tau_star = tau - self.delta_star
            fv, jac = self._surface_eval(np.concatenate([tau, tau_star]))
            f, f_star = fv[:n], fv[n:]
            jac, jac_star = jac[:n], jac[n:]
        else:
            f, jac = self._surface_eval(tau)
        jw = jac @ self.w  # χt^ph, (n, d)
        jw_norm = self._assumption(jw, jac, tau, "tau")
        phi = x - f  # e_s (7)
        kphi = phi * self.k
        # adapt the convergence gain where ‖χt^ph + χn^ph‖ = ‖Jw - Kφ‖ nears zero
        a2 = jw_norm * jw_norm
        b1 = np.einsum("nd,nd->n", jw, kphi)
        c2 = np.einsum("nd,nd->n", kphi, kphi)
        den2 = a2 - 2.0 * b1 + c2
        if not np.isfinite(den2.sum()) and not np.all(np.isfinite(den2)):
            bad = np.flatnonzero(~np.isfinite(den2))
            raise NonFiniteError(
                f"xi of robot(s) {bad[:8].tolist()} lies too far from the surface for finite "
                f"arithmetic: |x - f(tau)| reaches {np.abs(phi[bad[0]]).max():.3g}"
            )
        delta2 = (self.singular_threshold**2) * a2
        alpha = np.ones(n)
        low = den2 < delta2
        if self.normalize and np.any(low):
            # roots of α² c2 - 2 α b1 + a2 - δ² = 0; the one nearest 1
            disc = np.sqrt(np.maximum(b1[low] ** 2 - c2[low] * (a2[low] - delta2[low]), 0.0))
            r_lo = (b1[low] - disc) / c2[low]
            r_hi = (b1[low] + disc) / c2[low]
            alpha[low] = np.where(np.abs(r_lo - 1.0) <= np.abs(r_hi - 1.0), r_lo, r_hi)
            kphi = kphi * alpha[:, None]
            den2 = np.where(low, delta2, den2)
        denom = np.sqrt(den2)
        chi_n_vi = np.einsum("ndm,nd->nm", jac, kphi)
        e_c = self._lap @ tau - self._b
        c = -self.kc * e_c
        if self.nonuniform:
            js_w = jac_star @ self.w
            r = jw_norm / self._assumption(js_w, jac_star, tau_star, "the reference point tau*")
        else:
            r = np.ones(n)
        # numerator: r χt + χn + χc
        if self.decoupled:
            u = r[:, None] * c - chi_n_vi  # χc^d = [J u, u]
            vi = r[:, None] * (self.w + c)  # r w + χn^vi + u
            ph = np.einsum("ndm,nm->nd", jac, r[:, None] * self.w + u) - kphi
        else:
            vi = r[:, None] * (self.w + c) + chi_n_vi
            ph = r[:, None] * jw - kphi
        scale = self.vc / denom if self.normalize else np.ones(n)
        out = np.empty((n, d + m))
        out[:, :d] = ph * scale[:, None]
        out[:, d:] = vi * scale[:, None]
        if not full:
            return out
        chi_t = np.concatenate([jw, np.broadcast_to(self.w, (n, m))], axis=1)
        chi_n = np.concatenate([-kphi, chi_n_vi], axis=1)
        if self.decoupled:
            chi_c = np.concatenate([np.einsum("ndm,nm->nd", jac, u), u], axis=1)
        else:
            chi_c = np.concatenate([np.zeros((n, d)), r[:, None] * c], axis=1)
        nn = np.einsum("nk,nk->n", chi_n, chi_n)
        nc = np.einsum("nk,nk->n", chi_n, chi_c)
        with np.errstate(divide="ignore", invalid="ignore"):
            r_nc = np.where(nn > 0, 1.0 + nc / np.where(nn > 0, nn, 1.0), np.nan)
        if self.nonuniform:
            xi_star = np.concatenate([f_star, tau_star], axis=1)
        else:
            tau_star = tau - self.delta_star
            f_star, _ = self._surface_eval(tau_star)
            xi_star = np.concatenate([f_star, tau_star], axis=1)
        return FieldTerms(
            e_s=phi, e_c=e_c, c=c, r=r, chi_t=chi_t, chi_n=chi_n, chi_c=chi_c,
            denominator=denom, scale=scale, gain_factor=alpha, xi_star=xi_star, r_nc=r_nc,
            xi_dot=out,
        )


def _vec(value: ArrayLike, length: int) -> object:
    """Broadcast a scalar gain to ``length`` entries; leave sequences to be shape-checked."""
    if np.ndim(value) == 0:
        return [value] * length
    return value


def make_field(
    name: str,
    *,
    surface: Surface,
    graph: Graph,
    formation: Formation,
    k: ArrayLike = (0.1, 0.1, 0.1),
    kc: ArrayLike = (0.5, 0.2),
    v: ArrayLike = (0.0, 1.0),
    vc: float = 10.0,
    singular_threshold: float = 0.1,
    allow_no_spanning_tree: bool = False,
    normalize: bool = True,
) -> GuidingField:
    """Build the field ``name`` (``"gvf"``, ``"dgvf"``, ``"ngvf"`` or ``"dngvf"``).

    Parameters
    ----------
    surface : any :class:`~guidance.surfaces.Surface`: ``f(tau)`` and ``jacobian(tau)``
        (see :mod:`guidance.surfaces`)
    graph, formation : coordination graph and desired differences, for the same ``n`` robots
    k : convergence gains k_1..k_d (> 0), scalar or length d
    kc : coordination gains k_c1..k_cm (> 0), scalar or length m
    v : (v4, v5) of the extra vector ``[0, 0, 0, v4, v5]`` for a surface; (v,) for a path
    vc : team speed v_c (> 0), m/s
    singular_threshold : ε in (0, 1); the convergence gain is adapted where
        ``‖χt^ph + χn^ph‖ < ε ‖χt^ph‖``
    allow_no_spanning_tree : warn instead of raising :class:`GraphError` when the graph has no
        directed spanning tree
    normalize : with ``False`` (``"gvf"`` and ``"dgvf"`` only) the raw field of (13), ``χt + χn + χc``
        without the ``v_c / ‖χt^ph + χn^ph‖`` scaling: the system of Theorems 1-3
    """
    return GuidingField(
        name, surface, graph, formation, k=k, kc=kc, v=v, vc=vc,
        singular_threshold=singular_threshold, allow_no_spanning_tree=allow_no_spanning_tree,
        normalize=normalize,
    )
