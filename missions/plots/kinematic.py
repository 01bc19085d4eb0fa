"""PNG figures of kinematic runs: errors versus time, r_n^c, trajectories and formation snapshots in
the style of Figs. 3-5, 9-12, 15 and 16 (matplotlib ``Figure`` objects, no pyplot: no backend state)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from guidance import Surface
from missions.config.kinds import FieldKind
from missions.experiments import MethodRun
from missions.plots import subplots

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from mpl_toolkits.mplot3d import Axes3D

_COLORS = {FieldKind.GVF: "tab:red", FieldKind.DGVF: "tab:orange", FieldKind.NGVF: "tab:blue",
           FieldKind.DNGVF: "tab:green"}


def _save(fig: Figure, path: Path, ax: Axes | None = None, title: str = "") -> Path:
    """Title (if any), tight layout, write the PNG (the figure is no pyplot's: nothing to close)."""
    if title and ax is not None:
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path



def _label(kind: FieldKind) -> str:
    return kind.value.upper()


def errors_vs_time(runs: Mapping[FieldKind, MethodRun], path: Path, title: str = "",
                   log: bool = True) -> Path:
    """``mean‖e_s‖`` and ``mean|e_ck|`` versus time, one curve per field (Figs. 10-11, 15-16)."""
    first = next(iter(runs.values())).result
    m = first.ec.shape[2]
    fig, axes = subplots(1 + m, 1, figsize=(8, 2.6 * (1 + m)), sharex=True)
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
    fig, ax = subplots(figsize=(8, 3.2))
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


def _surface_mesh(surface: Surface, tau_box: tuple[tuple[float, float], tuple[float, float]],
                  count: int = 40) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t1 = np.linspace(*tau_box[0], count)
    t2 = np.linspace(*tau_box[1], count)
    g1, g2 = np.meshgrid(t1, t2)
    pts = np.asarray(surface.f(np.column_stack([g1.ravel(), g2.ravel()])))
    return pts[:, 0].reshape(g1.shape), pts[:, 1].reshape(g1.shape), pts[:, 2].reshape(g1.shape)


def trajectories(run: MethodRun, surface: Surface, path: Path, title: str = "",
                 tau_box: tuple[tuple[float, float], tuple[float, float]] | None = None) -> Path:
    """Robot paths (physical coordinates) over the manifold (Figs. 3, 9; 2-D for a path)."""
    res = run.result
    x = res.states
    d = res.es.shape[2]
    if d == 2:
        fig, ax = subplots(figsize=(5, 5))
        a = np.linspace(0, 2 * np.pi, 200)[:, None]
        ref = np.asarray(surface.f(a / max(getattr(surface, "rate", 1.0), 1e-9)))
        ax.plot(ref[:, 0], ref[:, 1], "k-", lw=0.6)
        for i in range(x.shape[1]):
            ax.plot(x[:, i, 0], x[:, i, 1], lw=1, label=f"robot {i}")
        ax.set_aspect("equal")
        ax.legend(fontsize=8)
    else:
        fig = Figure(figsize=(7, 6))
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


def reading_view(surface: Surface, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eye direction and screen-up vector for viewing the team at virtual coordinates ``tau``
    (n, 2) so that its (τ1, τ2) layout reads as designed, not mirrored.

    Formations are laid out with ``-τ1`` to the right and ``τ2`` up (``glyph_offsets`` and
    :func:`formation_virtual`). On the surface these are ``-∂F/∂τ1`` and ``∂F/∂τ2`` at the team's
    mean τ, so the eye must sit on the side of ``right × up = ∂F/∂τ2 × ∂F/∂τ1``; viewed from the
    other side the letters appear mirrored.
    """
    jac = np.asarray(surface.jacobian(tau.mean(axis=0)[None, :]))[0]
    right, up = -jac[:, 0], jac[:, 1]
    eye = np.cross(right, up)
    eye /= np.linalg.norm(eye)
    up = up - (up @ eye) * eye
    return eye, up / np.linalg.norm(up)


def screen_points(ax: Axes3D, pts: np.ndarray) -> np.ndarray:
    """Screen coordinates (n, 2) of the 3-D points ``pts`` (n, 3) in ``ax``'s current view."""
    from mpl_toolkits.mplot3d import proj3d

    sx, sy, _ = proj3d.proj_transform(pts[:, 0], pts[:, 1], pts[:, 2], ax.get_proj())
    return np.column_stack([sx, sy])


def draw_formation(ax: Axes3D, surface: Surface, tau: np.ndarray, x: np.ndarray, color: str,
                   pad: float = 20.0) -> None:
    """Draw robots at ``x`` (n, 3) with the surface patch around their ``tau`` (n, 2) on the 3-D
    axes ``ax``: equal scales on the three axes, seen from the side where the formation reads
    as designed (:func:`reading_view`), with ``∂F/∂τ2`` pointing up on the screen."""
    margin = 0.15 * (np.ptp(tau, axis=0) + 1e-9) + pad
    box = ((float(tau[:, 0].min() - margin[0]), float(tau[:, 0].max() + margin[0])),
           (float(tau[:, 1].min() - margin[1]), float(tau[:, 1].max() + margin[1])))
    xs, ys, zs = _surface_mesh(surface, box, 25)
    ax.plot_wireframe(xs, ys, zs, color="0.8", lw=0.3)
    ax.scatter(x[:, 0], x[:, 1], x[:, 2], s=8, color=color)
    # equal scales: a cube around the robots (the patch may leave it)
    centre = 0.5 * (x.min(axis=0) + x.max(axis=0))
    half = 0.55 * float(np.max(np.ptp(x, axis=0))) + 1e-9
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    eye, up = reading_view(surface, tau)
    elev = float(np.degrees(np.arcsin(np.clip(eye[2], -1.0, 1.0))))
    elev = float(np.clip(elev, -89.5, 89.5))  # matplotlib's view is undefined straight down
    azim = float(np.degrees(np.arctan2(eye[1], eye[0])))
    ends = np.stack([centre, centre + half * up])

    def up_angle(roll: float) -> float:
        ax.view_init(elev=elev, azim=azim, roll=roll)
        s = screen_points(ax, ends)
        d = s[1] - s[0]
        return float(np.degrees(np.arctan2(d[1], d[0])))

    # turn the view about the eye axis until ∂F/∂τ2 points up the screen (90°)
    err = up_angle(0.0) - 90.0
    err = (err + 180.0) % 360.0 - 180.0
    best = min((err, -err), key=lambda r: abs(((up_angle(r) - 90.0) + 180.0) % 360.0 - 180.0))
    up_angle(best)


def formation_snapshots(run: MethodRun, surface: Surface, path: Path, instants: Sequence[float],
                        title: str = "") -> Path:
    """The team on the surface at a few instants (Fig. 12): one 3-D panel per instant, with the
    local patch of the surface around the team's virtual coordinates, seen so that the formation
    reads as designed (:func:`draw_formation`)."""
    res = run.result
    d = res.es.shape[2]
    fig = Figure(figsize=(4 * len(instants), 4.2))
    for p, t in enumerate(instants):
        k = int(np.argmin(np.abs(res.times - t)))
        ax = fig.add_subplot(1, len(instants), p + 1, projection="3d")
        draw_formation(ax, surface, res.states[k, :, d:], res.states[k, :, :3],
                       _COLORS[run.field])
        ax.set_title(f"t = {res.times[k]:.0f} s", fontsize=9)
        ax.set_axis_off()
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def formation_virtual(runs: Mapping[FieldKind, MethodRun], path: Path, instant: float,
                      title: str = "") -> Path:
    """Robots' virtual coordinates relative to the team's mean at one instant, per field: the
    formation as designed in (τ1, τ2) offsets (e.g. the TAES lettering)."""
    fig, axes = subplots(1, len(runs), figsize=(4 * len(runs), 2.6), squeeze=False)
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


def _reference_panels(runs: Mapping[FieldKind, MethodRun], path: Path, physical: bool,
                      title: str) -> Path:
    first = next(iter(runs.values())).result
    d = first.es.shape[2]
    cols = slice(0, d) if physical else slice(d, None)
    rows = d if physical else first.ec.shape[2]
    names = ([f"x{k + 1}* - mean [m]" for k in range(d)] if physical
             else [f"τ{k + 1}* - mean" for k in range(rows)])
    fig, axes = subplots(rows, len(runs), figsize=(3.6 * len(runs), 2.4 * rows),
                             squeeze=False, sharex=True)
    for col, (kind, run) in enumerate(runs.items()):
        res = run.result
        star = res.xi_star[:, :, cols]
        rel = star - star.mean(axis=1, keepdims=True)
        for k in range(rows):
            ax = axes[k, col]
            ax.plot(res.times, rel[:, :, k], lw=0.5, color=_COLORS[kind])
            ax.set_ylim(np.percentile(rel[:, :, k], [0.5, 99.5]) * 1.2 + np.array([-1e-3, 1e-3]))
            ax.grid(True, alpha=0.3)
            if k == 0:
                ax.set_title(_label(kind), fontsize=9)
            if col == 0:
                ax.set_ylabel(names[k])
        axes[-1, col].set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def reference_points(runs: Mapping[FieldKind, MethodRun], path: Path, title: str = "") -> Path:
    """Each robot's reference virtual coordinates ``τ* = τ - Δ*`` minus the team mean, versus
    time (Fig. 14): they collapse onto 0 exactly when the formation is reached (Lemma 2)."""
    return _reference_panels(runs, path, physical=False, title=title)


def reference_points_physical(runs: Mapping[FieldKind, MethodRun], path: Path,
                              title: str = "") -> Path:
    """Each robot's reference point on the surface ``ξ*^ph = f(τ*)`` minus the team mean, per
    coordinate versus time (Fig. 13): the spread of the reference points in metres, 0 when they
    coincide (the formation is reached, Lemma 2)."""
    return _reference_panels(runs, path, physical=True, title=title)
