"""Figures comparing flight runs (:class:`~missions.compare.RunRecord`), in the style of Figs. 19–21
(matplotlib ``Figure`` objects, no pyplot: no backend state):

* ``trajectories_top.png`` — top view per run: the strip, the reference, each vehicle's track and
  formation snapshots (the team joined in slot order) at a few formation instants;
* ``trajectories_3d.png`` — the same in 3-D over the surface;
* ``errors_es.png`` — mean‖e_s‖ versus formation time, one line per run;
* ``errors_ec.png`` — mean|e_c1| and mean|e_c2| versus formation time, one line per run;
* ``formation_tau_3d.png`` — for a glyph formation (``formation.kind = "glyph"``, the TAES mission):
  the formation in its own (τ1, τ2) frame and in 3-D at three instants, per run, so that the letters
  are seen (:mod:`missions.plots.formation`).

A mission with obstacles has them drawn in both trajectory figures. Existing figures are never
overwritten (:func:`~missions.compare.check_outputs`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from missions.compare import RunRecord, check_outputs
from missions.config.flight import FlightMission, SpreadKind
from missions.plots import subplots
from missions.plots.formation import FORMATION_PLOT, check_formation_output, formation_figure
from missions.plots.obstacles import draw_obstacles_3d, draw_obstacles_top

__all__ = ["write_plots"]

_FIELD_COLORS = {"gvf": "tab:red", "dgvf": "tab:orange", "ngvf": "tab:blue", "dngvf": "tab:green"}


def _color(run: RunRecord, k: int) -> str:
    return _FIELD_COLORS.get(run.field, f"C{k}")


def _strip(mission: FlightMission, n_r: int = 600) -> tuple[np.ndarray, np.ndarray, np.ndarray, object]:
    """Reference line and the strip's two edges (τf at a quarter and three quarters of its period)."""
    s = mission.flown_surface()  # the planned strip for a mission with obstacles
    lo, hi = s.domain_r
    tr = np.linspace(lo, hi, n_r)
    f_lo, f_hi = s.domain_f
    q = 0.25 * (f_hi - f_lo)
    ref = np.asarray(s.reference(tr))
    e1 = s.f(np.stack([tr, np.full_like(tr, f_lo + q)], axis=1))
    e2 = s.f(np.stack([tr, np.full_like(tr, f_lo + 3 * q)], axis=1))
    return ref, e1, e2, s


def _snapshot_instants(run: RunRecord, count: int = 4) -> list[float]:
    t = run.t_form[np.isfinite(run.t_form)]
    if t.size == 0:
        return []
    return [float(x) for x in np.linspace(0.15, 0.9, count) * float(t.max())]


def _snapshot(run: RunRecord, t_form: float) -> np.ndarray:
    """Positions (n, 3) of the vehicles at the tick nearest ``t_form``."""
    sel = np.isfinite(run.t_form)
    t = run.t_form[sel]
    k = float(t[np.argmin(np.abs(t - t_form))])
    rows = sel & (np.abs(run.t_form - k) < 1e-6)
    order = np.argsort(run.vehicle[rows])
    return run.enu[rows][order]


