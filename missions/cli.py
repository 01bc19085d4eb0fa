"""``dngvf`` command line: one subcommand per job; each command module registers itself."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# modules that expose ``register(subparsers)``; each adds one subcommand whose handler is
# stored as ``func`` and returns the process exit code
COMMAND_MODULES = [
    "missions.cmd_demo",
    "missions.cmd_kinematic",
    "missions.cmd_ablation",
    "missions.cmd_plan",
    "missions.cmd_sim",
    "missions.cmd_run",
    "missions.cmd_compare",
    "missions.cmd_paper",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dngvf",
        description="Decoupled non-uniform guiding vector fields for coordinated UAV path following.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValueError, TypeError, OSError) as exc:
        # user-facing errors (bad files, bad parameters) end with one clear line, not a traceback
        print(f"dngvf {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
