"""``dngvf compare``: the time-averaged errors of flight runs side by side (like Table I), figures in
the style of Figs. 19–21, JSON; or a study directory of ``dngvf sweep``: per metric mean ± std (min,
max) grouped by field and by each axis, box plots."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from missions.compare import (
    CompareError,
    check_outputs,
    check_study_outputs,
    format_study_table,
    format_table,
    is_study_dir,
    load_run,
    load_study,
    write_json,
    write_study_json,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="compare flight runs: table of time-averaged errors, figures, JSON",
        description="Print avg‖e_s‖, avg|e_c1|, avg|e_c2| (over each run's stated window), max bank, "
        "min airspeed and min inter-vehicle distance per run directory of `dngvf run`; for a study "
        "directory of `dngvf sweep`, each metric's mean ± std, min and max grouped by field and by "
        "each axis (--plots: box plots per field and axis value).",
    )
    p.add_argument("runs", nargs="+", type=Path, metavar="DIR",
                   help="run directories, or one study directory")
    p.add_argument("--plots", type=Path, metavar="DIR",
                   help="write PNG figures into DIR (refused if they exist there)")
    p.add_argument("--json", type=Path, metavar="PATH",
                   help="write the table as JSON (refused if PATH exists)")
    p.set_defaults(func=run_compare)


def compare(dirs: list[Path], plots: Path | None = None, json_path: Path | None = None) -> int:
    studies = [d for d in dirs if is_study_dir(d)]
    if studies:
        if len(dirs) > 1:
            raise CompareError(f"{studies[0]}: a study directory is compared on its own (its cells are the "
                               f"runs), got {len(dirs)} directories")
        return compare_study(dirs[0], plots, json_path)
    check_outputs(plots, json_path)  # refused before anything is read or written
    runs = [load_run(d) for d in dirs]
    print(format_table(runs))
    if json_path is not None:
        print(f"wrote {write_json(json_path, runs)}", file=sys.stderr)
    if plots is not None:
        from missions.plots.flight import write_plots  # matplotlib only when figures are asked for

        for p in write_plots(plots, runs):
            print(f"wrote {p}", file=sys.stderr)
    return 0


def compare_study(d: Path, plots: Path | None = None, json_path: Path | None = None) -> int:
    rec = load_study(d)
    check_study_outputs(rec, plots, json_path)  # refused before anything is written
    print(format_study_table(rec))
    if json_path is not None:
        print(f"wrote {write_study_json(json_path, rec)}", file=sys.stderr)
    if plots is not None:
        from missions.sweep.plots import write_box_plots  # matplotlib only when figures are asked for

        for p in write_box_plots(plots, rec):
            print(f"wrote {p}", file=sys.stderr)
    return 0


def run_compare(args: argparse.Namespace) -> int:
    return compare(list(args.runs), args.plots, args.json)
