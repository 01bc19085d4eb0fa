"""Run a study's cells as Ray tasks and gather their results into the study directory.

Without an address a local Ray runtime is started for the study (``workers`` CPUs, no dashboard, the
workers' output kept off this terminal) and shut down after it; with one (``auto``, ``ray://HOST:PORT``)
the cluster there is used. A runtime already initialised by the caller (a test's, a notebook's) is used
as it is and left running. Each cell's :class:`~missions.sweep.cells.CellTask` carries its mission;
each result is written into the directory as it arrives (:meth:`StudyDir.write_cell`), so Ctrl-C or
SIGTERM (which cancel the tasks still out) leave every finished cell in place, and the next run of the
same study skips them.
"""

from __future__ import annotations

import logging
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from missions.errors import CommandLineError
from missions.progress import bar
from missions.runner import sigterm_interrupts
from missions.sweep.cells import CellResult, CellStatus, CellTask, dngvf_version, metric_names, run_cell
from missions.sweep.results import StudyDir
from missions.sweep.study import Cell, Study

__all__ = ["StudyReport", "cell_record", "manifest", "ray_runtime", "run_study", "tasks"]

#: seconds between rewrites of results.csv while cells arrive (always rewritten at the end)
TABLE_EVERY_S = 2.0


@dataclass(frozen=True)
class StudyReport:
    """What a run of a study did: cells in the study, skipped (finished before), run now, and failed
    (the study's cells whose recorded result is a failure, whenever they ran)."""

    out: Path
    total: int
    skipped: int
    ran: int
    failed: int
    interrupted: bool = False

    @property
    def missing(self) -> int:
        """Cells neither finished before nor now (an interrupted study's)."""
        return self.total - self.skipped - self.ran


def manifest(study: Study) -> dict[str, Any]:
    """The study as ``study.json`` holds it (its identity is ``digest``)."""
    return {
        "format": 1, "name": study.name, "description": study.description, "digest": study.digest,
        "kind": study.kind.value, "study_file": str(study.path), "base": str(study.base),
        "repeat": study.repeat, "dngvf": dngvf_version(),
        "axes": [{"key": a.key, "mission_key": a.mission_key, "values": list(a.values)} for a in study.axes],
        "columns": list(study.columns), "metrics": list(metric_names(study.kind)),
        "cells": [{"id": c.id, "index": c.index, "values": [list(kv) for kv in c.values], "repeat": c.repeat,
                   "field": c.field, "seed": c.seed} for c in study.cells],
    }


def tasks(study: Study, cells: Sequence[Cell] | None = None) -> list[CellTask]:
    """The Ray tasks' arguments of ``cells`` (all the study's by default)."""
    version = dngvf_version()
    chosen = study.cells if cells is None else cells
    return [CellTask(c, study.kind, str(study.base), version) for c in chosen]


def cell_record(cell: Cell, res: CellResult) -> dict[str, Any]:
    """A cell's ``result.json``: where it sits in the study and how it ended (the files beside it)."""
    return {"cell": cell.id, "index": cell.index, "repeat": cell.repeat,
            "values": [list(kv) for kv in cell.values], "field": cell.field, "seed": cell.seed,
            "status": res.status.value, "error": res.error, "sim_time_s": res.sim_time_s,
            "wall_time_s": res.wall_time_s, "metrics": dict(res.metrics), "host": res.host,
            "files": [name for name, _ in res.files]}


@contextmanager
def ray_runtime(address: str | None = None, workers: int | None = None) -> Iterator[float]:
    """A Ray runtime for the study; yields the CPUs it has. The caller's runtime when one is initialised
    (left running), else a local one of ``workers`` CPUs (all the machine's by default), or the cluster
    at ``address``; the runtime this starts or joins is shut down on the way out."""
    import ray

    if ray.is_initialized():
        yield float(ray.cluster_resources().get("CPU", 1.0))
        return
    # the workers' output stays off this terminal (their cells' logs come back as files); Ray's own
    # INFO lines ("Started a local Ray instance") too
    common: dict[str, Any] = {"log_to_driver": False, "logging_level": logging.WARNING}
    if address is None:
        # address="local": a new runtime of our own, even where a `ray start` cluster runs on this
        # machine (plain ray.init() would join that one, and refuse num_cpus)
        ray.init(address="local", num_cpus=workers, include_dashboard=False, **common)
    else:
        try:
            ray.init(address=address, **common)
        except (ConnectionError, RuntimeError, TimeoutError) as exc:  # no cluster there: the user's to fix
            raise CommandLineError(f"--address {address}: cannot join a Ray cluster there ({exc})") from exc
    try:
        yield float(ray.cluster_resources().get("CPU", 1.0))
    finally:
        ray.shutdown()


