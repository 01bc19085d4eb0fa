"""Coordination graph (Sec. II.C) and formations of desired virtual-coordinate differences (3)-(4).

Convention (the paper's): ``adjacency[i, j] = a_ij > 0`` when robot ``i`` receives from robot ``j``;
an edge ``(j, i)`` of the edge set means information flows from ``j`` to ``i``.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from ._validation import as_float_array, count
from .errors import FormationError, GraphError, ShapeError, SpanningTreeWarning


class Graph:
    """Directed, optionally weighted coordination graph of ``n`` robots.

    Parameters
    ----------
    adjacency : (n, n) array_like
        ``a_ij >= 0``; ``a_ij > 0`` when robot ``i`` receives from robot ``j``. The diagonal must be 0.
    """

    def __init__(self, adjacency: object) -> None:
        a = as_float_array("adjacency", adjacency, (None, None))
        n = a.shape[0]
        if a.shape != (n, n) or n == 0:
            raise ShapeError(f"adjacency must be a non-empty square (n, n) matrix, got {a.shape}")
        if np.any(a < 0):
            i, j = np.argwhere(a < 0)[0]
            raise GraphError(f"adjacency entries must be >= 0, got adjacency[{i}, {j}] = {a[i, j]}")
        if np.any(np.diag(a) != 0):
            i = int(np.flatnonzero(np.diag(a))[0])
            raise GraphError(f"adjacency must have a zero diagonal (no self-loops), got [{i}, {i}]")
        self._a = sparse.csr_array(a)
        self._a.eliminate_zeros()
        self.n = n
        coo = self._a.tocoo()
        #: receiver, sender and weight of every edge, in CSR order
        self.receivers: np.ndarray = coo.row.astype(np.intp)
        self.senders: np.ndarray = coo.col.astype(np.intp)
        self.weights: np.ndarray = coo.data.astype(float)
        self.in_degree: np.ndarray = np.asarray(self._a.sum(axis=1)).ravel()

    # -- constructors -------------------------------------------------------------------------
    @classmethod
    def ring(cls, n: int, directed: bool = False) -> Graph:
        """Ring of ``n`` robots: robot i receives from i-1 (and from i+1 unless ``directed``)."""
        n = _count(n)
        a = np.zeros((n, n))
        if n > 1:
            idx = np.arange(n)
            a[idx, (idx - 1) % n] = 1.0
            if not directed:
                a[idx, (idx + 1) % n] = 1.0
            np.fill_diagonal(a, 0.0)
        return cls(a)

    @classmethod
    def complete(cls, n: int) -> Graph:
        """Every robot receives from every other one."""
        n = _count(n)
        return cls(np.ones((n, n)) - np.eye(n))

    @classmethod
    def from_edges(cls, n: int, edges: Iterable[tuple[int, int]], weight: float = 1.0) -> Graph:
        """Graph from the paper's edge set: ``(i, j)`` means robot ``j`` receives from robot ``i``."""
        n = _count(n)
        a = np.zeros((n, n))
        try:
            items = list(edges)
        except TypeError as exc:
            raise GraphError(
                f"edges must be an iterable of (sender, receiver) pairs, got {type(edges).__name__}"
            ) from exc
        for k, e in enumerate(items):
            try:
                i, j = (int(x) for x in e)
            except (TypeError, ValueError) as exc:
                raise GraphError(f"edges[{k}] must be a pair (sender, receiver), got {e!r}") from exc
            if not (0 <= i < n and 0 <= j < n):
                raise GraphError(f"edges[{k}] = {e!r} names a robot outside 0..{n - 1}")
            if i == j:
                raise GraphError(f"edges[{k}] = {e!r} is a self-loop")
            a[j, i] = weight
        return cls(a)

    # -- properties ---------------------------------------------------------------------------
    @property
    def adjacency(self) -> np.ndarray:
        """Dense (n, n) adjacency matrix (a copy)."""
        return self._a.toarray()

    @property
    def adjacency_sparse(self) -> sparse.csr_array:
        return self._a

    def laplacian(self) -> np.ndarray:
        """Dense Laplacian of eq. (5): ``l_ii = Σ_{j≠i} a_ij``, ``l_ij = -a_ij``."""
        return np.diag(self.in_degree) - self._a.toarray()

    def laplacian_sparse(self) -> sparse.csr_array:
        return sparse.csr_array(sparse.diags_array(self.in_degree) - self._a)

    def has_spanning_tree(self) -> bool:
        """True when some robot has a directed information path to every other robot.

        Equivalent: the condensation of the information-flow graph (edge j→i for a_ij > 0) has
        exactly one strongly connected component with no incoming edge.
        """
        if self.n == 1:
            return True
        flow = self._a.T.tocsr()  # flow[j, i] = a_ij: information flows j -> i
        ncomp, labels = csgraph.connected_components(flow, directed=True, connection="strong")
        has_input = np.zeros(ncomp, dtype=bool)
        inter = labels[self.receivers] != labels[self.senders]
        has_input[labels[self.receivers[inter]]] = True
        return int(np.count_nonzero(~has_input)) == 1

    def require_spanning_tree(self, allow_missing: bool = False) -> None:
        """Raise :class:`GraphError` (or warn, with ``allow_missing``) without a spanning tree."""
        if self.has_spanning_tree():
            return
        msg = (
            f"graph of {self.n} robots has no directed spanning tree: coordination errors cannot"
            " converge (Lemma 1)"
        )
        if allow_missing:
            warnings.warn(msg, SpanningTreeWarning, stacklevel=3)
        else:
            raise GraphError(msg + "; pass allow_no_spanning_tree=True to proceed anyway")

    def __repr__(self) -> str:
        return f"Graph(n={self.n}, edges={len(self.weights)})"


