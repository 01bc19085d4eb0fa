"""Compiled kernels of the fast kinematic runner (:func:`guidance.kinematic.run`, ``reference=False``).

The reference runner evaluates a field with about a hundred numpy calls on ``(n, 5)`` arrays (for
51 robots ≈ 200-300 µs, almost all call overhead). Here one compiled call evaluates the surface and
the field for every robot (≈ 20-45 µs for 51 robots on the PT-frame surface, call included), and a
second one does everything of a guidance period after
the eigen-decomposition (the ETD2RK / exponential-Euler / RK4 sub-steps with their field
evaluations, the ``φ1``/``φ2`` products and the held-velocity update). The 51 × 51 ``eigh`` stays a
numpy (LAPACK) call, on the same matrix the reference builds.

The kernels are plain Python functions compiled by numba on first use (``cache=True``: the
machine code is kept under ``__pycache__``, so only the first run on a machine pays the
compilation, ≈ 10-20 s; later processes load it in well under a second). numba is an optional
dependency (the ``fast`` extra); without it :func:`available` is false and the runner uses the
reference path, which gives the same numbers to rounding.

Supported: the built-in surfaces (PT-frame surfaces with a Hermite reference curve, a Hermite
formation curve and constant scale and rotation, such as Appendices A and B; ``Cylinder``,
``Torus``, ``Plane``, ``CirclePath``) and undirected graphs (symmetric Laplacian) under the
exponential integrators; RK4 and ``HOLD_FIELD`` with any graph. Anything else returns ``None``
from :func:`plan` and the runner falls back to the reference path.

Arithmetic follows the reference formula by formula (same order of the small sums; the Laplacian
products replay the field's CSR entries in their order), so the two paths agree to rounding
(≈ 1e-16 relative per evaluation); they are not bit-identical (numpy's stacked matmuls go through
BLAS, its ``pow``/``sin``/``cos``/``expm1`` through SIMD libraries), which chaotic runs amplify
(docs/kinematic.md, "The compiled runner").

No module-level mutable state: the compiled dispatchers are built by :func:`kernels`, memoized per
process.
"""

from __future__ import annotations

import functools
import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .curves import HermiteCurve
from .fields import GuidingField
from .ptframe import PTFrameSurface
from .surfaces import CirclePath, Cylinder, Plane, Torus

__all__ = ["FastField", "Kernels", "available", "kernels", "plan"]

# surface kinds of the kernel
_PT, _CYL, _TORUS, _PLANE, _CIRCLE = 0, 1, 2, 3, 4
# error codes returned by the kernels (0 = fine)
OK, NONFINITE_STATE, NONFINITE_DEN, ASSUMPTION_TAU, ASSUMPTION_STAR, BLOWUP = 0, 1, 2, 3, 4, 5
# integrator codes of the period kernel
EXP_EULER, ETD2RK, RK4 = 0, 1, 2
# ‖J w‖ below this (relative to ‖J‖ ‖w‖) violates Assumption 1 (as guidance.fields)
_ASSUMPTION_RTOL = 1e-10


# -- kernel sources (numba nopython; also valid, slow, Python) -------------------------------------


def _search_right(a: np.ndarray, x: float) -> int:
    """``np.searchsorted(a, x, side="right")`` for a sorted 1-D ``a``."""
    lo, hi = 0, a.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] <= x:
            lo = mid + 1
        else:
            hi = mid
    return lo


