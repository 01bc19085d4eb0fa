"""PNG figures of a planned surface: top view, 3-D, profiles and clearance (matplotlib ``Figure``
objects, no pyplot: no backend state)."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from guidance.obstacles import Obstacle
from guidance.planning import PlanResult, surface_clearance
from guidance.ptframe import PTFrameSurface
from missions.config.plan import PlanConfig
from missions.plots import subplots
from missions.plots.obstacles import draw_obstacles_3d, draw_obstacles_top


def _grid(res: PlanResult, n_r: int, n_f: int) -> tuple[np.ndarray, np.ndarray]:
    a, b = res.surface.domain_r
    fa, fb = res.surface.domain_f
    return np.linspace(a, b, n_r), np.linspace(fa, fb, n_f, endpoint=not res.surface.closed_f)


def _points(surface: PTFrameSurface, tr: np.ndarray, tf: np.ndarray) -> np.ndarray:
    g = np.stack(np.meshgrid(tr, tf, indexing="ij"), axis=-1).reshape(-1, 2)
    return surface.f(g).reshape(tr.size, tf.size, 3)


def _edges(surface: PTFrameSurface, tr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The strip's lateral edges (``F_f`` along ``±N1`` before β: ``τ_f = ±π/2`` on the circle)."""
    lo, hi = _points(surface, tr, np.array([np.pi / 2, 3 * np.pi / 2])).transpose(1, 0, 2)
    return lo, hi


def _regions(res: PlanResult, obstacles: tuple[Obstacle, ...], base: PTFrameSurface,
             limit: int = 3) -> list[tuple[str, np.ndarray]]:
    """Obstacles the unplanned strip came near (zoom windows), worst first."""
    tr, tf = _grid(res, 1200, 48)
    out = []
    for o in obstacles:
        d = surface_clearance(base, [o], tr, tf).min()
        if d < res.d_safe + 10.0:
            lo, hi = o.bounds
            out.append((float(d), o.name, 0.5 * (lo + hi)))
    out.sort(key=lambda x: x[0])
    merged: list[tuple[str, np.ndarray]] = []
    for _, n, c in out:  # one window for obstacles close together (both sides of a gate)
        for j, (m, cm) in enumerate(merged):
            if np.linalg.norm(cm[:2] - c[:2]) < 120.0:
                merged[j] = (f"{m} + {n}", 0.5 * (cm + c))
                break
        else:
            merged.append((n, c))
    return merged[:limit]


