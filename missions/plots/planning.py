"""PNG figures of a planned surface (matplotlib, Agg): top view, 3-D, profiles and clearance."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle as CirclePatch
from matplotlib.patches import Rectangle
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from guidance.obstacles import Box, Obstacle, Sphere, VerticalCylinder
from guidance.planning import PlanResult, surface_clearance
from guidance.ptframe import PTFrameSurface
from missions.config.plan import PlanConfig

if TYPE_CHECKING:
    from mpl_toolkits.mplot3d import Axes3D

_OBST = {"box": "tab:brown", "cylinder": "tab:red", "sphere": "tab:purple"}


def _color(o: Obstacle) -> str:
    return _OBST["box" if isinstance(o, Box) else "cylinder" if isinstance(o, VerticalCylinder) else "sphere"]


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


def _draw_obstacles_2d(ax: plt.Axes, obstacles: tuple[Obstacle, ...], labels: bool) -> None:
    for o in obstacles:
        c = _color(o)
        if isinstance(o, Box):
            ax.add_patch(Rectangle(o.lo[:2], o.hi[0] - o.lo[0], o.hi[1] - o.lo[1], color=c, alpha=0.7))
            cx, cy = 0.5 * (o.lo[0] + o.hi[0]), 0.5 * (o.lo[1] + o.hi[1])
        elif isinstance(o, VerticalCylinder):
            ax.add_patch(CirclePatch(o.center_xy, o.radius, color=c, alpha=0.8))
            cx, cy = o.center_xy
        else:
            assert isinstance(o, Sphere)
            ax.add_patch(CirclePatch(o.center[:2], o.radius, facecolor="none", edgecolor=c, ls="--"))
            cx, cy = o.center[:2]
        if labels:
            ax.annotate(o.name, (cx, cy), fontsize=7, xytext=(4, 4), textcoords="offset points")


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
    fig, axes = plt.subplots(1, n, figsize=(6.5 + 4.0 * len(regions), 6.0),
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
        _draw_obstacles_2d(ax, cfg.obstacles, labels=i == 0)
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
    plt.close(fig)
    return path


def _draw_obstacles_3d(ax: Axes3D, obstacles: tuple[Obstacle, ...], box: tuple | None) -> None:
    for o in obstacles:
        lo, hi = o.bounds
        if box is not None and (np.any(hi < box[0]) or np.any(lo > box[1])):
            continue
        c = _color(o)
        if isinstance(o, Box):
            x0, y0, z0 = o.lo
            x1, y1, z1 = o.hi
            v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                          [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
            faces = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
            ax.add_collection3d(Poly3DCollection([v[f] for f in faces], color=c, alpha=0.35))
        elif isinstance(o, VerticalCylinder):
            t, z = np.meshgrid(np.linspace(0, 2 * np.pi, 24), [o.z_min, o.z_max])
            ax.plot_surface(o.center_xy[0] + o.radius * np.cos(t), o.center_xy[1] + o.radius * np.sin(t),
                            z, color=c, alpha=0.5, lw=0)
        else:
            assert isinstance(o, Sphere)
            u, v2 = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
            ax.plot_surface(o.center[0] + o.radius * np.cos(u) * np.sin(v2),
                            o.center[1] + o.radius * np.sin(u) * np.sin(v2),
                            o.center[2] + o.radius * np.cos(v2), color=c, alpha=0.4, lw=0)


def view_3d(path: Path, cfg: PlanConfig, res: PlanResult, base: PTFrameSurface) -> Path:
    regions = _regions(res, cfg.obstacles, base)
    n = 1 + len(regions)
    fig = plt.figure(figsize=(6.0 * n, 5.5))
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
        col = plt.cm.viridis(np.clip((clear - res.d_safe) / 40.0, 0, 1))
        ax.plot_surface(p[..., 0], p[..., 1], p[..., 2], facecolors=col, lw=0, alpha=0.8,
                        rstride=1, cstride=1, shade=False)
        _draw_obstacles_3d(ax, cfg.obstacles, box)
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
    plt.close(fig)
    return path


def profiles(path: Path, cfg: PlanConfig, res: PlanResult) -> Path:
    tr = np.linspace(*res.surface.domain_r, 4000)
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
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
    plt.close(fig)
    return path


def clearance(path: Path, cfg: PlanConfig, res: PlanResult, base: PTFrameSurface) -> Path:
    tr, tf = _grid(res, 2400, 96)
    fig, ax = plt.subplots(figsize=(9, 3.6))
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
    plt.close(fig)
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
