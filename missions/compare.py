"""Compare flight runs (run directories of ``dngvf run``): a table of the time-averaged errors per run
(like the paper's Table I), JSON, and figures in the style of Figs. 19–21 (matplotlib, Agg):

* ``trajectories_top.png`` — top view per run: the strip, the reference, each vehicle's track and
  formation snapshots (the team joined in slot order) at a few formation instants;
* ``trajectories_3d.png`` — the same in 3-D over the surface;
* ``errors_es.png`` — mean‖e_s‖ versus formation time, one line per run;
* ``errors_ec.png`` — mean|e_c1| and mean|e_c2| versus formation time, one line per run.

A mission with obstacles has them drawn in both trajectory figures, and its table has a column of
``metrics.min_obstacle_distance_m``. Existing outputs are never overwritten: :func:`check_outputs`
refuses a JSON path or a figure that exists, before anything is written.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from guidance.obstacles import Box, Obstacle, Sphere, VerticalCylinder
from missions.config.flight import FlightMission, parse_flight

__all__ = ["PLOT_NAMES", "CompareError", "OutputExistsError", "RunRecord", "check_outputs",
           "draw_obstacles_3d", "draw_obstacles_top", "format_table", "load_run", "table_rows",
           "write_json", "write_plots"]

PLOT_NAMES = ("trajectories_top.png", "trajectories_3d.png", "errors_es.png", "errors_ec.png")


class CompareError(ValueError):
    """A directory is not a readable run (no summary, unreadable log)."""


class OutputExistsError(CompareError):
    """An output (the JSON file, a figure) exists already; it is never overwritten silently."""


def check_outputs(plots: Path | str | None = None, json_path: Path | str | None = None) -> None:
    """Refuse outputs that exist (call before writing anything)."""
    if json_path is not None and Path(json_path).exists():
        raise OutputExistsError(f"{json_path}: exists; it is never overwritten — choose another --json "
                                f"or remove it")
    if plots is not None:
        d = Path(plots)
        if d.exists() and not d.is_dir():
            raise OutputExistsError(f"{d}: exists and is not a directory; choose another --plots")
        there = [n for n in PLOT_NAMES if (d / n).exists()]
        if there:
            raise OutputExistsError(f"{d}: already holds {', '.join(there)}; figures are never "
                                    f"overwritten — choose another --plots or remove them")


@dataclass(frozen=True)
class RunRecord:
    """One run: its summary and, per vehicle, the whole track and the formation-phase errors."""

    dir: Path
    summary: dict[str, Any]
    time_s: np.ndarray  # (T,) all samples
    vehicle: np.ndarray  # (T,) int
    enu: np.ndarray  # (T, 3) east, north, up about the mission origin
    t_form: np.ndarray  # (T,) NaN before the formation phase
    es: np.ndarray  # (T,) ‖e_s‖, NaN outside guidance
    ec: np.ndarray  # (T, 2) e_c1, e_c2 (signed), NaN outside guidance

    @property
    def label(self) -> str:
        return f"{self.summary.get('field', '?').upper()} ({self.dir.name})"

    @property
    def field(self) -> str:
        return str(self.summary.get("field", "?"))

    def mission(self) -> FlightMission | None:
        cfg = self.summary.get("mission_config")
        if not isinstance(cfg, dict):
            return None
        try:
            return parse_flight(cfg, self.dir / "summary.json")
        except ValueError:
            return None

    def mean_errors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Formation time (K,), mean‖e_s‖ (K,), mean|e_ck| (K, 2) over the vehicles at each tick."""
        sel = np.isfinite(self.t_form) & np.isfinite(self.es)
        t = self.t_form[sel]
        if t.size == 0:
            return np.zeros(0), np.zeros(0), np.zeros((0, 2))
        keys, inv = np.unique(np.round(t, 6), return_inverse=True)
        cnt = np.bincount(inv)
        es = np.bincount(inv, weights=self.es[sel]) / cnt
        ec = np.stack([np.bincount(inv, weights=np.abs(self.ec[sel, k])) / cnt for k in range(2)], axis=1)
        return keys, es, ec


def _num(s: str) -> float:
    return float(s) if s else math.nan