def _pt_rows(tau: np.ndarray, n0: int, n1: int, P: np.ndarray, RT: np.ndarray, RI: np.ndarray,
             RS: np.ndarray, FT: np.ndarray, FI: np.ndarray, FS: np.ndarray, f: np.ndarray,
             jac: np.ndarray) -> None:
    """:meth:`PTFrameSurface.f_and_jacobian` at ``tau[n0:n1]`` (Hermite reference, constant k, β).

    ``P = [a_r, closed_r, period_r, length_r, k, β, a_f, closed_f, period_f]``; ``RT`` the
    reference table (J, 6, 19), ``RI``/``RS`` its interior breaks and starts; ``FT`` the formation
    curve's order-1 table (S, 4, 6), ``FI``/``FS`` its interior knots and starts. Writes ``f[i]``
    (3,) and ``jac[i]`` (3, 2). One loop, no call or allocation per point."""
    any_ext = False
    if P[1] == 0.0:  # open reference: does any point lie beyond the ends? (as the reference)
        for i in range(n0, n1):
            x = tau[i, 0] - P[0] if P[0] != 0.0 else tau[i, 0]
            if x < 0.0 or x > P[3]:
                any_ext = True
    row = np.empty(19)
    fr = np.empty(6)
    yy = np.empty((4, 3))
    for i in range(n0, n1):
        tr, tf = tau[i, 0], tau[i, 1]
        a_r = P[0]
        x = tr - a_r if a_r != 0.0 else tr
        ext = 0.0
        inside = 1.0
        if P[1] != 0.0:
            x = x % P[2]
        else:
            xc = min(max(x, 0.0), P[3])
            ext = x - xc
            if ext != 0.0:
                inside = 0.0
                x = xc
        j = _search_right(RI, x)
        s = x - RS[j]
        s2 = s * s
        s3 = s2 * s
        s4 = s3 * s
        s5 = s4 * s
        for k in range(19):
            row[k] = (RT[j, 0, k] + s * RT[j, 1, k] + s2 * RT[j, 2, k] + s3 * RT[j, 3, k]
                      + s4 * RT[j, 4, k] + s5 * RT[j, 5, k])
        sig2, f1a, f2a, f2f1, trip, th, dth = (row[12], row[13], row[14], row[15], row[16],
                                               row[17], row[18])
        inv = 1.0 / math.sqrt(sig2)
        u = f1a * inv
        rq = 1.0 / math.sqrt(1.0 - u * u)
        w = inv * rq
        tpu = (f2a - f2f1 * inv * u) * w
        tpv = trip * w * inv
        tw = dth - u * rq * tpv
        if inside != 1.0:
            tpu, tpv, tw = tpu * inside, tpv * inside, tw * inside
        uw = u * w
        # formation curve: value and slope per component
        a_f = P[6]
        y = tf - a_f if a_f != 0.0 else tf
        if P[7] != 0.0:
            y = y % P[8]
        q = _search_right(FI, y)
        sf = y - FS[q]
        sf2 = sf * sf
        sf3 = sf2 * sf
        for k in range(6):
            fr[k] = FT[q, 0, k] + sf * FT[q, 1, k] + sf2 * FT[q, 2, k] + sf3 * FT[q, 3, k]
        kk = P[4]
        if kk != 1.0:
            for k in range(6):
                fr[k] *= kk
        phi = th + P[5] if P[5] != 0.0 else th
        cs, sn = math.cos(phi), math.sin(phi)
        yy[0, 0], yy[0, 2] = fr[0], fr[3]
        yy[1, 0] = cs * fr[1] - sn * fr[2]
        yy[1, 2] = cs * fr[4] - sn * fr[5]
        yy[2, 0] = sn * fr[1] + cs * fr[2]
        yy[2, 2] = sn * fr[4] + cs * fr[5]
        g0, g1, g2 = yy[0, 0], yy[1, 0], yy[2, 0]
        yy[0, 1] = -(tpu * g1 + tpv * g2)
        yy[1, 1] = tpu * g0 - tw * g2
        yy[2, 1] = tpv * g0 + tw * g1
        for c in range(3):
            yy[0, c] *= inv
            yy[0, c] -= uw * yy[1, c]
            yy[1, c] *= rq
            yy[2, c] *= w
        yy[0, 1] += 1.0
        yy[3, 0], yy[3, 1], yy[3, 2] = 1.0, 0.0, 0.0
        if any_ext:
            yy[0, 0] += ext
        for k in range(3):
            for c in range(3):
                acc = (row[k] * yy[0, c] + row[3 + k] * yy[1, c] + row[6 + k] * yy[2, c]
                       + row[9 + k] * yy[3, c])
                if c == 0:
                    f[i, k] = acc
                else:
                    jac[i, k, c - 1] = acc


