"""Compare flight runs (run directories of ``dngvf run``): load them (:func:`load_run`), a table of the
time-averaged errors per run (like the paper's Table I) and JSON; the figures (:data:`PLOT_NAMES`)
are drawn by :func:`missions.plots.flight.write_plots`.

A mission with obstacles has a table column of ``metrics.min_obstacle_distance_m``. Existing outputs
are never overwritten: :func:`check_outputs` refuses a JSON path or a figure that exists, before
anything is written.

A study directory (``dngvf sweep``, holding ``study.json``) is compared on its own: :func:`compare_study`
gives per metric mean ± std (min, max) grouped by field and by each axis (:mod:`missions.sweep.stats`),
and box plots (:mod:`missions.sweep.plots`).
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

from missions.config.flight import FlightMission, parse_flight
from missions.sweep.results import StudyRecord, is_study_dir, load_study_dir
from missions.sweep.stats import format_study, study_json

__all__ = ["PLOT_NAMES", "CompareError", "OutputExistsError", "RunRecord", "check_outputs",
           "check_study_outputs", "format_table", "is_study_dir", "load_run", "load_study", "table_rows",
           "write_json", "write_study_json"]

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


def load_study(path: Path | str) -> StudyRecord:
    """A study directory of ``dngvf sweep`` read back (its manifest and finished cells)."""
    try:
        return load_study_dir(path)
    except ValueError as exc:  # one error class for compare's inputs
        raise CompareError(str(exc)) from exc


def check_study_outputs(rec: StudyRecord, plots: Path | str | None = None,
                        json_path: Path | str | None = None) -> None:
    """Refuse a study's outputs that exist (its box plots, the JSON path), before anything is written."""
    check_outputs(None, json_path)
    if plots is not None:
        from missions.sweep.plots import plot_names

        d = Path(plots)
        if d.exists() and not d.is_dir():
            raise OutputExistsError(f"{d}: exists and is not a directory; choose another --plots")
        there = [n for n in plot_names(rec) if (d / n).exists()]
        if there:
            raise OutputExistsError(f"{d}: already holds {', '.join(there)}; figures are never "
                                    f"overwritten — choose another --plots or remove them")


def format_study_table(rec: StudyRecord) -> str:
    return format_study(rec)


def write_study_json(path: Path | str, rec: StudyRecord) -> Path:
    p = Path(path)
    check_outputs(json_path=p)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(study_json(rec), indent=2) + "\n", encoding="utf-8")
    return p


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

_TABLE_KEYS = ("avg_es", "avg_ec1", "avg_ec2", "max_bank_deg", "min_airspeed_m_s", "min_separation_m",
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
            f"{'avg|e_c2|':>10} {'bank°':>6} {'min TAS':>7} {'min sep':>7} "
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
            f"{_cell(r['min_airspeed_m_s'], '.1f'):>7} {_cell(r['min_separation_m'], '.1f'):>7} "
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
