"""Vertical separation: keep fixed-wing aircraft apart by height when they close in, under any field.

A fixed-wing cannot stop or turn on the spot, but it can change height within seconds; so, as
TCAS does, conflicts are resolved vertically. Every step:

* a pair (i, j) is **close** when its distance is below ``near_m`` now or, at the current relative
  velocity, its closest approach within ``horizon_s`` comes nearer than ``near_m``;
* a close pair is **in conflict** when its vertical gap is below ``vertical_gap_m`` — or when one of
  the two already holds a layer (below);
* vehicles linked by conflicts form a cluster; the cluster's vehicles without a layer get one:
  heights ``vertical_gap_m`` apart, ranked by their current height (ties: by number), centred on the
  cluster's mean height at that moment, or, when the cluster already has layers, stacked above its
  highest (below its lowest when that is nearer and above ``floor_z_m``);
* a vehicle with a layer flies to it (climb at most ``climb_m_s``, sink at most ``sink_m_s``, with a
  proportional gain of ``1/tau_s`` near it) and holds it; the field's horizontal velocity is flown;
* a vehicle with no close pair left loses its layer: the field has it again.

A dense cluster (a take-off grid whose vehicles leave for their slots) is layered at once, so every
pair of it ends ``vertical_gap_m`` or more apart in height; a formation that keeps its spacing above
``near_m`` never sees the term, so there the field is the paper's. Vectors are (n, 3), any
right-handed frame with z up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from .errors import ParameterError, ShapeError

__all__ = ["SeparationParams", "VerticalSeparation"]


@dataclass(frozen=True)
class SeparationParams:
    """Limits of :class:`VerticalSeparation` (m, s, m/s)."""

    min_separation_m: float = 8.0  # what must hold: CG to CG
    # closer than this (now or within the horizon) a pair is watched; below the formation's slot
    # spacing (23 m for the 8-VTOL mission), so that a formation in place is left alone
    near_m: float = 16.0
    vertical_gap_m: float = 12.0  # the layers' spacing (min_separation + a margin for gusts)
    horizon_s: float = 10.0  # how far ahead the closest approach is predicted
    climb_m_s: float = 3.0  # FW_T_CLMB_R_SP
    sink_m_s: float = 2.0  # FW_T_SINK_R_SP
    tau_s: float = 3.0  # [s] height error → vertical speed near the layer
    floor_z_m: float = -math.inf  # no layer below this height

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v):
                raise ParameterError(f"SeparationParams.{f.name} must be a number, got {v!r}")
            if f.name != "floor_z_m" and not (math.isfinite(v) and v > 0):
                raise ParameterError(f"SeparationParams.{f.name} must be finite and > 0, got {v!r}")
        if self.floor_z_m == math.inf:
            raise ParameterError("SeparationParams.floor_z_m must be < inf")
        if not self.min_separation_m < self.vertical_gap_m <= self.near_m:
            raise ParameterError(
                f"SeparationParams: need min_separation_m ({self.min_separation_m}) < vertical_gap_m "
                f"({self.vertical_gap_m}) <= near_m ({self.near_m})")


class VerticalSeparation:
    """Stepper: :meth:`step` with the team's positions and velocities and the field's velocity
    commands; returns the commands with the vertical part of layered vehicles replaced.
    :attr:`layers` maps each layered vehicle (by number) to its layer's height."""

    def __init__(self, params: SeparationParams | None = None) -> None:
        p = SeparationParams() if params is None else params
        if not isinstance(p, SeparationParams):
            raise ParameterError(f"params must be SeparationParams, got {type(p).__name__}")
        self.params = p
        self.reset()

    def reset(self) -> None:
        self.layers: dict[int, float] = {}

    def step(self, positions: np.ndarray, velocities: np.ndarray, commands: np.ndarray,
             ids: tuple[int, ...] | None = None) -> np.ndarray:
        """``positions``, ``velocities`` (measured) and ``commands`` (the field's velocities), (n, 3);
        ``ids``: the vehicles' numbers (the rows' identities across steps; default 0..n-1). Returns
        a copy of ``commands``."""
        x, v, c = (np.asarray(a, dtype=float) for a in (positions, velocities, commands))
        for name, arr in (("positions", x), ("velocities", v), ("commands", c)):
            if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] != x.shape[0]:
                raise ShapeError(f"{name} must be (n, 3) like positions {x.shape}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ParameterError(f"{name} must be finite")
        n = x.shape[0]
        ids = tuple(range(n)) if ids is None else tuple(int(i) for i in ids)
        if len(ids) != n or len(set(ids)) != n:
            raise ShapeError(f"ids must name the {n} rows once each, got {ids}")
        p = self.params
        close = self._close_pairs(x, v)
        # a vehicle with no close pair leaves its layer; one that is gone from the rows too
        has_close = {ids[a] for pair in close for a in pair}
        self.layers = {k: z for k, z in self.layers.items() if k in has_close}
        # conflicts: close pairs too near in height, or touching a layered vehicle
        parent = list(range(n))

        def root(a: int) -> int:
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            return a

        for a, b in close:
            if (abs(x[a, 2] - x[b, 2]) < p.vertical_gap_m or ids[a] in self.layers
                    or ids[b] in self.layers):
                parent[root(a)] = root(b)
        clusters: dict[int, list[int]] = {}
        for a in range(n):
            clusters.setdefault(root(a), []).append(a)
        partners: dict[int, list[int]] = {a: [] for a in range(n)}
        for a, b in close:
            partners[a].append(b)
            partners[b].append(a)
        out = c.copy()
        for rows in clusters.values():
            if len(rows) < 2:
                continue
            self._assign(rows, partners, x, ids)
            # the cluster's vehicles reach their layers together, so that every pair's gap grows
            # from the start: one time for all, that of the slowest
            dz = {a: self.layers[ids[a]] - x[a, 2] for a in rows if ids[a] in self.layers}
            t = max([p.tau_s] + [d / p.climb_m_s if d > 0 else -d / p.sink_m_s for d in dz.values()])
            for a, d in dz.items():
                out[a, 2] = max(-p.sink_m_s, min(p.climb_m_s, d / t))
        return out

    def _close_pairs(self, x: np.ndarray, v: np.ndarray) -> list[tuple[int, int]]:
        p = self.params
        pairs = []
        for a in range(x.shape[0]):
            r = x[a + 1:] - x[a]
            dv = v[a + 1:] - v[a]
            dist = np.linalg.norm(r, axis=1)
            vv = np.einsum("ij,ij->i", dv, dv)
            t = np.where(vv > 1e-9, -np.einsum("ij,ij->i", r, dv) / np.maximum(vv, 1e-9), 0.0)
            t = np.clip(t, 0.0, p.horizon_s)
            d_cpa = np.linalg.norm(r + t[:, None] * dv, axis=1)
            for k in np.nonzero((dist < p.near_m) | (d_cpa < p.near_m))[0]:
                pairs.append((a, a + 1 + int(k)))
        return pairs

    def _assign(self, rows: list[int], partners: dict[int, list[int]], x: np.ndarray,
                ids: tuple[int, ...]) -> None:
        """Layers for the cluster's vehicles that need one: those without, and of each close pair whose
        layers are nearer than the gap, the one with the higher number. Each gets, in order of height
        (ties: number), the level nearest its height on the cluster's lattice (``vertical_gap_m``
        apart, through the cluster's first layer or else its mean height) that is at least the gap
        from every close partner's layer and not below ``floor_z_m`` (greedy colouring: a take-off
        grid takes two or three levels, not one per vehicle)."""
        p = self.params
        gap = p.vertical_gap_m
        for a in rows:
            z = self.layers.get(ids[a])
            if z is None:
                continue
            for b in partners[a]:
                zb = self.layers.get(ids[b])
                if zb is not None and ids[b] > ids[a] and abs(z - zb) < gap - 1e-9:
                    del self.layers[ids[b]]
        need = sorted((a for a in rows if ids[a] not in self.layers), key=lambda a: (x[a, 2], ids[a]))
        if not need:
            return
        held = [self.layers[ids[a]] for a in rows if ids[a] in self.layers]
        ref = held[0] if held else float(np.mean([x[a, 2] for a in rows]))
        for a in need:
            taken = [self.layers[ids[b]] for b in partners[a] if ids[b] in self.layers]
            k0 = round((x[a, 2] - ref) / gap)
            for step in range(0, 2 * len(rows) + 2):
                # nearest first: k0, then alternately above and below it
                for k in ((k0,) if step == 0 else (k0 + step, k0 - step)):
                    z = ref + k * gap
                    if z >= p.floor_z_m and all(abs(z - t) >= gap - 1e-9 for t in taken):
                        self.layers[ids[a]] = z
                        break
                else:
                    continue
                break