def _count(n: object) -> int:
    return count("n", n, error=GraphError)


class Formation:
    """Desired virtual-coordinate differences Δ_1 … Δ_m of eq. (3), one (n, n) matrix each.

    ``Δ_k[i, j]`` is the desired ``τ_k^[i] - τ_k^[j]``. Matrices are checked against (4a)-(4c).
    """

    def __init__(self, *deltas: object, atol: float = 1e-9) -> None:
        if not deltas:
            raise FormationError("Formation needs at least one Δ matrix")
        mats = []
        for k, d in enumerate(deltas, start=1):
            m = as_float_array(f"delta{k}", d, (None, None))
            if m.shape[0] != m.shape[1]:
                raise ShapeError(f"delta{k} must be square (n, n), got {m.shape}")
            if m.shape[0] == 0:
                raise ShapeError(f"delta{k} must describe at least one robot, got shape {m.shape}")
            mats.append(m)
        n = mats[0].shape[0]
        for k, m in enumerate(mats, start=1):
            if m.shape != (n, n):
                raise ShapeError(f"delta{k} has shape {m.shape}, but delta1 has {(n, n)}")
            _check_consistent(f"delta{k}", m, atol)
        self.deltas: np.ndarray = np.stack(mats)  # (m, n, n)
        self.deltas.setflags(write=False)
        self.n = n
        self.m = len(mats)

    @classmethod
    def from_offsets(cls, *offsets: object) -> Formation:
        """``Δ_k[i, j] = d_k[i] - d_k[j]`` from per-robot offsets ``d_k`` of shape (n,)."""
        if not offsets:
            raise FormationError("from_offsets needs at least one offset vector")
        vecs = [as_float_array(f"d{k}", d, (None,)) for k, d in enumerate(offsets, start=1)]
        n = vecs[0].shape[0]
        if n == 0:
            raise ShapeError("d1 must hold one offset per robot, got an empty vector")
        for k, v in enumerate(vecs, start=1):
            if v.shape != (n,):
                raise ShapeError(f"d{k} has shape {v.shape}, but d1 has {(n,)}")
        return cls(*[v[:, None] - v[None, :] for v in vecs])

    @classmethod
    def zeros(cls, n: int, m: int = 2) -> Formation:
        """All robots at the same virtual coordinates (``n`` robots, ``m`` Δ matrices)."""
        n = _count(n)
        m = count("m", m, error=FormationError)
        return cls(*[np.zeros((n, n))] * m)

    @property
    def delta1(self) -> np.ndarray:
        return self.deltas[0]

    @property
    def delta2(self) -> np.ndarray:
        if self.m < 2:
            raise FormationError("this formation has a single virtual coordinate (no delta2)")
        return self.deltas[1]

    def offsets(self) -> np.ndarray:
        """Per-robot offsets ``d`` (m, n) with ``Δ_k[i, j] = d_k[i] - d_k[j]`` and ``d_k[0] = 0``."""
        return self.deltas[:, :, 0].copy()

    def delta_star(self) -> np.ndarray:
        """Δ* of eq. (23), shape (n, m): ``Δ*_k[i] = Σ_j Δ_k[i, j] / n``."""
        return self.deltas.mean(axis=2).T

    def __repr__(self) -> str:
        return f"Formation(n={self.n}, m={self.m})"


def _check_consistent(name: str, d: np.ndarray, atol: float) -> None:
    scale = atol * max(1.0, float(np.max(np.abs(d))))
    diag = np.abs(np.diag(d))
    if np.any(diag > scale):
        i = int(np.argmax(diag))
        raise FormationError(f"{name}[{i}, {i}] = {d[i, i]} violates (4b): diagonal must be 0")
    asym = np.abs(d + d.T)
    if np.any(asym > scale):
        i, j = (int(x) for x in np.argwhere(asym > scale)[0])
        raise FormationError(
            f"{name}[{i}, {j}] = {d[i, j]} and {name}[{j}, {i}] = {d[j, i]} violate (4a):"
            " they must be opposite"
        )
    # (4c) for every p is equivalent to Δ[i, j] = Δ[i, 0] - Δ[j, 0] given (4a)-(4b)
    implied = d[:, :1] - d[:, 0][None, :]
    bad = np.abs(d - implied) > scale
    if np.any(bad):
        i, j = (int(x) for x in np.argwhere(bad)[0])
        raise FormationError(
            f"{name}[{i}, {j}] = {d[i, j]} violates (4c): it must equal {name}[{i}, 0] -"
            f" {name}[{j}, 0] = {implied[i, j]}"
        )
