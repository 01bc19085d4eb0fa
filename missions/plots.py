"""PNG figures of kinematic runs (matplotlib, Agg backend): errors versus time, r_n^c, trajectories
and formation snapshots in the style of Figs. 3-5, 9-12, 15 and 16."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .config import FieldKind
from .experiments import MethodRun

_COLORS = {FieldKind.GVF: "tab:red", FieldKind.DGVF: "tab:orange", FieldKind.NGVF: "tab:blue",
           FieldKind.DNGVF: "tab:green"}


def _save(fig: object, path: Path, ax: object = None, title: str = "") -> Path:
    """Title (if any), tight layout, write the PNG and free the figure."""
    if title and ax is not None:
        ax.set_title(title)  # type: ignore[attr-defined]
    fig.tight_layout()  # type: ignore[attr-defined]
    fig.savefig(path, dpi=110)  # type: ignore[attr-defined]
    plt.close(fig)  # type: ignore[arg-type]
    return path


def _label(kind: FieldKind) -> str:
    return kind.value.upper()


def errors_vs_time(runs: Mapping[FieldKind, MethodRun], path: Path, title: str = "",
                   log: bool = True) -> Path:
    """``mean‖e_s‖`` and ``mean|e_ck|`` versus time, one curve per field (Figs. 10-11, 15-16)."""
    first = next(iter(runs.values())).result
    m = first.ec.shape[2]
    fig, axes = plt.subplots(1 + m, 1, figsize=(8, 2.6 * (1 + m)), sharex=True)
    for kind, run in runs.items():
        res = run.result
        c = _COLORS[kind]
        axes[0].plot(res.times, res.mean_es, color=c, lw=1, label=_label(kind))
        for k in range(m):
            axes[1 + k].plot(res.times, res.mean_ec[:, k], color=c, lw=1, label=_label(kind))
    axes[0].set_ylabel("mean‖e_s‖ [m]")
    for k in range(m):
        axes[1 + k].set_ylabel(f"mean|e_c{k + 1}|")
    for ax in axes:
        if log:
            ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        lo, hi = run.averages.window
        ax.axvspan(lo, hi, color="0.9", zorder=-1)
    axes[0].legend(loc="upper right", ncol=len(runs))
    axes[-1].set_xlabel("t [s]")
    if title:
        axes[0].set_title(title)
    return _save(fig, path)


def interaction_ratio(runs: Mapping[FieldKind, MethodRun], path: Path, title: str = "") -> Path:
    """``r_n^c`` per robot versus time (Figs. 4a, 5a)."""
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for kind, run in runs.items():
        res = run.result
        for i in range(res.r_nc.shape[1]):
            ax.plot(res.times, res.r_nc[:, i], color=_COLORS[kind], lw=1,
                    ls="-" if i == 0 else "--", label=f"{_label(kind)} robot {i}")
    ax.axhline(1.0, color="k", lw=0.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("r_n^c")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path, ax, title)


def _surface_mesh(surface: object, tau_box: tuple[tuple[float, float], tuple[float, float]],
                  count: int = 40) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t1 = np.linspace(*tau_box[0], count)
    t2 = np.linspace(*tau_box[1], count)
    g1, g2 = np.meshgrid(t1, t2)
    pts = np.asarray(surface.f(np.column_stack([g1.ravel(), g2.ravel()])))  # type: ignore[attr-defined]
    return tuple(pts[:, k].reshape(g1.shape) for k in range(3))  # type: ignore[return-value]


def trajectories(run: MethodRun, surface: object, path: Path, title: str = "",
                 tau_box: tuple[tuple[float, float], tuple[float, float]] | None = None) -> Path:
    """Robot paths (physical coordinates) over the manifold (Figs. 3, 9; 2-D for a path)."""
    res = run.result
    x = res.states
    d = res.es.shape[2]
    if d == 2:
        fig, ax = plt.subplots(figsize=(5, 5))
        a = np.linspace(0, 2 * np.pi, 200)[:, None]
        ref = np.asarray(surface.f(a / max(getattr(surface, "rate", 1.0), 1e-9)))  # type: ignore[attr-defined]
        ax.plot(ref[:, 0], ref[:, 1], "k-", lw=0.6)
        for i in range(x.shape[1]):
            ax.plot(x[:, i, 0], x[:, i, 1], lw=1, label=f"robot {i}")
        ax.set_aspect("equal")
        ax.legend(fontsize=8)
    else:
        fig = plt.figure(figsize=(7, 6))
        ax = fig.add_subplot(projection="3d")
        if tau_box is None:
            tv = res.states[:, :, d:]
            tau_box = ((float(tv[..., 0].min()), float(tv[..., 0].max())),
                       (float(tv[..., 1].min()), float(tv[..., 1].max())))
        xs, ys, zs = _surface_mesh(surface, tau_box)
        ax.plot_wireframe(xs, ys, zs, color="0.8", lw=0.3)
        for i in range(x.shape[1]):
            ax.plot(x[:, i, 0], x[:, i, 1], x[:, i, 2], lw=0.8)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
    return _save(fig, path, ax, title)


def formation_snapshots(run: MethodRun, surface: object, path: Path, instants: Sequence[float],
                        title: str = "") -> Path:
    """The team on the surface at a few instants (Fig. 12): one 3-D panel per instant, with the
    local patch of the surface around the team's virtual coordinates."""
    res = run.result
    d = res.es.shape[2]
    fig = plt.figure(figsize=(4 * len(instants), 4.2))
    for p, t in enumerate(instants):
        k = int(np.argmin(np.abs(res.times - t)))
        ax = fig.add_subplot(1, len(instants), p + 1, projection="3d")
        tau = res.states[k, :, d:]
        pad = 0.15 * (np.ptp(tau, axis=0) + 1e-9) + np.array([20.0, 20.0])
        box = ((float(tau[:, 0].min() - pad[0]), float(tau[:, 0].max() + pad[0])),
               (float(tau[:, 1].min() - pad[1]), float(tau[:, 1].max() + pad[1])))
        xs, ys, zs = _surface_mesh(surface, box, 25)
        ax.plot_wireframe(xs, ys, zs, color="0.8", lw=0.3)
        x = res.states[k, :, :3]
        ax.scatter(x[:, 0], x[:, 1], x[:, 2], s=8, color=_COLORS[run.field])
        ax.set_title(f"t = {res.times[k]:.0f} s", fontsize=9)
        ax.set_axis_off()
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def formation_virtual(runs: Mapping[FieldKind, MethodRun], path: Path, instant: float,
                      title: str = "") -> Path:
    """Robots' virtual coordinates relative to the team's mean at one instant, per field: the
    formation as designed in (τ1, τ2) offsets (e.g. the TAES lettering)."""
    fig, axes = plt.subplots(1, len(runs), figsize=(4 * len(runs), 2.6), squeeze=False)
    for ax, (kind, run) in zip(axes[0], runs.items(), strict=True):
        res = run.result
        d = res.es.shape[2]
        k = int(np.argmin(np.abs(res.times - instant)))
        tau = res.states[k, :, d:]
        rel = tau - tau.mean(axis=0)
        ax.scatter(-rel[:, 0], rel[:, 1], s=10, color=_COLORS[kind])
        ax.set_title(f"{_label(kind)}, t = {res.times[k]:.0f} s", fontsize=9)
        ax.set_xlabel("-(τ1 - mean)")
        ax.set_ylabel("τ2 - mean")
        ax.set_aspect("equal", adjustable="datalim")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def reference_points(runs: Mapping[FieldKind, MethodRun], path: Path, title: str = "") -> Path:
    """Each robot's reference virtual coordinates ``τ* = τ - Δ*`` minus the team mean, versus
    time (Fig. 14): they collapse onto 0 exactly when the formation is reached (Lemma 2)."""
    first = next(iter(runs.values())).result
    d = first.es.shape[2]
    m = first.ec.shape[2]
    fig, axes = plt.subplots(m, len(runs), figsize=(3.6 * len(runs), 2.4 * m), squeeze=False,
                             sharex=True)
    for col, (kind, run) in enumerate(runs.items()):
        res = run.result
        star = res.xi_star[:, :, d:]
        rel = star - star.mean(axis=1, keepdims=True)
        for k in range(m):
            ax = axes[k, col]
            ax.plot(res.times, rel[:, :, k], lw=0.5, color=_COLORS[kind])
            ax.set_ylim(np.percentile(rel[:, :, k], [0.5, 99.5]) * 1.2 + np.array([-1e-3, 1e-3]))
            ax.grid(True, alpha=0.3)
            if k == 0:
                ax.set_title(_label(kind), fontsize=9)
            if col == 0:
                ax.set_ylabel(f"τ{k + 1}* - mean")
        axes[-1, col].set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    return _save(fig, path)
