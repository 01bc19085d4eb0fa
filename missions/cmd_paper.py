"""``dngvf paper``: the paper's flight experiment (Sec. IV.B) on embedded defaults — the 8-VTOL mission
flown under GVF and under DNGVF (in parallel when the machine has two cores), then the comparison
table and figures. Exit status 0 when both flights completed, 3 otherwise, 130 on Ctrl-C."""

from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from .cmd_compare import compare
from .cmd_run import (
    DEFAULT_MISSION,
    INCOMPLETE,
    INTERRUPTED,
    ProgressBar,
    add_flight_options,
    load_with_overrides,
)
from .config import FieldKind
from .flight_config import FlightMission
from .logs import prepare_run_dir
from .runner import fly

FIELDS = (FieldKind.GVF, FieldKind.DNGVF)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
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


def _fly_one(mission: FlightMission, out: Path) -> dict[str, Any]:
    try:
        return fly(mission, out, progress=ProgressBar(mission.field.value, sys.stderr)).summary
    except KeyboardInterrupt:
        return {"status": "interrupted", "complete": False}


def run_paper(args: argparse.Namespace) -> int:
    missions = [load_with_overrides(args, f) for f in FIELDS]  # refused here, before anything flies
    out = args.out if args.out is not None else Path(time.strftime("dngvf-paper-%Y%m%d-%H%M%S"))
    prepare_run_dir(out)
    dirs = [out / f.value for f in FIELDS]
    jobs = args.jobs if args.jobs is not None else min(len(FIELDS), os.cpu_count() or 1)
    if jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {jobs}")
    print(f"flying {missions[0].name}: {missions[0].vehicles} vehicles, {missions[0].duration_s:g} s of "
          f"formation, {' and '.join(f.value.upper() for f in FIELDS)} → {out}", file=sys.stderr)
    try:
        if jobs == 1:
            summaries = [_fly_one(m, d) for m, d in zip(missions, dirs, strict=True)]
        else:
            # fresh interpreters: each flight owns its JSBSim instances and its core
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
                futs = [pool.submit(_fly_one, m, d) for m, d in zip(missions, dirs, strict=True)]
                summaries = [f.result() for f in futs]
    except KeyboardInterrupt:
        print(f"\ninterrupted: logs kept in {out} (summaries marked incomplete)", file=sys.stderr)
        return INTERRUPTED
    compare(dirs, plots=out / "plots", json_path=out / "comparison.json")
    if not all(s.get("complete") for s in summaries):
        return INCOMPLETE
    return 0
