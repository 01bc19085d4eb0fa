"""One run's log: the tlogs, ``log.csv``, ``events.log`` and ``summary.json`` written together as the
flight goes (see :mod:`missions.logs`)."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from guidance.obstacles import Obstacle
from missions.link.base import Telemetry
from missions.logs.csv import CsvLog
from missions.logs.files import LogError, WholeWrites, prepare_run_dir
from missions.logs.samples import Setpoint, TickSample
from missions.logs.summary import (
    Metrics,
    MetricsAccumulator,
    RunStatus,
    ordered_summary,
    package_versions,
    write_summary,
)
from missions.logs.tlog import TlogWriter

__all__ = ["FlightLog"]

_SUMMARY_EVERY_S = 10.0  # link time between summary rewrites


class FlightLog:
    """Every file of one run in ``out_dir`` (which :func:`prepare_run_dir` must accept).

    ``raw_tlog``: the tlogs hold the MAVLink frames as they went over the wire (:meth:`wire`, every
    message at its own rate, as QGroundControl records them); else each log sample is encoded into
    frames (in-process runs, which have no wire).
    """

    def __init__(self, out_dir: Path | str, *, n: int, header: dict[str, Any],
                 window: tuple[float, float], origin_alt_m: float = 0.0,
                 obstacles: Sequence[Obstacle] = (), raw_tlog: bool = False) -> None:
        self.dir = prepare_run_dir(out_dir)
        self.n = n
        self._header = dict(header)
        self._window = window
        self._origin_alt = origin_alt_m
        self._wall0 = time.perf_counter()
        self._packages = package_versions()  # looked up once, not at every summary rewrite
        epoch = time.time()
        self._tlogs = [TlogWriter(self.dir / f"vehicle{i}.tlog", i + 1, epoch) for i in range(n)]
        self._csv = CsvLog(self.dir / "log.csv")
        self._events = WholeWrites(self.dir / "events.log")
        self._stage: str | None = None
        self._acc = MetricsAccumulator(n, obstacles)
        self._sim_time = 0.0
        self._formation_start: float | None = None
        self._dropped: list[tuple[int, float]] = []
        self._next_summary = _SUMMARY_EVERY_S
        self._raw = bool(raw_tlog)
        self._closed = False
        self.vehicle_params: list[dict[str, Any]] = []  # set by the runner: the parameters flown
        self.status = RunStatus.RUNNING
        self.error = ""
        self.tau_substep_limit_hits = 0  # set by the runner: guidance ticks cut to max_tau_substeps
        # set by the runner with faults: each injected fault as it happens, the channels' counts
        self.faults: list[dict[str, Any]] = []
        self.fault_packets: Callable[[], list[dict[str, Any]]] | None = None
        self.write_summary()

    # ------------------------------------------------------------------ records
    def event(self, text: str) -> None:
        self._events.write((text + "\n").encode("utf-8"))  # whole lines, one write each

    def dropped(self, vehicle: int, time_s: float) -> None:
        self._dropped.append((vehicle, time_s))

    def wire(self, vehicle: int, frame: bytes, sent: bool) -> None:
        """A frame to or from ``vehicle`` as it went over the wire (raw tlogs only; written at the next
        sample)."""
        if self._raw and not self._closed:
            self._tlogs[vehicle].write_frame(time.time(), frame)

    def sample(self, time_s: float, stage: str, tels: Sequence[Telemetry | None],
               setpoints: Sequence[Setpoint | None],
               ticks: dict[int, TickSample] | None = None, t_formation: float | None = None) -> None:
        """One log instant: a row per vehicle with telemetry, its tlog frames; ``ticks`` (guidance
        terms by vehicle) and ``t_formation`` (seconds since the formation phase started) only at
        guidance ticks, which also feed the metrics."""
        if self._closed:
            raise LogError("the log is closed")
        if len(tels) != self.n or len(setpoints) != self.n:
            raise LogError(f"expected {self.n} telemetry and setpoint entries")
        self._sim_time = time_s
        t_form: float | None = None
        checkpoint = time_s >= self._next_summary or stage != self._stage
        if ticks is not None:
            t_form = time_s if t_formation is None else t_formation
            if self._formation_start is None:
                self._formation_start = time_s - t_form
                checkpoint = True
            present = [t for t in (tels[i] for i in ticks) if t is not None]
            self._acc.tick(t_form, list(ticks.values()), present)
        self._acc.distances(time_s, tels, t_form)
        self._acc.obstacle_distances(time_s, tels)
        for i, (tel, sp) in enumerate(zip(tels, setpoints, strict=True)):
            if tel is None:
                continue
            tk = ticks.get(i) if ticks is not None else None
            self._csv.row(time_s, t_form, i, stage, tel, sp, tk)
            if not self._raw:
                self._tlogs[i].record(time_s, tel, sp, tk)
        self._csv.flush()
        for w in self._tlogs:
            w.flush()
        if checkpoint:  # every ~10 s, at each new stage and when the formation phase starts
            self._stage = stage
            self._next_summary = time_s + _SUMMARY_EVERY_S
            self.write_summary()

    # ------------------------------------------------------------------ summary
    @property
    def wall_time_s(self) -> float:
        return time.perf_counter() - self._wall0

    def metrics(self) -> Metrics:
        return self._acc.result(self._window)

    def summary(self) -> dict[str, Any]:
        wall = self.wall_time_s
        fs = self._formation_start
        out: dict[str, Any] = dict(self._header)
        out.update({
            "status": self.status.value,
            "complete": self.status is RunStatus.COMPLETE,
            "error": self.error or None,
            "packages": dict(self._packages),
            "sim_time_s": self._sim_time,
            "wall_time_s": wall,
            "real_time_factor": self._sim_time / wall if wall > 0 else None,
            "formation_start_s": fs,
            "formation_time_s": (self._sim_time - fs) if fs is not None else 0.0,
            "metrics": self.metrics().to_dict(self._window),
            "dropped": [list(d) for d in self._dropped],
            "tau_substep_limit_hits": self.tau_substep_limit_hits,
            "faults": list(self.faults),
            "fault_packets": self.fault_packets() if self.fault_packets is not None else None,
            "vehicle_params": self.vehicle_params,
            "tlog": ("raw: the MAVLink frames sent and received, as they went over the wire" if self._raw
                     else "encoded: each log sample's telemetry, setpoint and guidance terms as MAVLink "
                          "frames (no wire in-process)"),
            "files": sorted(["log.csv", "events.log", "summary.json",
                             *(w.path.name for w in self._tlogs)]),
        })
        return ordered_summary(out)

    def write_summary(self) -> None:
        """Write ``summary.json`` durably: a temporary file, fsynced, renamed over the old one (never a
        half-written summary, even if the process is killed), and the directory fsynced."""
        write_summary(self.dir, self.summary())

    def close(self, status: RunStatus, error: str = "") -> dict[str, Any]:
        """Final summary (``complete`` only for :attr:`RunStatus.COMPLETE`) and close every file."""
        if self._closed:
            return json.loads((self.dir / "summary.json").read_text(encoding="utf-8"))
        self.status, self.error = status, error
        for w in self._tlogs:
            w.close()
        self._csv.close()
        self._events.close()
        self._closed = True
        self.write_summary()
        return self.summary()

    def __enter__(self) -> FlightLog:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        if exc_type is None:
            self.close(RunStatus.COMPLETE)
        elif issubclass(exc_type, KeyboardInterrupt):
            self.close(RunStatus.INTERRUPTED, "interrupted (Ctrl-C)")
        else:
            self.close(RunStatus.FAILED, f"{exc_type.__name__}: {exc}")
