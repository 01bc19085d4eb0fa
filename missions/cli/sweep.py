"""``dngvf sweep STUDY.toml --out DIR``: run a study (a base mission and axes, docs/sweeps.md), each cell a
Ray task, on a local Ray runtime or the cluster at ``--address``.

Exit status: 0 when every cell finished without failing, 3 when some failed (each recorded with its
error in DIR/results.csv), 1 on bad input (nothing runs), 130 on Ctrl-C and 143 on SIGTERM (the
finished cells kept; the same command finishes the rest).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from missions.cli.options import int_in
from missions.cli.run import INCOMPLETE, interrupted
from missions.errors import CommandLineError
from missions.sweep.study import load_study


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a study (parameter sweep, Monte-Carlo) of missions as Ray tasks, locally or on a cluster",
        description="Run every cell of STUDY.toml (the Cartesian product of its [axes] over its base "
        "mission) headless, each as a Ray task, and gather the results into DIR: results.csv, "
        "results.parquet (with pyarrow), each cell's logs in DIR/cells/<cell>/. Finished cells in DIR "
        "are skipped; a DIR holding another study is refused.",
    )
    p.add_argument("study", type=Path, metavar="STUDY.toml", help="study file (docs/sweeps.md)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="study directory (created, or resumed)")
    p.add_argument("--address", metavar="auto|ray://HOST:PORT",
                   help="run on this Ray cluster (default: a local Ray runtime for the study)")
    p.add_argument("--workers", type=int_in(1, 100_000), metavar="N",
                   help="cells at once: the local runtime's CPUs (default: all), or a cap on the cluster")
    p.add_argument("--retry-failed", action="store_true", help="run the failed cells in DIR again too")
    p.add_argument("--quiet", action="store_true", help="no progress bar (it shows on a terminal only)")
    p.set_defaults(func=run_sweep)


def _check_address(address: str | None) -> None:
    if address is None or address == "auto":
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not address.startswith("ray://") or not sep or not host or not port.isdigit():
        raise CommandLineError(f"--address must be auto or ray://HOST:PORT, got {address!r}")


def run_sweep(args: argparse.Namespace) -> int:
    _check_address(args.address)
    study = load_study(args.study)  # every cell checked here, before Ray starts
    from missions.sweep.run import run_study  # Ray only once the study is good

    if not args.quiet:
        print(f"{study.name}: {len(study.cells)} cells ({study.kind.value}, base {study.base}) -> {args.out}",
              file=sys.stderr)
    try:
        rep = run_study(study, args.out, address=args.address, workers=args.workers,
                        retry_failed=args.retry_failed, quiet=args.quiet)
    except KeyboardInterrupt as exc:
        return interrupted(exc, f"finished cells kept in {args.out}; the same command runs the rest")
    print(f"{study.name}: {rep.total} cells: {rep.skipped} finished before, {rep.ran} run now, "
          f"{rep.failed} failed; results in {rep.out / 'results.csv'}")
    return INCOMPLETE if rep.failed else 0