def top_view(path: Path, cfg: PlanConfig, res: PlanResult, base: PTFrameSurface) -> Path:
    regions = _regions(res, cfg.obstacles, base)
    n = 1 + len(regions)
    fig, axes = subplots(1, n, figsize=(6.5 + 4.0 * len(regions), 6.0),
                             gridspec_kw={"width_ratios": [1.6] + [1.0] * len(regions)})
    axes = np.atleast_1d(axes)
    tr = np.linspace(*res.surface.domain_r, 3000)
    ref = cfg.build_reference()(tr)
    e0 = _edges(base, tr)
    e1 = _edges(res.surface, tr)
    for i, ax in enumerate(axes):
        ax.fill(np.r_[e1[0][:, 0], e1[1][::-1, 0]], np.r_[e1[0][:, 1], e1[1][::-1, 1]],
                color="tab:blue", alpha=0.25, lw=0, label="planned strip")
        for e in e0:
            ax.plot(e[:, 0], e[:, 1], color="0.5", lw=0.8, ls="--")
        for e in e1:
            ax.plot(e[:, 0], e[:, 1], color="tab:blue", lw=0.8)
        ax.plot(ref[:, 0], ref[:, 1], color="k", lw=0.8, label="reference F_r")
        draw_obstacles_top(ax, cfg.obstacles, labels=i == 0)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("x [m]")
        if i == 0:
            ax.set_ylabel("y [m]")
            ax.plot([], [], color="0.5", ls="--", lw=0.8, label="k = 1, β = 0 edges")
            ax.legend(loc="lower right", fontsize=7)
            verdict = "clear" if res.clear else res.status
            ax.set_title(f"{cfg.name}: top view ({verdict}, min clearance "
                         f"{res.initial_min_clearance_m:.1f} → {res.min_clearance_m:.1f} m)", fontsize=9)
        else:
            name, c = regions[i - 1]
            ax.set_xlim(c[0] - 90, c[0] + 90)
            ax.set_ylim(c[1] - 90, c[1] + 90)
            ax.set_title(f"near {name}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def view_3d(path: Path, cfg: PlanConfig, res: PlanResult, base: PTFrameSurface) -> Path:
    regions = _regions(res, cfg.obstacles, base)
    n = 1 + len(regions)
    fig = Figure(figsize=(6.0 * n, 5.5))
    tr_all, tf = _grid(res, 700, 49)
    for i in range(n):
        ax = fig.add_subplot(1, n, i + 1, projection="3d")
        if i == 0:
            tr, box, title = tr_all, None, f"{cfg.name}: planned surface"
        else:
            name, c = regions[i - 1]
            ref = cfg.build_reference()(np.linspace(*res.surface.domain_r, 4000))
            near = np.linspace(*res.surface.domain_r, 4000)[np.linalg.norm(ref[:, :2] - c[:2], axis=1) < 110]
            if near.size < 2:
                continue
            tr = np.linspace(near.min(), near.max(), 160)
            box = (np.array([c[0] - 110, c[1] - 110, -np.inf]), np.array([c[0] + 110, c[1] + 110, np.inf]))
            title = f"near {name}"
        p = _points(res.surface, tr, np.r_[tf, tf[:1]])
        clear = surface_clearance(res.surface, cfg.obstacles, tr, np.r_[tf, tf[:1]]) if cfg.obstacles \
            else np.full(p.shape[:2], np.inf)
        col = matplotlib.colormaps["viridis"](np.clip((clear - res.d_safe) / 40.0, 0, 1))
        ax.plot_surface(p[..., 0], p[..., 1], p[..., 2], facecolors=col, lw=0, alpha=0.8,
                        rstride=1, cstride=1, shade=False)
        draw_obstacles_3d(ax, cfg.obstacles, box)
        if box is not None:
            ax.set_xlim(box[0][0], box[1][0])
            ax.set_ylim(box[0][1], box[1][1])
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_title(title, fontsize=9)
    fig.text(0.01, 0.01, f"colour: clearance − d_safe, 0 (dark) … 40 m (yellow); d_safe {res.d_safe:g} m",
             fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def profiles(path: Path, cfg: PlanConfig, res: PlanResult) -> Path:
    tr = np.linspace(*res.surface.domain_r, 4000)
    fig, axes = subplots(2, 1, figsize=(9, 5), sharex=True)
    axes[0].plot(tr, res.scale(tr), color="tab:blue", lw=1)
    axes[1].plot(tr, np.degrees(res.rotation(tr)), color="tab:green", lw=1)
    for kind, style in (("anchor", dict(marker="|", color="0.5", ms=8, ls="none")),
                        ("planned", dict(marker="o", color="k", ms=3, ls="none")),
                        ("floor", dict(marker="^", color="tab:orange", ms=4, ls="none"))):
        ks = [kn for kn in res.knots if kn.kind == kind]
        if ks:
            axes[0].plot([kn.tau_r for kn in ks], [kn.k for kn in ks], label=kind, **style)
            axes[1].plot([kn.tau_r for kn in ks], [np.degrees(kn.beta) for kn in ks], **style)
    axes[0].axhline(res.settings.k_min, color="tab:red", lw=0.8, ls=":", label="k_min")
    axes[0].set_ylabel("k(τr)")
    axes[1].set_ylabel("β(τr) [°]")
    axes[1].set_xlabel("τr")
    axes[1].set_xlim(*res.surface.domain_r)  # anchors past an open end are outside the surface
    axes[0].legend(fontsize=7, ncol=4)
    axes[0].set_title(f"{cfg.name}: planned C² profiles", fontsize=9)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def clearance(path: Path, cfg: PlanConfig, res: PlanResult, base: PTFrameSurface) -> Path:
    tr, tf = _grid(res, 2400, 96)
    fig, ax = subplots(figsize=(9, 3.6))
    for surf, label, c in ((base, "k = 1, β = 0", "0.5"), (res.surface, "planned", "tab:blue")):
        d = surface_clearance(surf, cfg.obstacles, tr, tf).min(axis=1)
        ax.plot(tr, d, color=c, lw=1, label=label)
    ax.axhline(res.d_safe, color="tab:red", lw=0.8, ls="--", label="d_safe")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_ylim(min(-15.0, res.initial_min_clearance_m - 2), 60)
    ax.set_xlabel("τr")
    ax.set_ylabel("min clearance of the cross-section [m]")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{cfg.name}: clearance along the route", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def write_all(outdir: Path, cfg: PlanConfig, res: PlanResult) -> list[Path]:
    outdir.mkdir(parents=True, exist_ok=True)
    base = PTFrameSurface(cfg.build_reference(), cfg.build_formation(), theta0=res.settings.theta0,
                          k_min=res.settings.k_min)
    return [
        top_view(outdir / f"{cfg.name}-top.png", cfg, res, base),
        view_3d(outdir / f"{cfg.name}-3d.png", cfg, res, base),
        profiles(outdir / f"{cfg.name}-profiles.png", cfg, res),
        clearance(outdir / f"{cfg.name}-clearance.png", cfg, res, base),
    ]
