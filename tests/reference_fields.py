"""Independent one-robot implementation of the paper's fields, written term by term from the
equations with explicit loops; the vectorized ``guidance.fields`` is tested against it."""

from __future__ import annotations

import numpy as np


def one_robot(name, surface, adjacency, deltas, xi, i, k, kc, v, vc):
    """ξ̇ of robot ``i`` per (10), (11)/(14), (16)-(17), (19)-(20), (22)-(26) and (36)."""
    n, dm = xi.shape
    m = deltas.shape[0]
    d = dm - m
    x, tau = xi[i, :d], xi[i, d:]
    f = surface.f(tau[None, :])[0]
    jac = surface.jacobian(tau[None, :])[0]
    phi = x - f
    grads = []
    for j in range(d):
        g = np.zeros(dm)
        g[j] = 1.0
        g[d:] = -jac[j, :]
        grads.append(g)
    chi_n = -sum(k[j] * phi[j] * grads[j] for j in range(d))

    def chi_t_at(jac_):
        if m == 2:
            v4, v5 = v
            return -v5 * np.concatenate([jac_[:, 0], [1.0, 0.0]]) + v4 * np.concatenate(
                [jac_[:, 1], [0.0, 1.0]]
            )
        return v[0] * np.concatenate([jac_[:, 0], [1.0]])

    chi_t = chi_t_at(jac)
    e_c = np.zeros(m)
    for kk in range(m):
        for j in range(n):
            e_c[kk] += adjacency[i, j] * (xi[i, d + kk] - xi[j, d + kk] - deltas[kk, i, j])
    c = -np.asarray(kc) * e_c
    s = []
    for kk in range(m):
        sk = np.zeros(dm)
        sk[:d] = jac[:, kk]
        sk[d + kk] = 1.0
        s.append(sk)
    denom = np.linalg.norm(chi_t[:d] + chi_n[:d])
    delta_star = np.array([sum(deltas[kk, i, j] for j in range(n)) / n for kk in range(m)])
    jac_star = surface.jacobian((tau - delta_star)[None, :])[0]
    r = np.linalg.norm(chi_t[:d]) / np.linalg.norm(chi_t_at(jac_star)[:d])
    if name == "gvf":
        num = chi_t + chi_n + np.concatenate([np.zeros(d), c])
    elif name == "dgvf":
        num = chi_t + chi_n + sum((c[kk] - chi_n[d + kk]) * s[kk] for kk in range(m))
    elif name == "ngvf":
        num = r * chi_t + chi_n + np.concatenate([np.zeros(d), r * c])
    elif name == "dngvf":
        num = r * chi_t + chi_n + sum((r * c[kk] - chi_n[d + kk]) * s[kk] for kk in range(m))
    else:
        raise KeyError(name)
    return vc * num / denom