def _surface_rows(kind: int, tau: np.ndarray, n0: int, n1: int, P: np.ndarray, RT: np.ndarray,
                  RI: np.ndarray, RS: np.ndarray, FT: np.ndarray, FI: np.ndarray, FS: np.ndarray,
                  f: np.ndarray, jac: np.ndarray) -> None:
    """``f`` (rows, d) and ``jac`` (rows, d, m) of the surface at ``tau[n0:n1]`` (rows, m)."""
    if kind == _PT:
        _pt_rows(tau, n0, n1, P, RT, RI, RS, FT, FI, FS, f, jac)
    elif kind == _CYL:
        r = P[0]
        for i in range(n0, n1):
            t0, t1 = tau[i, 0], tau[i, 1]
            f[i, 0] = r * math.cos(t0)
            f[i, 1] = t1
            f[i, 2] = r * math.sin(t0)
            jac[i, 0, 0] = -r * math.sin(t0)
            jac[i, 1, 0] = 0.0
            jac[i, 2, 0] = r * math.cos(t0)
            jac[i, 0, 1] = 0.0
            jac[i, 1, 1] = 1.0
            jac[i, 2, 1] = 0.0
    elif kind == _TORUS:
        big, small = P[0], P[1]
        for i in range(n0, n1):
            c1, s1 = math.cos(tau[i, 0]), math.sin(tau[i, 0])
            c2, s2 = math.cos(tau[i, 1]), math.sin(tau[i, 1])
            rho = big + small * c2
            f[i, 0] = rho * c1
            f[i, 1] = rho * s1
            f[i, 2] = small * s2
            jac[i, 0, 0] = -rho * s1
            jac[i, 1, 0] = rho * c1
            jac[i, 2, 0] = 0.0
            jac[i, 0, 1] = -small * s2 * c1
            jac[i, 1, 1] = -small * s2 * s1
            jac[i, 2, 1] = small * c2
    elif kind == _PLANE:
        # P = [origin (3), J (3 × 2, row-major)]
        for i in range(n0, n1):
            for k in range(3):
                f[i, k] = P[k] + (tau[i, 0] * P[3 + 2 * k] + tau[i, 1] * P[4 + 2 * k])
                jac[i, k, 0] = P[3 + 2 * k]
                jac[i, k, 1] = P[4 + 2 * k]
    else:  # _CIRCLE: P = [radius, rate]
        r, rate = P[0], P[1]
        g = r * rate
        for i in range(n0, n1):
            a = rate * tau[i, 0]
            f[i, 0] = r * math.cos(a)
            f[i, 1] = r * math.sin(a)
            jac[i, 0, 0] = -g * math.sin(a)
            jac[i, 1, 0] = g * math.cos(a)


def _assumption_bad(norm: np.ndarray, jac: np.ndarray, n0: int, n: int, wnorm: float) -> bool:
    """The check of ``GuidingField._assumption`` on ``norm[n0:n0 + n]`` (True: Assumption 1 fails)."""
    lo, hi = norm[n0], norm[n0]
    for i in range(n0, n0 + n):
        lo = min(lo, norm[i])
        hi = max(hi, norm[i])
    if lo > 1e-6 * hi:
        return False
    d, m = jac.shape[1], jac.shape[2]
    for i in range(n0, n0 + n):
        s = 0.0
        for a in range(d):
            for b in range(m):
                s += jac[i, a, b] * jac[i, a, b]
        tol = _ASSUMPTION_RTOL * math.sqrt(s) * wnorm
        if not norm[i] > tol:
            return True
    return False


