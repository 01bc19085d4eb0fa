"""A study's box plots (``dngvf compare DIR --plots OUT``): per metric one figure ``box_<metric>.png``,
one panel per grouping (field, then each axis), one box per value over the finished cells (matplotlib
``Figure`` objects, no pyplot, as :mod:`missions.plots`)."""

from __future__ import annotations

import math
from pathlib import Path

from missions.plots import subplots
from missions.sweep.results import StudyRecord
from missions.sweep.stats import groupings

__all__ = ["plot_names", "write_box_plots"]


def _values(rows: list[dict[str, object]], column: str, metric: str) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    for r in rows:
        x = r.get(metric)
        if r["status"] == "failed" or not isinstance(x, int | float) or not math.isfinite(x):
            continue
        out.setdefault(str(r.get(column)), []).append(float(x))
    return out


def plot_names(rec: StudyRecord) -> list[str]:
    """The figures a study has: one per metric some finished cell reports."""
    rows = rec.rows()
    return [f"box_{m}.png" for m in rec.metrics if any(_values(rows, "field", m).values())]


def write_box_plots(out_dir: Path | str, rec: StudyRecord) -> list[Path]:
    """Write the figures into ``out_dir`` (the caller has refused existing ones)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = rec.rows()
    cols = groupings(rec)
    paths = []
    for name in plot_names(rec):
        metric = name.removeprefix("box_").removesuffix(".png")
        fig, axes = subplots(1, len(cols), figsize=(4.5 * len(cols), 4), squeeze=False)
        for ax, col in zip(axes[0], cols, strict=True):
            groups = _values(rows, col, metric)
            labels = list(groups)
            ax.boxplot([groups[k] for k in labels], tick_labels=labels)
            ax.set_xlabel(col)
            ax.set_ylabel(metric)
            ax.tick_params(axis="x", labelrotation=20 if max(map(len, labels), default=0) > 6 else 0)
            ax.grid(True, axis="y", lw=0.3)
        fig.suptitle(f"{rec.name}: {metric}")
        fig.tight_layout()
        paths.append(out / name)
        fig.savefig(paths[-1], dpi=110)
    return paths