def _progress_text(done: int, running: int, failed: int) -> str:
    return f"{done} done, {running} running, {failed} failed"


def run_study(study: Study, out: Path | str, *, address: str | None = None, workers: int | None = None,
              retry_failed: bool = False, quiet: bool = False,
              on_result: Callable[[Cell, CellResult], None] | None = None) -> StudyReport:
    """Run the cells of ``study`` not finished in ``out`` (the failed ones too with ``retry_failed``) as
    Ray tasks, writing each result as it arrives; ``results.csv`` is rewritten on the way and at the
    end. Ctrl-C / SIGTERM cancel the tasks still out and re-raise once the directory is consistent."""
    d = StudyDir.open(out, manifest(study))

    def finished(c: Cell) -> bool:
        r = d.results.get(c.id)
        return r is not None and not (retry_failed and r.get("status") == CellStatus.FAILED.value)

    todo = [c for c in study.cells if not finished(c)]
    skipped = len(study.cells) - len(todo)
    if not quiet and skipped:
        print(f"{study.name}: {skipped} of {len(study.cells)} cells finished in {d.path}, skipped",
              file=sys.stderr)
    ran = failed = 0
    if not todo:
        d.write_tables()
        return StudyReport(d.path, len(study.cells), skipped, 0, _failed(study, d))
    interrupted = False
    with ray_runtime(address, workers) as cpus, sigterm_interrupts():
        import ray

        remote = ray.remote(num_cpus=1, max_retries=1)(run_cell)  # one retry: a worker lost, not a bug
        # the cells that can run at once: the runtime's CPUs (a local one has `workers`); on a cluster
        # `workers` caps them. Twice that many are out, so a CPU that frees finds its next cell queued.
        capped = address is not None and workers is not None
        slots = workers if capped and workers is not None else max(1, int(cpus))
        in_flight = slots if capped else 2 * slots
        queue = deque(tasks(study, todo))
        pending: dict[Any, CellTask] = {}
        progress = bar(study.name, len(todo), unit=" cells", quiet=quiet)
        last_table = time.monotonic()
        try:
            while queue or pending:
                while queue and len(pending) < in_flight:
                    t = queue.popleft()
                    pending[remote.remote(t)] = t
                progress.set_postfix_str(_progress_text(ran, min(len(pending), slots), failed))
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
                for ref in ready:
                    t = pending.pop(ref)
                    try:
                        res: CellResult = ray.get(ref)
                    except Exception as exc:  # the task itself failed (a worker lost twice, a bad pickle)
                        res = CellResult.failed(t.cell.id, f"{type(exc).__name__}: {exc}")
                    d.write_cell(t.cell.id, cell_record(t.cell, res), res.files)
                    ran += 1
                    failed += res.status is CellStatus.FAILED
                    if on_result is not None:
                        on_result(t.cell, res)
                    progress.update(1)
                if ready and time.monotonic() - last_table > TABLE_EVERY_S:
                    d.write_tables()
                    last_table = time.monotonic()
        except KeyboardInterrupt:
            interrupted = True
            # the cells still out are dropped: the queued ones never start, the running ones get a
            # KeyboardInterrupt (a flight closes its logs). Not force=True: killing the worker of a task
            # that completes meanwhile trips a check in Ray 2.61's task manager and aborts this process.
            for ref in pending:
                try:
                    ray.cancel(ref)
                except Exception:  # a task that finished meanwhile; cancelling it is moot
                    pass
            raise
        finally:
            progress.set_postfix_str(_progress_text(ran, 0, failed))
            progress.close()
            d.write_tables()
            if interrupted and not quiet:
                print(f"{study.name}: interrupted; {skipped + ran} of {len(study.cells)} cells finished in "
                      f"{d.path} (a re-run finishes the rest)", file=sys.stderr)
    return StudyReport(d.path, len(study.cells), skipped, ran, _failed(study, d))


def _failed(study: Study, d: StudyDir) -> int:
    failed = CellStatus.FAILED.value
    return sum(1 for c in study.cells if (d.results.get(c.id) or {}).get("status") == failed)