def _field(full: bool, xi: np.ndarray, d: int, C: np.ndarray, w: np.ndarray, kv: np.ndarray,
           kc: np.ndarray, dstar: np.ndarray, bvec: np.ndarray, indptr: np.ndarray,
           indices: np.ndarray, ldata: np.ndarray, kind: int, P: np.ndarray, RT: np.ndarray,
           RI: np.ndarray, RS: np.ndarray, FT: np.ndarray, FI: np.ndarray, FS: np.ndarray,
           taus: np.ndarray, fs: np.ndarray, js: np.ndarray, jw: np.ndarray, jwn: np.ndarray,
           out: np.ndarray, es: np.ndarray, ec: np.ndarray, rnc: np.ndarray, alpha: np.ndarray,
           xstar: np.ndarray, dvec: np.ndarray, info: np.ndarray) -> int:
    """``GuidingField._evaluate`` for all robots: ``ξ̇`` into ``out`` (n, d + m).

    ``C = [v_c, ε², decoupled, nonuniform, normalize, max k, ‖w‖, ε]``. Scratch: ``taus`` (2n, m),
    ``fs`` (2n, d), ``js`` (2n, d, m), ``jw`` (2n, d), ``jwn`` (2n,). With ``full`` also the
    diagnostics ``es`` (n, d), signed ``ec`` (n, m), ``rnc``, ``alpha``, ``dvec = scale · r`` (n,),
    ``xstar`` (n, d + m) and ``info[0]`` the racing rate ``max (scale² r ‖J w‖)`` over the robots
    within ``2 ε ‖J w‖`` of the singular set (-1 if none). Returns an error code (0 = fine).
    """
    n = xi.shape[0]
    m = xi.shape[1] - d
    vc, eps2 = C[0], C[1]
    decoupled, nonuniform, normalize = C[2] != 0.0, C[3] != 0.0, C[4] != 0.0
    for i in range(n):
        for a in range(d + m):
            if not math.isfinite(xi[i, a]):
                return NONFINITE_STATE
    rows = 2 * n if (nonuniform or full) else n
    for i in range(n):
        for b in range(m):
            taus[i, b] = xi[i, d + b]
            taus[n + i, b] = xi[i, d + b] - dstar[i, b]
    ns = 2 * n if nonuniform else n
    _surface_rows(kind, taus, 0, ns, P, RT, RI, RS, FT, FI, FS, fs, js)
    for i in range(ns):
        s = 0.0
        for a in range(d):
            acc = 0.0
            for b in range(m):
                acc += js[i, a, b] * w[b]
            jw[i, a] = acc
            s += acc * acc
        jwn[i] = math.sqrt(s)
    if _assumption_bad(jwn, js, 0, n, C[6]):
        return ASSUMPTION_TAU
    if nonuniform and _assumption_bad(jwn, js, n, n, C[6]):
        return ASSUMPTION_STAR
    if full and not nonuniform:
        _surface_rows(kind, taus, n, rows, P, RT, RI, RS, FT, FI, FS, fs, js)
    phi = np.empty(d)
    kphi = np.empty(d)
    cvec = np.empty(m)
    chi_n_vi = np.empty(m)
    u = np.empty(m)
    vi = np.empty(m)
    ph = np.empty(d)
    # pass 1: denominators; the gain adaptation rescales K φ of every robot once any is low
    den2 = np.empty(n)
    a2v = np.empty(n)
    b1v = np.empty(n)
    c2v = np.empty(n)
    anylow = False
    for i in range(n):
        b1 = 0.0
        c2 = 0.0
        for a in range(d):
            kp = (xi[i, a] - fs[i, a]) * kv[a]
            b1 += jw[i, a] * kp
            c2 += kp * kp
        a2 = jwn[i] * jwn[i]
        dd = a2 - 2.0 * b1 + c2
        if not math.isfinite(dd):
            return NONFINITE_DEN
        den2[i], a2v[i], b1v[i], c2v[i] = dd, a2, b1, c2
        if dd < eps2 * a2:
            anylow = True
    racing = -1.0
    for i in range(n):
        al = 1.0
        dd = den2[i]
        delta2 = eps2 * a2v[i]
        if normalize and anylow and dd < delta2:
            b1, c2, a2 = b1v[i], c2v[i], a2v[i]
            disc = math.sqrt(max(b1 * b1 - c2 * (a2 - delta2), 0.0))
            r_lo = (b1 - disc) / c2
            r_hi = (b1 + disc) / c2
            al = r_lo if abs(r_lo - 1.0) <= abs(r_hi - 1.0) else r_hi
            dd = delta2
        denom = math.sqrt(dd)
        for a in range(d):
            phi[a] = xi[i, a] - fs[i, a]
            kphi[a] = phi[a] * kv[a]
            if normalize and anylow:
                kphi[a] = kphi[a] * al
        for b in range(m):
            acc = 0.0
            for a in range(d):
                acc += js[i, a, b] * kphi[a]
            chi_n_vi[b] = acc
            e = 0.0
            for jj in range(indptr[i], indptr[i + 1]):
                e += ldata[jj] * xi[indices[jj], d + b]
            e = e - bvec[i, b]
            if full:
                ec[i, b] = e
            cvec[b] = -kc[b] * e
        r = jwn[i] / jwn[n + i] if nonuniform else 1.0
        if decoupled:
            for b in range(m):
                u[b] = r * cvec[b] - chi_n_vi[b]
                vi[b] = r * (w[b] + cvec[b])
            for a in range(d):
                acc = 0.0
                for b in range(m):
                    acc += js[i, a, b] * (r * w[b] + u[b])
                ph[a] = acc - kphi[a]
        else:
            for b in range(m):
                vi[b] = r * (w[b] + cvec[b]) + chi_n_vi[b]
            for a in range(d):
                ph[a] = r * jw[i, a] - kphi[a]
        scale = vc / denom if normalize else 1.0
        for a in range(d):
            out[i, a] = ph[a] * scale
        for b in range(m):
            out[i, d + b] = vi[b] * scale
        if not full:
            continue
        nn = 0.0
        nc = 0.0
        for a in range(d):
            nn += kphi[a] * kphi[a]
            if decoupled:
                acc = 0.0
                for b in range(m):
                    acc += js[i, a, b] * u[b]
                nc += -kphi[a] * acc
        for b in range(m):
            nn += chi_n_vi[b] * chi_n_vi[b]
            nc += chi_n_vi[b] * (u[b] if decoupled else r * cvec[b])
        rnc[i] = 1.0 + nc / nn if nn > 0.0 else math.nan
        for a in range(d):
            es[i, a] = phi[a]
            xstar[i, a] = fs[n + i, a]
        for b in range(m):
            xstar[i, d + b] = taus[n + i, b]
        alpha[i] = al
        dvec[i] = scale * r
        if denom < 2.0 * C[7] * jwn[i]:
            racing = max(racing, scale * scale * r * jwn[i])
    if full:
        info[0] = racing
    return OK


