"""Figures: kinematic experiments, flights and surface plans (matplotlib, no pyplot state)."""

from __future__ import annotations

from typing import Any

from matplotlib.figure import Figure

__all__ = ["subplots"]


def subplots(*grid: int, figsize: tuple[float, float], **kw: Any) -> tuple[Figure, Any]:
    """A figure of ``figsize`` inches and its axes on ``grid`` (as ``Figure.subplots``), made without
    pyplot so that no backend is chosen and nothing needs closing: ``fig.savefig`` writes it."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*grid, **kw)
