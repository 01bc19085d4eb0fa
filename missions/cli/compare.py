"""``dngvf compare``: the time-averaged errors of flight runs side by side (like Table I), figures in
the style of Figs. 19–21, JSON."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from missions.compare import check_outputs, format_table, load_run, write_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="compare flight runs: table of time-averaged errors, figures, JSON",
        description="Print avg‖e_s‖, avg|e_c1|, avg|e_c2| (over each run's stated window), max bank, "
        "min airspeed and min inter-vehicle distance per run directory of `dngvf run`.",
    )
    p.add_argument("runs", nargs="+", type=Path, metavar="DIR", help="run directories")
    p.add_argument("--plots", type=Path, metavar="DIR",
                   help="write PNG figures into DIR (refused if they exist there)")
    p.add_argument("--json", type=Path, metavar="PATH",
                   help="write the table as JSON (refused if PATH exists)")
    p.set_defaults(func=run_compare)


def compare(dirs: list[Path], plots: Path | None = None, json_path: Path | None = None) -> int:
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


def run_compare(args: argparse.Namespace) -> int:
    return compare(list(args.runs), args.plots, args.json)