def _phi(U: np.ndarray, sq: np.ndarray, coef: np.ndarray, rhs: np.ndarray, out: np.ndarray) -> None:
    """``out = h φ(hA) rhs = sq · (U (coef · (Uᵀ (rhs / sq))))`` (``ConsensusFlow.phi``), (n, m)."""
    n, m = rhs.shape
    t = np.empty((n, m))
    for k in range(n):
        for b in range(m):
            acc = 0.0
            for i in range(n):
                acc += U[i, k] * (rhs[i, b] / sq[i])
            t[k, b] = coef[k, b] * acc
    for i in range(n):
        for b in range(m):
            acc = 0.0
            for k in range(n):
                acc += U[i, k] * t[k, b]
            out[i, b] = sq[i] * acc


def _flow_matrix(lap: np.ndarray, dvec: np.ndarray, S: np.ndarray, sq: np.ndarray) -> None:
    """``sq = √D`` and ``S = D^½ L D^½`` (n, n) as :class:`~guidance.kinematic.ConsensusFlow` builds
    them (the input of its ``eigh``)."""
    n = dvec.shape[0]
    for i in range(n):
        sq[i] = math.sqrt(dvec[i])
    for i in range(n):
        for j in range(n):
            S[i, j] = sq[i] * lap[i, j] * sq[j]