def load_run(path: Path | str) -> RunRecord:
    d = Path(path)
    try:
        summary = json.loads((d / "summary.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CompareError(f"{d}: no summary.json (not a run directory of `dngvf run`)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise CompareError(f"{d}/summary.json: unreadable: {exc}") from exc
    if not isinstance(summary, dict) or "metrics" not in summary:
        raise CompareError(f"{d}/summary.json: not a run summary (no metrics)")
    cols: dict[str, list[float]] = {k: [] for k in ("time_s", "vehicle", "east_m", "north_m", "down_m",
                                                   "t_formation_s", "es_m", "ec1", "ec2")}
    try:
        with (d / "log.csv").open(newline="", encoding="utf-8") as fh:
            for row in csv.DictReader(fh):
                for k, vals in cols.items():
                    vals.append(_num(row.get(k) or ""))
    except FileNotFoundError:
        raise CompareError(f"{d}: no log.csv") from None
    except (OSError, ValueError, csv.Error) as exc:
        raise CompareError(f"{d}/log.csv: unreadable: {exc}") from exc
    a = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    enu = np.stack([a["east_m"], a["north_m"], -a["down_m"]], axis=1).reshape(-1, 3)
    ec = np.stack([a["ec1"], a["ec2"]], axis=1).reshape(-1, 2)
    return RunRecord(d, summary, a["time_s"], a["vehicle"].astype(int), enu, a["t_formation_s"],
                     a["es_m"], ec)


# -- table ---------------------------------------------------------------------------------------

_TABLE_KEYS = ("avg_es", "avg_ec1", "avg_ec2", "max_bank_deg", "min_airspeed_m_s", "min_distance_m",
               "min_obstacle_distance_m")


def table_rows(runs: Sequence[RunRecord]) -> list[dict[str, Any]]:
    out = []
    for r in runs:
        s, m = r.summary, r.summary.get("metrics") or {}
        out.append({"run": str(r.dir), "field": r.field, "vehicles": s.get("vehicles"),
                    "complete": bool(s.get("complete")), "status": s.get("status"),
                    "window_s": m.get("window_s"), **{k: m.get(k) for k in _TABLE_KEYS},
                    "sim_time_s": s.get("sim_time_s"), "wall_time_s": s.get("wall_time_s"),
                    "real_time_factor": s.get("real_time_factor")})
    return out


def _cell(x: object, fmt: str) -> str:
    return "—" if x is None else format(x, fmt)


def format_table(runs: Sequence[RunRecord]) -> str:
    rows = table_rows(runs)
    obst = any(r["min_obstacle_distance_m"] is not None for r in rows)  # a mission with obstacles
    head = (f"{'run':<28} {'field':<6} {'n':>2} {'window [s]':>12} {'avg‖e_s‖ m':>11} {'avg|e_c1|':>10} "
            f"{'avg|e_c2|':>10} {'bank°':>6} {'min TAS':>7} {'min d m':>7} "
            + (f"{'obst m':>7} " if obst else "")
            + f"{'sim s':>6} {'wall s':>6} {'RTF':>5}  status")
    lines = [head, "-" * len(head)]
    for r in rows:
        w = r["window_s"]
        win = f"{w[0]:.0f}–{w[1]:.0f}" if w else "—"
        name = Path(r["run"]).name[-28:]
        lines.append(
            f"{name:<28} {r['field'].upper():<6} {r['vehicles'] or 0:>2} {win:>12} "
            f"{_cell(r['avg_es'], '.3f'):>11} {_cell(r['avg_ec1'], '.4f'):>10} "
            f"{_cell(r['avg_ec2'], '.4f'):>10} {_cell(r['max_bank_deg'], '.1f'):>6} "
            f"{_cell(r['min_airspeed_m_s'], '.1f'):>7} {_cell(r['min_distance_m'], '.1f'):>7} "
            + (f"{_cell(r['min_obstacle_distance_m'], '.2f'):>7} " if obst else "")
            + f"{_cell(r['sim_time_s'], '.0f'):>6} {_cell(r['wall_time_s'], '.1f'):>6} "
            f"{_cell(r['real_time_factor'], '.1f'):>5}  {r['status']}")
    lines.append("window: seconds of formation flight (from its start); avg = time average of the team "
                 "mean; e_c in units of τ"
                 + ("; obst: least signed distance of any vehicle to any obstacle" if obst else ""))
    return "\n".join(lines)


def write_json(path: Path | str, runs: Sequence[RunRecord]) -> Path:
    p = Path(path)
    check_outputs(json_path=p)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps({"runs": table_rows(runs)}, indent=2) + "\n", encoding="utf-8")
    return p


# -- plots ---------------------------------------------------------------------------------------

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


_OBSTACLE_COLORS = {Box: "tab:brown", VerticalCylinder: "tab:red", Sphere: "tab:purple"}


def _obstacle_color(o: Obstacle) -> str:
    return _OBSTACLE_COLORS.get(type(o), "0.3")


def draw_obstacles_top(ax: Any, obstacles: Sequence[Obstacle]) -> list[Any]:
    """Footprints seen from above (box: its rectangle, cylinder: its disc, sphere: its largest
    circle, dashed), each named; returns the patches, one per obstacle, in order."""
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Patch, Rectangle

    patches: list[Patch] = []
    for o in obstacles:
        c = _obstacle_color(o)
        patch: Patch
        if isinstance(o, Box):
            patch = Rectangle(o.lo[:2], o.hi[0] - o.lo[0], o.hi[1] - o.lo[1], color=c, alpha=0.7)
        elif isinstance(o, VerticalCylinder):
            patch = CirclePatch(o.center_xy, o.radius, color=c, alpha=0.8)
        elif isinstance(o, Sphere):
            patch = CirclePatch(o.center[:2], o.radius, facecolor="none", edgecolor=c, ls="--", lw=1.2)
        else:  # any other Obstacle: its bounding box
            lo, hi = o.bounds
            patch = Rectangle((float(lo[0]), float(lo[1])), hi[0] - lo[0], hi[1] - lo[1], facecolor="none",
                              edgecolor=c)
        ax.add_patch(patch)
        lo, hi = o.bounds
        ax.annotate(o.name, (0.5 * (lo[0] + hi[0]), hi[1]), fontsize=7, ha="center", va="bottom",
                    xytext=(0, 2), textcoords="offset points")
        patches.append(patch)
    return patches


def draw_obstacles_3d(ax: Any, obstacles: Sequence[Obstacle]) -> list[Any]:
    """The obstacles as translucent solids on a 3-D axes; returns one artist per obstacle."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    artists = []
    for o in obstacles:
        c = _obstacle_color(o)
        if isinstance(o, Sphere):
            u, w = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
            art = ax.plot_surface(o.center[0] + o.radius * np.cos(u) * np.sin(w),
                                  o.center[1] + o.radius * np.sin(u) * np.sin(w),
                                  o.center[2] + o.radius * np.cos(w), color=c, alpha=0.4, lw=0)
        elif isinstance(o, VerticalCylinder):
            t, z = np.meshgrid(np.linspace(0, 2 * np.pi, 24), [o.z_min, o.z_max])
            art = ax.plot_surface(o.center_xy[0] + o.radius * np.cos(t),
                                  o.center_xy[1] + o.radius * np.sin(t), z, color=c, alpha=0.5, lw=0)
        else:  # a box (any other obstacle: its bounding box)
            (x0, y0, z0), (x1, y1, z1) = o.bounds
            v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                          [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
            faces = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
            art = Poly3DCollection([v[f] for f in faces], color=c, alpha=0.35)
            ax.add_collection3d(art)
        artists.append(art)
    return artists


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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    check_outputs(plots=out)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    mission = next((m for r in runs if (m := r.mission()) is not None), None)
    strip = _strip(mission) if mission is not None else None
    obstacles = mission.obstacles if mission is not None else ()

    # top view, one panel per run
    ncol = len(runs)
    fig, axes = plt.subplots(1, ncol, figsize=(6 * ncol, 6), squeeze=False)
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
    plt.close(fig)

    # 3-D
    fig = plt.figure(figsize=(6 * ncol, 5.5))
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
    plt.close(fig)

    def window_span(ax: Any, run: RunRecord) -> None:
        w = (run.summary.get("metrics") or {}).get("window_s")
        if w:
            ax.axvspan(w[0], w[1], color="0.93", zorder=-1)

    # mean ‖e_s‖ (Fig. 20)
    fig, ax = plt.subplots(figsize=(8, 3.4))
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
    plt.close(fig)

    # mean |e_c1|, |e_c2| (Fig. 21)
    fig, axes2 = plt.subplots(2, 1, figsize=(8, 5.6), sharex=True)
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
    plt.close(fig)
    return paths
