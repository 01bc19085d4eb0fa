"""``dngvf`` command line: one subcommand per job; each command module registers itself."""

from __future__ import annotations

import argparse
import errno
import importlib
import socket
import sys
from collections.abc import Sequence

from autopilot.errors import AutopilotError
from guidance.errors import GuidanceError
from missions.compare import CompareError
from missions.config.toml import ConfigError
from missions.errors import CommandLineError
from missions.logs import RunDirExistsError
from missions.runner import RunnerError
from missions.sweep.results import StudyDirError
from sim.errors import SimError

# modules that expose ``register(subparsers)``; each adds one subcommand whose handler is
# stored as ``func`` and returns the process exit code
COMMAND_MODULES = [
    "missions.cli.demo",
    "missions.cli.kinematic",
    "missions.cli.ablation",
    "missions.cli.plan",
    "missions.cli.sim",
    "missions.cli.run",
    "missions.cli.compare",
    "missions.cli.paper",
    "missions.cli.sweep",
]


# The project's own input errors: a bad mission file or option, a run directory that exists, a result
# directory that is not one; each message names the input. They end with one line and exit status 1.
USER_ERRORS: tuple[type[Exception], ...] = (
    CommandLineError, ConfigError, RunnerError, RunDirExistsError, CompareError, StudyDirError,
    GuidanceError, AutopilotError, SimError,
)
# OSErrors about a path or address the user gave (the message names it); any other OSError is not
# the user's to fix from a message and shows its traceback.
USER_OS_ERRORS: tuple[type[OSError], ...] = (
    FileNotFoundError, FileExistsError, IsADirectoryError, NotADirectoryError, PermissionError,
    socket.gaierror,  # a host name that does not resolve
)
_USER_ERRNOS = frozenset({errno.EADDRINUSE, errno.EADDRNOTAVAIL})  # a port in use, an address not ours


def is_user_error(exc: BaseException) -> bool:
    """Whether ``exc`` is the user's input refused (one line) rather than a bug (a traceback)."""
    if isinstance(exc, USER_ERRORS + USER_OS_ERRORS):
        return True
    return isinstance(exc, OSError) and exc.errno in _USER_ERRNOS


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
    except Exception as exc:
        if not is_user_error(exc):
            raise  # a bug: the traceback, and exit status 1 from the interpreter
        print(f"dngvf {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
