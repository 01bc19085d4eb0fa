"""Vertical separation: keep fixed-wing aircraft apart by height when they close in, under any field.

A fixed-wing cannot stop or turn on the spot, but it can change height within seconds; so, as
TCAS does, conflicts are resolved vertically. Every step:

* a pair (i, j) is **close** when its distance is below ``near_m`` now or, at the current relative
  velocity, its closest approach within ``horizon_s`` comes nearer than ``near_m``;
* a close pair is **in conflict** when its vertical gap is below ``vertical_gap_m`` — or when one of
  the two already holds a layer (below);
* vehicles linked by conflicts form a cluster; the cluster's vehicles without a layer get one, in
  order of their current height (ties: by number): the level nearest the height the field puts the
  vehicle at (``home_z``) on a lattice ``vertical_gap_m`` apart, the first one free of its close
  partners' layers and on the side of each of them the vehicle is now (so that no two climb or
  sink through each other's height; when no level is, the nearest free one), searched upwards
  first, never below ``floor_z_m``. The lattice runs through the cluster's first layer, or else
  through the mean of its home heights: it is fixed to the surface, not to where the vehicles are,
  so a pair caught again while on its way back from its layers is layered about the surface again,
  not stacked above its raised heights (the ratchet that lifted a formation in turbulence by 60 m,
  ``docs/missions.md``). Without ``home_z`` the current heights stand in for it;
* with ``home_z``, a cluster's layers move with the surface: each step by the mean change of its
  vehicles' home heights, all by the same amount so that their gaps stay whole (a layer is a height
  above or below the surface the cluster flies along, which climbs and descends; a fixed height
  would take a layered vehicle off a sloping strip by tens of metres within a few seconds); with
  ``dt`` that climb (at most 80 % of the limits) is fed forward and the layers are reached on top
  of it;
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
        self._home: dict[int, float] = {}  # each vehicle's home height at the last step with home_z

    def step(self, positions: np.ndarray, velocities: np.ndarray, commands: np.ndarray,
             ids: tuple[int, ...] | None = None, home_z: np.ndarray | None = None,
             dt: float | None = None) -> np.ndarray:
        """``positions``, ``velocities`` (measured) and ``commands`` (the field's velocities), (n, 3);
        ``ids``: the vehicles' numbers (the rows' identities across steps; default 0..n-1);
        ``home_z`` (n,): the height the field puts each vehicle at (its surface point's; default the
        current heights); ``dt``: the time since the last step (s), with ``home_z``: the layers'
        climb with the surface is then fed forward. Returns a copy of ``commands``."""
        x, v, c = (np.asarray(a, dtype=float) for a in (positions, velocities, commands))
        for name, arr in (("positions", x), ("velocities", v), ("commands", c)):
            if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] != x.shape[0]:
                raise ShapeError(f"{name} must be (n, 3) like positions {x.shape}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ParameterError(f"{name} must be finite")
        n = x.shape[0]
        if home_z is None:
            home = x[:, 2].copy()
        else:
            home = np.asarray(home_z, dtype=float)
            if home.shape != (n,):
                raise ShapeError(f"home_z must be ({n},) like the positions' rows, got {home.shape}")
            if not np.all(np.isfinite(home)):
                raise ParameterError("home_z must be finite")
        if dt is not None and (isinstance(dt, bool) or not isinstance(dt, int | float)
                               or not (math.isfinite(dt) and dt > 0)):
            raise ParameterError(f"dt must be a finite number > 0 (s), got {dt!r}")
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
            rate = 0.0  # how fast the cluster's layers climb with the surface (m/s)
            if home_z is not None:
                moved = [home[a] - self._home[ids[a]] for a in rows if ids[a] in self._home]
                if moved:
                    shift = float(np.mean(moved))
                    for a in rows:
                        if ids[a] in self.layers:
                            self.layers[ids[a]] += shift
                    if dt is not None:
                        rate = min(0.8 * p.climb_m_s, max(-0.8 * p.sink_m_s, shift / dt))
            self._assign(rows, partners, x, home, ids)
            dz = {a: self.layers[ids[a]] - x[a, 2] for a in rows if ids[a] in self.layers}
            for a, w in self._climbs(dz, rate).items():
                out[a, 2] = w
        if home_z is not None:
            self._home = {ids[a]: float(home[a]) for a in range(n)}
        return out

    def _climbs(self, dz: dict[int, float], rate: float) -> dict[int, float]:
        """Vertical speeds (m/s) for a cluster's layered rows, each ``dz`` (m) below its layer
        (negative: above), the layers climbing at ``rate`` (m/s). The gaps come first: each row's
        part of ``dz`` about the cluster's mean, reached by all together (one time, the slowest's,
        at least ``tau_s``, within what the limits leave beside ``rate``), so that every pair's
        gap opens from the start even when the whole cluster is far from its layers (a team
        joining a climbing surface from below); the mean part then with what the limits leave,
        the same for all."""
        p = self.params
        if not dz:
            return {}
        up, down = p.climb_m_s - rate, p.sink_m_s + rate
        mean = float(np.mean(list(dz.values())))
        rel = {a: d - mean for a, d in dz.items()}
        t = max([p.tau_s] + [r / up if r > 0 else -r / down for r in rel.values()])
        v_rel = {a: r / t for a, r in rel.items()}
        if mean >= 0:
            common = min([mean / p.tau_s] + [up - w for w in v_rel.values()])
        else:
            common = max([mean / p.tau_s] + [-(down + w) for w in v_rel.values()])
        return {a: max(-p.sink_m_s, min(p.climb_m_s, rate + w + common)) for a, w in v_rel.items()}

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

    def _assign(self, rows: list[int], partners: dict[int, list[int]], x: np.ndarray, home: np.ndarray,
                ids: tuple[int, ...]) -> None:
        """Layers for the cluster's vehicles that need one: those without, and of each close pair whose
        layers are nearer than the gap, the one with the higher number. Each gets, in order of current
        height (ties: number), the level nearest its home height on the cluster's lattice
        (``vertical_gap_m`` apart, through the cluster's first layer or else its mean home height)
        that is at least the gap from every close partner's layer and not below ``floor_z_m``,
        searched upwards first (greedy colouring: a take-off grid takes two or three levels, not one
        per vehicle)."""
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
        ref = held[0] if held else float(np.mean([home[a] for a in rows]))
        for a in need:
            # each layered partner's layer, and whether this vehicle is above that partner now
            taken = [(self.layers[ids[b]], x[a, 2] - x[b, 2]) for b in partners[a] if ids[b] in self.layers]
            k0 = round((home[a] - ref) / gap)
            reach = 2 * len(rows) + 2 + max([abs(round((t - ref) / gap) - k0) for t, _ in taken] + [0])
            for keep_order in (True, False):  # no crossing a partner's height if it can be helped
                z = self._level(ref, k0, reach, taken, keep_order)
                if z is not None:
                    self.layers[ids[a]] = z
                    break

    def _level(self, ref: float, k0: int, reach: int, taken: list[tuple[float, float]],
               keep_order: bool) -> float | None:
        """The lattice level nearest ``ref + k0 gap`` (then alternately above and below it) at
        least the gap from each ``(layer, height above that partner)`` of ``taken`` and, with
        ``keep_order``, on the side of each partner's layer this vehicle is of the partner now (a
        vehicle above a partner is layered above it: their paths to the layers do not cross);
        None when there is none within ``reach`` levels or above the floor."""
        gap = self.params.vertical_gap_m
        for step in range(0, reach + 1):
            for k in ((k0,) if step == 0 else (k0 + step, k0 - step)):
                z = ref + k * gap
                if z < self.params.floor_z_m:
                    continue
                if all(abs(z - t) >= gap - 1e-9 and (not keep_order or above == 0 or (z > t) == (above > 0))
                       for t, above in taken):
                    return z
        return None
