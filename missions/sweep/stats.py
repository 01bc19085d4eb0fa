"""A study's statistics, as ``dngvf compare DIR`` prints them: per metric, mean ± std, min and max over
the finished (not failed) cells, grouped by field and by each axis.

The std is the sample standard deviation (ddof = 1; 0 for a single run); a metric missing in a run
(a path's ``avg_ec2``, a flight without obstacles' distance, a diverged run's averages) is left out
of that metric's group, which counts the runs it has (``n``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from missions.sweep.results import StudyRecord

__all__ = ["Group", "Stat", "format_study", "group_by", "groupings", "study_json"]


@dataclass(frozen=True)
class Stat:
    n: int
    mean: float
    std: float
    min: float
    max: float

    @staticmethod
    def of(values: list[float]) -> Stat | None:
        if not values:
            return None
        n = len(values)
        mean = math.fsum(values) / n
        std = math.sqrt(math.fsum((x - mean) ** 2 for x in values) / (n - 1)) if n > 1 else 0.0
        return Stat(n, mean, std, min(values), max(values))

    def to_dict(self) -> dict[str, float]:
        return {"n": self.n, "mean": self.mean, "std": self.std, "min": self.min, "max": self.max}


@dataclass(frozen=True)
class Group:
    """The runs whose column ``by`` holds ``value`` (its table text), and each metric's statistics."""

    by: str
    value: str
    runs: int
    stats: tuple[tuple[str, Stat | None], ...]

    def stat(self, metric: str) -> Stat | None:
        return dict(self.stats).get(metric)


def _finite(x: object) -> float | None:
    if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
        return None
    return float(x)


def groupings(rec: StudyRecord) -> list[str]:
    """The columns grouped by: ``field``, then each axis (in the file's order)."""
    return ["field", *[a for a in rec.axes if a != "field"]]


def group_by(rec: StudyRecord, column: str, rows: list[dict[str, Any]] | None = None) -> list[Group]:
    """The finished cells grouped by ``column``'s value, in the order the values first appear."""
    rows = [r for r in (rec.rows() if rows is None else rows) if r["status"] != "failed"]
    values: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        values.setdefault(str(r.get(column)), []).append(r)
    out = []
    for value, members in values.items():
        stats = tuple((m, Stat.of([x for r in members if (x := _finite(r.get(m))) is not None]))
                      for m in rec.metrics)
        out.append(Group(column, value, len(members), stats))
    return out


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def format_study(rec: StudyRecord) -> str:
    """The study's table: a heading, then per metric one block of rows per grouping."""
    rows = rec.rows()
    failed = sum(r["status"] == "failed" for r in rows)
    m = rec.manifest
    lines = [f"study {rec.name!r} ({m.get('kind')}, base {m.get('base')}): {len(m.get('cells', []))} cells, "
             f"{len(rows)} finished ({failed} failed) in {rec.dir}"]
    blocks = {col: group_by(rec, col, rows) for col in groupings(rec)}
    width = max([len(col) for col in blocks] + [len(g.value) for gs in blocks.values() for g in gs] + [8])
    width = min(width, 40)
    for metric in rec.metrics:
        if not any(g.stat(metric) for gs in blocks.values() for g in gs):
            continue  # a metric no run has (no obstacles, no second coordinate)
        lines.append("")
        lines.append(f"{metric}")
        lines.append(f"  {'':<{width}} {'n':>4} {'mean':>11}   {'std':<10} {'min':>11} {'max':>11}")
        for col, gs in blocks.items():
            lines.append(f"  by {col}")
            for g in gs:
                s = g.stat(metric)
                if s is None:
                    lines.append(f"  {g.value[:width]:<{width}} {0:>4} {'—':>11}")
                    continue
                lines.append(f"  {g.value[:width]:<{width}} {s.n:>4} {_fmt(s.mean):>11} ± {_fmt(s.std):<10} "
                             f"{_fmt(s.min):>11} {_fmt(s.max):>11}")
    if failed:
        lines.append("")
        lines.append(f"failed cells ({failed}; not in the statistics):")
        for r in rows:
            if r["status"] == "failed":
                lines.append(f"  {r['cell']}: {r['error']}")
    return "\n".join(lines)


def study_json(rec: StudyRecord) -> dict[str, Any]:
    """The statistics as JSON: per grouping column, per value, per metric."""
    rows = rec.rows()
    return {
        "study": rec.name, "dir": str(rec.dir), "cells": len(rec.manifest.get("cells", [])),
        "finished": len(rows), "failed": sum(r["status"] == "failed" for r in rows),
        "groups": {col: {g.value: {"runs": g.runs, **{k: (s.to_dict() if s else None) for k, s in g.stats}}
                         for g in group_by(rec, col, rows)} for col in groupings(rec)},
    }
