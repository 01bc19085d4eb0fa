"""One cell of a study run headless, wherever Ray puts it: :func:`run_cell` takes a :class:`CellTask` (the
resolved mission tables travel in it, not a path) and returns a :class:`CellResult` (status, the
summary metrics and the run's log files as bytes), which the submitting machine writes into the study
directory.

A flight cell is ``dngvf run`` in-process (:func:`missions.runner.fly`, into a temporary directory on
the worker whose files come back); a kinematic cell is one field of the kinematic runner
(:func:`missions.experiments.run_mission`). Nothing raised by the run escapes: a cell that fails is a
result with status ``failed`` and its error, so the other cells go on.
"""

from __future__ import annotations

import math
import platform
import tempfile
import time
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

from missions.config.flight import FlightMission
from missions.config.kinds import FieldKind
from missions.config.kinematic import MissionConfig
from missions.logs import RunStatus, package_versions
from missions.sweep.study import Cell, MissionKind, resolve_tables

__all__ = [
    "FLIGHT_METRICS",
    "KINEMATIC_METRICS",
    "CellResult",
    "CellStatus",
    "CellTask",
    "dngvf_version",
    "metric_names",
    "run_cell",
]

#: the summary.json metrics of a flight cell in the results table (``dropped``: vehicles lost)
FLIGHT_METRICS = ("avg_es", "avg_ec1", "avg_ec2", "max_bank_deg", "min_airspeed_m_s", "min_separation_m",
                  "min_separation_formation_m", "min_obstacle_distance_m", "formation_time_s",
                  "real_time_factor", "dropped")
#: a kinematic cell's window averages (``avg_ec2`` empty on a path), where it diverged, its cost
KINEMATIC_METRICS = ("avg_es", "avg_ec1", "avg_ec2", "diverged_at_s", "evaluations")


def metric_names(kind: MissionKind) -> tuple[str, ...]:
    return FLIGHT_METRICS if kind is MissionKind.FLIGHT else KINEMATIC_METRICS


def dngvf_version() -> str:
    """This installation's dngvf version, as summary.json reports it."""
    return package_versions()["dngvf"]


class CellStatus(Enum):
    """How a cell ended: a flight's own status (complete, partial: without every vehicle), or failed
    (an exception, a flight that ended without its vehicles, a worker lost)."""

    COMPLETE = "complete"
    PARTIAL = "partial"
    FAILED = "failed"

    @property
    def ok(self) -> bool:
        """Whether the cell's metrics stand for the mission (the statistics use these cells only)."""
        return self is not CellStatus.FAILED


@dataclass(frozen=True)
class CellTask:
    """What a worker needs to run a cell: the cell (its resolved tables), the mission kind, the base
    mission's name for messages, and the dngvf version it was submitted with."""

    cell: Cell
    kind: MissionKind
    label: str
    version: str


@dataclass(frozen=True)
class CellResult:
    """A cell's outcome as it comes back from the worker."""

    cell: str
    status: CellStatus
    error: str
    sim_time_s: float | None
    wall_time_s: float | None
    metrics: tuple[tuple[str, float | None], ...]
    files: tuple[tuple[str, bytes], ...]  # the run's logs, by file name
    host: str = ""

    @staticmethod
    def failed(cell: str, error: str, host: str = "") -> CellResult:
        return CellResult(cell, CellStatus.FAILED, error, None, None, (), (), host)


def _number(x: object) -> float | None:
    """A metric as a float, None when missing or not finite (a diverged run's NaN)."""
    if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
        return None
    return float(x)


def run_cell(task: CellTask) -> CellResult:
    """Run one cell; every failure is returned as a ``failed`` result, never raised (KeyboardInterrupt
    aside: a cancelled task stops)."""
    host = platform.node()
    if task.version != dngvf_version():
        # a cluster node with another dngvf would run another method; its numbers would not compare
        return CellResult.failed(task.cell.id, f"this worker ({host}) has dngvf {dngvf_version()}, the study "
                                 f"was submitted with {task.version}: install the same version on every "
                                 f"node", host)
    # one BLAS thread, wherever the cell runs: the numbers then do not depend on the machine's thread
    # count, and a cell's result equals the same cell run alone
    from threadpoolctl import threadpool_limits

    try:
        with threadpool_limits(limits=1):
            mission = resolve_tables(task.kind, task.cell.tables, task.label)
            if isinstance(mission, FlightMission):
                return _fly(task.cell, mission, host)
            return _kinematic(task.cell, mission, host)
    except Exception as exc:  # the cell's failure is its result; the study goes on
        return CellResult.failed(task.cell.id, f"{type(exc).__name__}: {exc}", host)


def _fly(cell: Cell, mission: FlightMission, host: str) -> CellResult:
    from missions.runner import fly  # the simulator only in the cells that fly

    with tempfile.TemporaryDirectory(prefix="dngvf-cell-") as tmp:
        run_dir = Path(tmp) / cell.id
        res = fly(mission, run_dir)
        files = tuple((p.name, p.read_bytes()) for p in sorted(run_dir.iterdir()) if p.is_file())
    s: dict[str, Any] = res.summary
    m: dict[str, Any] = s.get("metrics") or {}
    metrics: dict[str, float | None] = {k: _number(m.get(k)) for k in FLIGHT_METRICS}
    metrics["formation_time_s"] = _number(s.get("formation_time_s"))
    metrics["real_time_factor"] = _number(s.get("real_time_factor"))
    metrics["dropped"] = float(len(s.get("dropped") or ()))
    status = {RunStatus.COMPLETE: CellStatus.COMPLETE, RunStatus.PARTIAL: CellStatus.PARTIAL}.get(
        res.status, CellStatus.FAILED)
    error = str(s.get("error") or "") if status is not CellStatus.COMPLETE else ""
    return CellResult(cell.id, status, error, _number(s.get("sim_time_s")), _number(s.get("wall_time_s")),
                      tuple(metrics.items()), files, host)


def _kinematic(cell: Cell, cfg: MissionConfig, host: str) -> CellResult:
    import json

    from missions.experiments import run_mission

    t0 = time.perf_counter()
    run = run_mission(cfg, FieldKind(cell.field))
    wall = time.perf_counter() - t0
    res, avg = run.result, run.averages
    metrics = {"avg_es": _number(avg.es), "avg_ec1": _number(avg.ec1),
               "avg_ec2": _number(avg.ec2) if avg.ec.shape[0] > 1 else None,
               "diverged_at_s": _number(res.diverged_at), "evaluations": float(res.evaluations)}
    sim_time = float(res.times[-1]) if res.times.size else 0.0
    # the kinematic runner writes no logs: the cell's summary is its record
    summary = {"mission": cfg.name, "field": cell.field, "seed": cfg.initial.seed,
               "window_s": list(cfg.window), "metrics": metrics, "sim_time_s": sim_time,
               "wall_time_s": wall, "host": host, "packages": package_versions(),
               "mission_config": cell.tables}
    files = (("summary.json", (json.dumps(summary, indent=2, default=str) + "\n").encode()),)
    return CellResult(cell.id, CellStatus.COMPLETE, "", sim_time, wall, tuple(metrics.items()), files, host)
