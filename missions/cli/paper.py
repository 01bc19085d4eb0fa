"""``dngvf paper``: the paper's flight experiment (Sec. IV.B) on embedded defaults — the 8-VTOL mission
flown under GVF and under DNGVF (in parallel when the machine has two cores), then the comparison
table and figures. Exit status 0 when both flights completed, 3 otherwise, 130 on Ctrl-C, 143 on SIGTERM
(the flights stop as on Ctrl-C: logs kept, summaries ``interrupted``; no comparison)."""

from __future__ import annotations

import argparse
import multiprocessing
import os
import signal
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from missions.cli.compare import compare
from missions.cli.run import (
    DEFAULT_MISSION,
    INCOMPLETE,
    FlightBar,
    add_flight_options,
    interrupted,
    load_with_overrides,
)
from missions.config.flight import FlightMission
from missions.config.kinds import FieldKind
from missions.errors import CommandLineError
from missions.logs import prepare_run_dir
from missions.runner import Terminated, fly, sigterm_interrupts

FIELDS = (FieldKind.GVF, FieldKind.DNGVF)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "paper",
        help="fly the paper's 8-VTOL mission under GVF and DNGVF and compare them",
        description="Sec. IV.B: eight VTOLs take off, transition and fly the Appendix B strip under GVF "
        "and under DNGVF (headless, in-process); then the table of time-averaged errors and the figures "
        "of `dngvf compare`. Runs go to DIR/gvf and DIR/dngvf, figures to DIR/plots.",
    )
    p.add_argument("--mission", default=DEFAULT_MISSION, metavar="MISSION",
                   help=f"mission file or bundled name (default {DEFAULT_MISSION})")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="output directory (default dngvf-paper-<date>-<time>; refused if not empty)")
    add_flight_options(p)
    p.add_argument("--jobs", type=int, metavar="N", help="parallel flights (default: min(2, CPUs))")
    p.set_defaults(func=run_paper)


def _fly(mission: FlightMission, out: Path, quiet: bool = False,
         position: int | None = None) -> dict[str, Any]:
    progress = FlightBar(mission.field.value, quiet=quiet, position=position)
    try:
        return fly(mission, out, progress=progress).summary
    finally:
        progress.close()


_flying: list[bool] = []  # in a pool worker: non-empty while a flight is under way


def _worker_init() -> None:
    """In each pool worker: SIGTERM (forwarded by the parent) stops its flight as Ctrl-C does; an idle
    worker ignores it (the pool's shutdown ends it)."""
    signal.signal(signal.SIGTERM, _worker_sigterm)


def _worker_sigterm(signum: int, frame: object) -> None:
    if _flying:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # once: the logs close undisturbed
        raise Terminated()


def _fly_one(mission: FlightMission, out: Path, quiet: bool, position: int) -> dict[str, Any]:
    """One flight in a pool worker: an interruption ends it with its logs closed, not a traceback."""
    _flying.append(True)
    try:
        return _fly(mission, out, quiet, position)  # each flight's bar on its own line
    except KeyboardInterrupt:
        return {"status": "interrupted", "complete": False}
    finally:
        _flying.clear()


def run_paper(args: argparse.Namespace) -> int:
    missions = [load_with_overrides(args, f) for f in FIELDS]  # refused here, before anything flies
    out = args.out if args.out is not None else Path(time.strftime("dngvf-paper-%Y%m%d-%H%M%S"))
    prepare_run_dir(out)
    dirs = [out / f.value for f in FIELDS]
    jobs = args.jobs if args.jobs is not None else min(len(FIELDS), os.cpu_count() or 1)
    if jobs < 1:
        raise CommandLineError(f"--jobs must be >= 1, got {jobs}")
    print(f"flying {missions[0].name}: {missions[0].vehicles} vehicles, {missions[0].duration_s:g} s of "
          f"formation, {' and '.join(f.value.upper() for f in FIELDS)} → {out}", file=sys.stderr)
    try:
        with sigterm_interrupts():
            if jobs == 1:  # an interruption stops here: the next flight is not started
                summaries = [_fly(m, d, args.quiet) for m, d in zip(missions, dirs, strict=True)]
            else:
                # fresh interpreters: each flight owns its JSBSim instances and its core
                ctx = multiprocessing.get_context("spawn")
                with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_worker_init) as pool:
                    futs = [pool.submit(_fly_one, m, d, args.quiet, i)
                            for i, (m, d) in enumerate(zip(missions, dirs, strict=True))]
                    try:
                        summaries = [f.result() for f in futs]
                    except Terminated:  # Ctrl-C reaches the workers from the terminal; SIGTERM does not
                        for proc in multiprocessing.active_children():
                            proc.terminate()  # SIGTERM: each worker closes its logs and returns
                        raise
    except KeyboardInterrupt as exc:
        return interrupted(exc, f"logs kept in {out} (summaries marked incomplete)")
    compare(dirs, plots=out / "plots", json_path=out / "comparison.json")
    if not all(s.get("complete") for s in summaries):
        return INCOMPLETE
    return 0
