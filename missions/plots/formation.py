"""The formation itself, from a flight's ``log.csv``: ``formation_tau_3d.png``.

For each run (a row of panels) at three instants of the formation flight — the metrics window's start,
middle and end (thirds of the flight without a window) — two panels:

* **(τ1, τ2)**: each vehicle's virtual coordinates about the team's mean, ``−(τ1 − mean)`` to the
  right and ``τ2 − mean`` up (the glyph's convention, ``missions.config.kinematic.glyph_offsets``:
  the first column is the leftmost, the first row the top), with the desired slots (the formation's
  offsets about their mean) as rings: where a dot sits in its ring the coordination error is zero;
* **3-D**: the positions (ENU about the team's centroid, equal scales) seen from above and behind,
  turned so that the team's direction of flight points to the right; for a glyph flown on the top of
  its surface the letters then read as in the picture.

Points are coloured by vehicle number, so the ring neighbours (consecutive numbers) are seen.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from missions.compare import CompareError, OutputExistsError, RunRecord

__all__ = ["FORMATION_PLOT", "FormationTrack", "check_formation_output", "formation_figure",
           "load_formation", "snapshot_instants"]

#: the figure's file name in a ``--plots`` directory
FORMATION_PLOT = "formation_tau_3d.png"

_COLUMNS = ("vehicle", "t_formation_s", "tau1", "tau2", "x_m", "y_m", "z_m", "vn_m_s", "ve_m_s")


@dataclass(frozen=True)
class FormationTrack:
    """The guidance ticks of one run: per row a vehicle at a formation instant."""

    t_form: np.ndarray  # (T,)
    vehicle: np.ndarray  # (T,) int
    tau: np.ndarray  # (T, 2)
    xyz: np.ndarray  # (T, 3) field frame (ENU about the mission origin)
    vel_en: np.ndarray  # (T, 2) east, north ground velocity

    def at(self, t: float) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The tick nearest ``t``: (its time, vehicles, τ (n, 2), xyz (n, 3), east-north velocity (n, 2)),
        rows in vehicle order."""
        keys = np.unique(self.t_form)
        k = float(keys[np.argmin(np.abs(keys - t))])
        rows = np.nonzero(np.abs(self.t_form - k) < 1e-6)[0]
        rows = rows[np.argsort(self.vehicle[rows])]
        return k, self.vehicle[rows], self.tau[rows], self.xyz[rows], self.vel_en[rows]


def load_formation(run_dir: Path | str) -> FormationTrack:
    """The guidance rows (τ and ξ filled) of ``run_dir/log.csv``."""
    d = Path(run_dir)
    cols: dict[str, list[float]] = {k: [] for k in _COLUMNS}
    try:
        with (d / "log.csv").open(newline="", encoding="utf-8") as fh:
            for row in csv.DictReader(fh):
                if not row.get("tau1") or not row.get("t_formation_s"):
                    continue
                for k, vals in cols.items():
                    vals.append(float(row[k]) if row.get(k) else math.nan)
    except FileNotFoundError:
        raise CompareError(f"{d}: no log.csv") from None
    except (OSError, ValueError, KeyError, csv.Error) as exc:
        raise CompareError(f"{d}/log.csv: unreadable for the formation figure: {exc}") from exc
    a = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    return FormationTrack(a["t_formation_s"], a["vehicle"].astype(int),
                          np.stack([a["tau1"], a["tau2"]], axis=1).reshape(-1, 2),
                          np.stack([a["x_m"], a["y_m"], a["z_m"]], axis=1).reshape(-1, 3),
                          np.stack([a["ve_m_s"], a["vn_m_s"]], axis=1).reshape(-1, 2))


def snapshot_instants(run: RunRecord, track: FormationTrack) -> list[float]:
    """Three formation instants: the metrics window's start, middle and end, else thirds of the flight."""
    w = (run.summary.get("metrics") or {}).get("window_s")
    if track.t_form.size == 0:
        return []
    end = float(np.max(track.t_form))
    if w and w[1] > w[0]:
        a, b = float(w[0]), min(float(w[1]), end)
        return [a, 0.5 * (a + b), b]
    return [end / 3.0, 2.0 * end / 3.0, end]