def _period(integ: int, substeps: int, h: float, xi: np.ndarray, xdot: np.ndarray, d: int,
            U: np.ndarray, sq: np.ndarray, lam: np.ndarray, dvec: np.ndarray,
            C: np.ndarray, w: np.ndarray, kv: np.ndarray, kc: np.ndarray, dstar: np.ndarray,
            bvec: np.ndarray, indptr: np.ndarray, indices: np.ndarray, ldata: np.ndarray, kind: int,
            P: np.ndarray, RT: np.ndarray, RI: np.ndarray, RS: np.ndarray, FT: np.ndarray,
            FI: np.ndarray, FS: np.ndarray, taus: np.ndarray, fs: np.ndarray, js: np.ndarray,
            jw: np.ndarray, jwn: np.ndarray, work: np.ndarray, rate: np.ndarray, nxt: np.ndarray,
            counts: np.ndarray, blowup: float) -> int:
    """One held-velocity guidance period (``_hold_velocity_step``) from ``xi`` with ``ξ̇ = xdot``.

    ``integ``: EXP_EULER / ETD2RK with the eigen-decomposition ``S = U diag(lam) Uᵀ`` of
    ``D^½ L D^½`` (``sq = √D``, ``D = dvec`` (n,)) on ``substeps`` sub-steps, or RK4 (``U``,
    ``sq``, ``lam`` unused). Writes ``nxt`` (n, d + m); ``counts[0]`` is the number of field
    evaluations. Scratch ``work`` (n, d + m) holds the last evaluated state (read it on an
    error). Returns an error code, ``BLOWUP`` when some entry of ``nxt`` is not below ``blowup`` in
    magnitude (or NaN): the runner's divergence test."""
    n = xi.shape[0]
    m = xi.shape[1] - d
    hs = h / substeps
    tau = np.empty((n, m))
    f0 = np.empty((n, m))
    tp = np.empty((n, m))
    fp = np.empty((n, m))
    dn = np.empty((n, m))
    corr = np.empty((n, m))
    for i in range(n):
        for b in range(m):
            tau[i, b] = xi[i, d + b]
    phi1 = np.empty((lam.shape[0], m))
    phi2 = np.empty((lam.shape[0], m))
    if integ != RK4:
        # h φ1(h A), h φ2(h A) on the eigenvalues (ConsensusFlow); series below 1e-4
        for k in range(lam.shape[0]):
            for b in range(m):
                z = -hs * max(lam[k], 0.0) * kc[b]
                if abs(z) < 1e-4:
                    phi1[k, b] = hs * (1.0 + z / 2.0)
                    phi2[k, b] = hs * (0.5 + z / 6.0)
                else:
                    e = math.expm1(z)
                    phi1[k, b] = hs * (e / z)
                    phi2[k, b] = hs * ((e - z) / (z * z))
    evals = 0
    if integ == RK4:
        k1 = np.empty((n, m))
        k2 = np.empty((n, m))
        k3 = np.empty((n, m))
        k4 = np.empty((n, m))
        for j in range(substeps):
            for st in range(4):
                for i in range(n):
                    for a in range(d):
                        xa = xi[i, a] + (j * hs) * xdot[i, a]
                        if st == 0:
                            work[i, a] = xa
                        elif st < 3:
                            work[i, a] = xa + 0.5 * hs * xdot[i, a]
                        else:
                            work[i, a] = xa + hs * xdot[i, a]
                    for b in range(m):
                        if st == 0:
                            work[i, d + b] = tau[i, b]
                        elif st == 1:
                            work[i, d + b] = tau[i, b] + 0.5 * hs * k1[i, b]
                        elif st == 2:
                            work[i, d + b] = tau[i, b] + 0.5 * hs * k2[i, b]
                        else:
                            work[i, d + b] = tau[i, b] + hs * k3[i, b]
                code = _field(False, work, d, C, w, kv, kc, dstar, bvec, indptr, indices, ldata,
                              kind, P, RT, RI, RS, FT, FI, FS, taus, fs, js, jw, jwn, rate,
                              rate, rate, jwn, jwn, rate, jwn, jwn)
                evals += 1
                if code != OK:
                    counts[0] = evals
                    return code
                kk = k1 if st == 0 else (k2 if st == 1 else (k3 if st == 2 else k4))
                for i in range(n):
                    for b in range(m):
                        kk[i, b] = rate[i, d + b]
            for i in range(n):
                for b in range(m):
                    tau[i, b] = tau[i, b] + (hs / 6.0) * (
                        k1[i, b] + 2.0 * k2[i, b] + 2.0 * k3[i, b] + k4[i, b])
    else:
        for j in range(substeps):
            if j == 0:
                for i in range(n):
                    for b in range(m):
                        f0[i, b] = xdot[i, d + b]
            else:
                for i in range(n):
                    for a in range(d):
                        work[i, a] = xi[i, a] + (j * hs) * xdot[i, a]
                    for b in range(m):
                        work[i, d + b] = tau[i, b]
                code = _field(False, work, d, C, w, kv, kc, dstar, bvec, indptr, indices, ldata,
                              kind, P, RT, RI, RS, FT, FI, FS, taus, fs, js, jw, jwn, rate,
                              rate, rate, jwn, jwn, rate, jwn, jwn)
                evals += 1
                if code != OK:
                    counts[0] = evals
                    return code
                for i in range(n):
                    for b in range(m):
                        f0[i, b] = rate[i, d + b]
            _phi(U, sq, phi1, f0, corr)
            for i in range(n):
                for b in range(m):
                    tp[i, b] = tau[i, b] + corr[i, b]
            if integ == EXP_EULER:
                for i in range(n):
                    for b in range(m):
                        tau[i, b] = tp[i, b]
                continue
            for i in range(n):
                for a in range(d):
                    work[i, a] = (xi[i, a] + (j * hs) * xdot[i, a]) + hs * xdot[i, a]
                for b in range(m):
                    work[i, d + b] = tp[i, b]
            code = _field(False, work, d, C, w, kv, kc, dstar, bvec, indptr, indices, ldata,
                          kind, P, RT, RI, RS, FT, FI, FS, taus, fs, js, jw, jwn, rate,
                          rate, rate, jwn, jwn, rate, jwn, jwn)
            evals += 1
            if code != OK:
                counts[0] = evals
                return code
            for i in range(n):
                for b in range(m):
                    fp[i, b] = rate[i, d + b]
            # dn = f_p - f0 - A (τ_p - τ), A v = -(D (L v)) k_c
            for i in range(n):
                for b in range(m):
                    lv = 0.0
                    for jj in range(indptr[i], indptr[i + 1]):
                        k = indices[jj]
                        lv += ldata[jj] * (tp[k, b] - tau[k, b])
                    dn[i, b] = fp[i, b] - f0[i, b] - (-(dvec[i] * lv) * kc[b])
            _phi(U, sq, phi2, dn, corr)
            for i in range(n):
                for b in range(m):
                    tau[i, b] = tp[i, b] + corr[i, b]
    counts[0] = evals
    blown = False
    for i in range(n):
        for a in range(d):
            nxt[i, a] = xi[i, a] + h * xdot[i, a]
            if not abs(nxt[i, a]) < blowup:
                blown = True
        for b in range(m):
            nxt[i, d + b] = tau[i, b]
            if not abs(tau[i, b]) < blowup:
                blown = True
    return BLOWUP if blown else OK