def write_plots(out_dir: Path | str, runs: Sequence[RunRecord]) -> list[Path]:
    out = Path(out_dir)
    check_outputs(plots=out)
    check_formation_output(out)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    mission = next((m for r in runs if (m := r.mission()) is not None), None)
    strip = _strip(mission) if mission is not None else None
    obstacles = mission.obstacles if mission is not None else ()

    # top view, one panel per run
    ncol = len(runs)
    fig, axes = subplots(1, ncol, figsize=(6 * ncol, 6), squeeze=False)
    for k, (ax, run) in enumerate(zip(axes[0], runs, strict=True)):
        if strip is not None:
            ref, e1, e2, _ = strip
            ax.fill(np.r_[e1[:, 0], e2[::-1, 0]], np.r_[e1[:, 1], e2[::-1, 1]], color="0.9", zorder=0)
            ax.plot(ref[:, 0], ref[:, 1], color="0.5", lw=0.8, ls="--", label="reference")
        draw_obstacles_top(ax, obstacles)
        for i in np.unique(run.vehicle):
            m = run.vehicle == i
            ax.plot(run.enu[m, 0], run.enu[m, 1], lw=0.6, color=f"C{i % 10}")
        for t in _snapshot_instants(run):
            p = _snapshot(run, t)
            ax.plot(np.r_[p[:, 0], p[:1, 0]], np.r_[p[:, 1], p[:1, 1]], "k-", lw=0.8)
            ax.scatter(p[:, 0], p[:, 1], s=12, color=_color(run, k), zorder=5, edgecolor="k", lw=0.4)
            ax.annotate(f"{t:.0f} s", p[0, :2], fontsize=7, xytext=(4, 4), textcoords="offset points")
        ax.set_title(run.label)
        ax.set_xlabel("east [m]")
        ax.set_ylabel("north [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    paths.append(out / "trajectories_top.png")
    fig.savefig(paths[-1], dpi=110)

    # 3-D
    fig = Figure(figsize=(6 * ncol, 5.5))
    for k, run in enumerate(runs):
        ax = fig.add_subplot(1, ncol, k + 1, projection="3d")
        if strip is not None:
            _, e1, e2, _ = strip
            xs = np.stack([e1[::6], e2[::6]])
            ax.plot_surface(xs[..., 0], xs[..., 1], xs[..., 2], color="0.8", alpha=0.35, lw=0)
        draw_obstacles_3d(ax, obstacles)
        for i in np.unique(run.vehicle):
            m = run.vehicle == i
            ax.plot(run.enu[m, 0], run.enu[m, 1], run.enu[m, 2], lw=0.6, color=f"C{i % 10}")
        for t in _snapshot_instants(run):
            p = _snapshot(run, t)
            ring = np.vstack([p, p[:1]])
            ax.plot(ring[:, 0], ring[:, 1], ring[:, 2], "k-", lw=0.8)
            ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=10, color=_color(run, k), edgecolor="k", lw=0.3)
        ax.set_title(run.label)
        ax.set_xlabel("east [m]")
        ax.set_ylabel("north [m]")
        ax.set_zlabel("up [m]")
    fig.tight_layout()
    paths.append(out / "trajectories_3d.png")
    fig.savefig(paths[-1], dpi=110)

    def window_span(ax: Any, run: RunRecord) -> None:
        w = (run.summary.get("metrics") or {}).get("window_s")
        if w:
            ax.axvspan(w[0], w[1], color="0.93", zorder=-1)

    # mean ‖e_s‖ (Fig. 20)
    fig, ax = subplots(figsize=(8, 3.4))
    for k, run in enumerate(runs):
        t_form, es, _ = run.mean_errors()
        ax.plot(t_form, es, lw=1, color=_color(run, k), label=run.label)
    if runs:
        window_span(ax, runs[0])
    ax.set_yscale("log")
    ax.set_xlabel("formation time [s]")
    ax.set_ylabel("mean‖e_s‖ [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "errors_es.png")
    fig.savefig(paths[-1], dpi=110)

    # mean |e_c1|, |e_c2| (Fig. 21)
    fig, axes2 = subplots(2, 1, figsize=(8, 5.6), sharex=True)
    for k, run in enumerate(runs):
        t_form, _, ec = run.mean_errors()
        for j in range(2):
            axes2[j].plot(t_form, np.maximum(ec[:, j], 1e-12), lw=1, color=_color(run, k), label=run.label)
    for j, ax in enumerate(axes2):
        if runs:
            window_span(ax, runs[0])
        ax.set_yscale("log")
        ax.set_ylabel(f"mean|e_c{j + 1}|")
        ax.grid(True, alpha=0.3)
    axes2[0].legend(fontsize=8)
    axes2[1].set_xlabel("formation time [s]")
    fig.tight_layout()
    paths.append(out / "errors_ec.png")
    fig.savefig(paths[-1], dpi=110)

    # a glyph's letters: the formation in (τ1, τ2) and 3-D at three instants
    if mission is not None and mission.spread is SpreadKind.GLYPH:
        fig = formation_figure(runs)
        paths.append(out / FORMATION_PLOT)
        fig.savefig(paths[-1], dpi=110)
    return paths