def _slots(run: RunRecord, vehicles: np.ndarray) -> np.ndarray | None:
    """The desired offsets (n, 2) of ``vehicles`` about their mean, from the run's mission."""
    mission = run.mission()
    if mission is None:
        return None
    try:
        deltas = np.asarray(mission.build_formation().deltas)  # Δ_k[i, j] = d_k[i] − d_k[j]
    except (ValueError, TypeError):
        return None
    if deltas.shape[0] != 2 or np.max(vehicles, initial=-1) >= deltas.shape[1]:
        return None
    sub = deltas[:, vehicles][:, :, vehicles]
    return np.mean(sub, axis=2).T  # d_i − mean_j d_j over the vehicles shown


def check_formation_output(out_dir: Path | str) -> None:
    """Refuse to overwrite an existing figure (call before writing anything)."""
    p = Path(out_dir) / FORMATION_PLOT
    if p.exists():
        raise OutputExistsError(f"{Path(out_dir)}: already holds {FORMATION_PLOT}; figures are never "
                                f"overwritten — choose another --plots or remove it")


def formation_figure(runs: Sequence[RunRecord]) -> Figure:
    """Two rows per run — the (τ1, τ2) panels above, the 3-D ones below —, one column per instant."""
    tracks = [load_formation(r.dir) for r in runs]
    nrow = 2 * max(1, len(runs))
    fig = Figure(figsize=(16.0, 3.6 * nrow))
    for k, (run, track) in enumerate(zip(runs, tracks, strict=True)):
        instants = snapshot_instants(run, track)
        for j, t in enumerate(instants):
            tk, veh, tau, xyz, vel = track.at(t)
            cmap_c = veh / max(1, int(np.max(veh, initial=0)))
            # (τ1, τ2) about the mean: -τ1 to the right, τ2 up
            ax = fig.add_subplot(nrow, 3, 6 * k + j + 1)
            rel = tau - np.mean(tau, axis=0)
            slots = _slots(run, veh)
            if slots is not None:
                ax.scatter(-slots[:, 0], slots[:, 1], s=60, facecolors="none", edgecolors="0.6", lw=0.8,
                           label="slots (Δ)")
            ax.scatter(-rel[:, 0], rel[:, 1], s=14, c=cmap_c, cmap="viridis", edgecolor="k", lw=0.3, zorder=3)
            ax.set_aspect("equal", adjustable="box")
            ax.set_xlabel("−(τ1 − mean τ1)")
            ax.set_ylabel("τ2 − mean τ2")
            ax.set_title(f"{run.field.upper()} (τ1, τ2) at {tk:.0f} s", fontsize=9)
            ax.grid(True, alpha=0.3)
            if slots is not None and j == 0:
                ax.legend(fontsize=7, loc="lower left")
            # 3-D about the centroid, the direction of flight to the right
            ax3 = fig.add_subplot(nrow, 3, 6 * k + j + 4, projection="3d")
            p = xyz - np.mean(xyz, axis=0)
            ax3.scatter(p[:, 0], p[:, 1], p[:, 2], s=10, c=cmap_c, cmap="viridis", edgecolor="k", lw=0.3,
                        depthshade=False)
            u = np.mean(vel, axis=0)
            azim = math.degrees(math.atan2(-u[0], u[1])) if np.linalg.norm(u) > 1e-6 else -90.0
            ax3.view_init(elev=65.0, azim=azim)
            span = np.ptp(p, axis=0)
            zspan = max(float(span[2]), 0.05 * float(np.max(span)))  # a flat glyph keeps some depth
            ax3.set_box_aspect((max(float(span[0]), 1e-3), max(float(span[1]), 1e-3), max(zspan, 1e-3)))
            ax3.set_xlabel("east [m]", fontsize=7)
            ax3.set_ylabel("north [m]", fontsize=7)
            ax3.set_zlabel("up [m]", fontsize=7)
            ax3.tick_params(labelsize=6)
            ax3.set_title(f"{run.field.upper()} 3-D at {tk:.0f} s (flight → right)", fontsize=9)
    fig.tight_layout()
    return fig