@dataclass(frozen=True)
class Kernels:
    """The compiled kernels: :func:`_field`, :func:`_flow_matrix` and :func:`_period`."""

    field: Callable[..., int]
    flow_matrix: Callable[..., None]
    period: Callable[..., int]


def available() -> bool:
    """True when numba can be imported (the fast path is possible)."""
    try:
        importlib.import_module("numba")
    except ImportError:
        return False
    return True


@functools.cache
def kernels() -> Kernels:
    """Compile (or load from numba's on-disk cache) the kernels; once per process."""
    numba: Any = importlib.import_module("numba")
    jit = functools.partial(numba.njit, cache=True, nogil=True, error_model="numpy")
    g = {"_search_right": jit(_search_right)}
    g["_pt_rows"] = _rebind(_pt_rows, g, jit)
    rows = _rebind(_surface_rows, g, jit)
    g["_surface_rows"] = rows
    g["_assumption_bad"] = _rebind(_assumption_bad, g, jit)
    fld = _rebind(_field, g, jit)
    g["_field"] = fld
    g["_phi"] = _rebind(_phi, g, jit)
    per = _rebind(_period, g, jit)
    return Kernels(field=fld, flow_matrix=jit(_flow_matrix), period=per)


def _rebind(fn: Callable[..., Any], names: dict[str, Any], jit: Callable[..., Any]) -> Any:
    """``jit(fn)`` with the helper names it calls resolved to their compiled versions."""
    import types

    glb = dict(fn.__globals__)
    glb.update(names)
    clone = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    clone.__module__ = fn.__module__
    clone.__qualname__ = fn.__qualname__
    return jit(clone)


