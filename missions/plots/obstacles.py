"""Obstacles on matplotlib axes, the same in every figure (flight runs, planned surfaces): the
footprint seen from above and the solid in 3-D, coloured by kind."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.patches import Circle as CirclePatch
from matplotlib.patches import Patch, Rectangle
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from guidance.obstacles import Box, Obstacle, Sphere, VerticalCylinder

__all__ = ["draw_obstacles_3d", "draw_obstacles_top", "obstacle_color"]

_OBSTACLE_COLORS = {Box: "tab:brown", VerticalCylinder: "tab:red", Sphere: "tab:purple"}


def obstacle_color(o: Obstacle) -> str:
    """The colour of an obstacle's kind (grey for a kind without one)."""
    return _OBSTACLE_COLORS.get(type(o), "0.3")


def draw_obstacles_top(ax: Any, obstacles: Sequence[Obstacle], *, labels: bool = True) -> list[Any]:
    """Footprints seen from above (box: its rectangle, cylinder: its disc, sphere: its largest
    circle, dashed), each named above it unless ``labels`` is false; returns the patches, one per
    obstacle, in order."""
    patches: list[Patch] = []
    for o in obstacles:
        c = obstacle_color(o)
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
        if labels:
            lo, hi = o.bounds
            ax.annotate(o.name, (0.5 * (lo[0] + hi[0]), hi[1]), fontsize=7, ha="center", va="bottom",
                        xytext=(0, 2), textcoords="offset points")
        patches.append(patch)
    return patches


def draw_obstacles_3d(ax: Any, obstacles: Sequence[Obstacle],
                      within: tuple[np.ndarray, np.ndarray] | None = None) -> list[Any]:
    """The obstacles as translucent solids on a 3-D axes, leaving out those wholly outside the box
    ``within`` (its low and high corners, m); returns one artist per obstacle drawn."""
    artists = []
    for o in obstacles:
        lo, hi = o.bounds
        if within is not None and (np.any(hi < within[0]) or np.any(lo > within[1])):
            continue
        c = obstacle_color(o)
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
            (x0, y0, z0), (x1, y1, z1) = (o.lo, o.hi) if isinstance(o, Box) else (lo, hi)
            v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                          [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
            faces = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
            art = Poly3DCollection([v[f] for f in faces], color=c, alpha=0.35)
            ax.add_collection3d(art)
        artists.append(art)
    return artists