# -- plans: the arrays a kernel needs for one field ---------------------------------------------


@dataclass(frozen=True)
class FastField:
    """Constant arrays of one :class:`GuidingField` and its surface, laid out for the kernels.

    ``args`` is the tuple ``(C, w, k, kc, Δ*, b, indptr, indices, data, kind, P, RT, RI, RS, FT,
    FI, FS)`` passed to every kernel call (``C`` as in :func:`_field`); ``lap`` the dense
    Laplacian (n, n) and ``symmetric`` whether it is symmetric (the exponential integrators need
    it)."""

    field: GuidingField
    args: tuple[Any, ...]
    lap: np.ndarray
    symmetric: bool


def _surface_spec(surface: object, m: int, d: int) -> tuple[Any, ...] | None:
    """``(kind, P, RT, RI, RS, FT, FI, FS)`` of a supported surface, else None."""
    e1, e3 = np.zeros(1), np.zeros((1, 1, 1))  # placeholders for the tables a kind does not use
    if type(surface) is PTFrameSurface and (m, d) == (2, 3):
        ref, form = surface._hermite_ref, surface.formation
        if ref is None or type(form) is not HermiteCurve:
            return None
        if surface._k_const is None or surface._b_const is None:
            return None
        a_f = float(form.domain[0])
        P = np.array([surface.domain_r[0], float(surface.closed_r), surface.period_r
                      if surface.closed_r else 0.0, surface._length, surface._k_const,
                      surface._b_const, a_f, float(form.closed),
                      form.period if form.closed else 0.0])
        return (_PT, P, np.ascontiguousarray(surface._table), np.ascontiguousarray(surface._inner),
                np.ascontiguousarray(surface._starts), np.ascontiguousarray(form._tables[1]),
                np.ascontiguousarray(form._inner), np.ascontiguousarray(form._starts))
    if type(surface) is Cylinder and (m, d) == (2, 3):
        return (_CYL, np.array([surface.radius], dtype=float), e3, e1, e1, e3, e1, e1)
    if type(surface) is Torus and (m, d) == (2, 3):
        return (_TORUS, np.array([surface.major_radius, surface.minor_radius], dtype=float),
                e3, e1, e1, e3, e1, e1)
    if type(surface) is Plane and (m, d) == (2, 3):
        P = np.concatenate([surface.origin, surface._j.ravel()])
        return (_PLANE, P, e3, e1, e1, e3, e1, e1)
    if type(surface) is CirclePath and (m, d) == (1, 2):
        return (_CIRCLE, np.array([surface.radius, surface.rate], dtype=float), e3, e1, e1, e3, e1, e1)
    return None


def plan(fld: GuidingField) -> FastField | None:
    """The kernel arrays of ``fld``, or None when its surface is not supported."""
    spec = _surface_spec(fld.surface, fld.m, fld.d)
    if spec is None:
        return None
    lap_sp, b = fld.coordination_arrays()
    lap_sp = lap_sp.tocsr()  # the field's own matrix, in its own entry order (not re-sorted)
    C = np.array([fld.vc, fld.singular_threshold**2, float(fld.decoupled), float(fld.nonuniform),
                  float(fld.normalize), float(np.max(fld.k)), float(np.linalg.norm(fld.w)),
                  fld.singular_threshold])
    args = (C, np.ascontiguousarray(fld.w, dtype=float), np.ascontiguousarray(fld.k, dtype=float),
            np.ascontiguousarray(fld.kc, dtype=float), np.ascontiguousarray(fld.delta_star, dtype=float),
            np.ascontiguousarray(b, dtype=float), lap_sp.indptr.astype(np.int64),
            lap_sp.indices.astype(np.int64), lap_sp.data.astype(float), *spec)
    lap = fld.graph.laplacian()
    return FastField(fld, args, lap, bool(np.allclose(lap, lap.T)))
