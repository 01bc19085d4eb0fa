"""``dngvf paper``: the paper's flight experiment (Sec. IV.B) on embedded defaults — the 8-VTOL mission
flown under GVF and under DNGVF (in parallel when the machine has two cores), then the comparison
table and figures. Exit status 0 when both flights completed, 3 otherwise, 130 on Ctrl-C, 143 on SIGTERM
(the flights stop as on Ctrl-C: logs kept, summaries ``interrupted``; no comparison).

With ``--endpoint udp://HOST:PORT`` the two fields fly over MAVLink (PX4 SITL, ``dngvf sim``, real PX4),
one after the other on the same vehicles. Each flight starts only once every vehicle there is heard
disarmed and on the ground (:func:`wait_for_reset`, up to ``--reset-timeout``): after the first flight
the vehicles hold in the air, and the second must start as the first did, so PX4 SITL is restarted
between the two (``start.sh N`` again; ``bench/bench_px4_paper.py`` does it), or real vehicles are
landed and disarmed (they then start from where they landed). ``docs/px4.md``."""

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

from autopilot.modes import LandedState
from autopilot.validation import is_positive_number
from missions.cli.compare import compare
from missions.cli.run import (
    DEFAULT_MISSION,
    INCOMPLETE,
    PARTIAL,
    FlightBar,
    add_flight_options,
    interrupted,
    load_with_overrides,
    refuse_bad_endpoint,
)
from missions.config.flight import FlightMission
from missions.config.kinds import FieldKind
from missions.errors import CommandLineError
from missions.link.base import Link
from missions.logs import RunStatus, prepare_run_dir
from missions.runner import Terminated, fly, make_link, sigterm_interrupts

FIELDS = (FieldKind.GVF, FieldKind.DNGVF)
RESET_TIMEOUT_S = 600.0  # --reset-timeout: wall seconds for a PX4 SITL restart (or a landing) to be done
# PX4 SITL sends HEARTBEAT ≈ 0.3 s and positions ≈ 2.6 s after it starts (measured, 1x; 8 instances on
# 2 cores: all 8 within 4 s): the wait is announced only when it lasts longer than a start-up
TELL_AFTER_S = 10.0


class VehiclesNotReset(RuntimeError):
    """The vehicles at the endpoint were not all heard disarmed on the ground in time."""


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
    p.add_argument("--jobs", type=int, metavar="N",
                   help="parallel flights (default: min(2, CPUs); 1 with --endpoint)")
    p.add_argument("--endpoint", metavar="URL",
                   help="fly over MAVLink, udp://HOST:PORT with vehicle i on PORT + i (PX4 SITL, dngvf sim): "
                   "the fields fly one after the other on the same vehicles, each flight once they are "
                   "all disarmed on the ground (restart PX4 SITL between them)")
    p.add_argument("--connect-timeout", type=float, metavar="S",
                   help="with --endpoint: seconds (link time) to wait for every vehicle's first HEARTBEAT "
                   "and position in a flight (default 30)")
    p.add_argument("--reset-timeout", type=float, default=RESET_TIMEOUT_S, metavar="S",
                   help="with --endpoint: wall seconds to wait before each flight for every vehicle to be "
                   f"heard disarmed on the ground (default {RESET_TIMEOUT_S:g})")
    p.set_defaults(func=run_paper)


def _fly(mission: FlightMission, out: Path, quiet: bool = False,
         position: int | None = None) -> dict[str, Any]:
    progress = FlightBar(mission.field.value, quiet=quiet, position=position)
    try:
        return fly(mission, out, progress=progress).summary
    finally:
        progress.close()


def _ready(link: Link, i: int) -> bool:
    """Vehicle ``i`` heard lately (HEARTBEAT and position), disarmed, on the ground."""
    t = link.telemetry(i)
    return (link.heard(i) and not link.is_stale(i) and t is not None and not t.armed
            and t.landed_state is LandedState.ON_GROUND)


def wait_for_reset(mission: FlightMission, endpoint: str, *, timeout_s: float = RESET_TIMEOUT_S,
                   poll_s: float = 0.5) -> float:
    """Wait until every one of ``mission``'s vehicles at ``endpoint`` is heard disarmed and on the
    ground (a fresh PX4 SITL, or a vehicle landed and disarmed), for at most ``timeout_s`` wall seconds;
    the wall seconds waited. Says on stderr what it waits for when that is not so within
    :data:`TELL_AFTER_S` (also with ``--quiet``: the user may have to act), and how long it took.
    Raises :class:`VehiclesNotReset` naming the vehicles that were not (ports released either way)."""
    link = make_link(mission, endpoint)
    try:
        t0 = time.monotonic()
        told = False
        while True:
            waiting = [i for i in range(link.n) if not _ready(link, i)]
            waited = time.monotonic() - t0
            if not waiting:
                if told:
                    print(f"all {link.n} vehicles disarmed on the ground after {waited:.0f} s",
                          file=sys.stderr)
                return waited
            if waited >= timeout_s:
                raise VehiclesNotReset(
                    f"vehicles {waiting} on {link.describe()} were not heard disarmed on the ground within "
                    f"{timeout_s:g} s; each flight starts from the ground (PX4 SITL: start it, or restart "
                    f"it, start.sh {link.n}; real vehicles: land and disarm them)")
            if not told and waited >= TELL_AFTER_S:
                print(f"waiting up to {timeout_s:g} s for vehicles {waiting} on {link.describe()} to be "
                      f"heard disarmed on the ground (each flight starts from the ground: restart PX4 "
                      f"SITL, start.sh {link.n}, or land and disarm the vehicles)", file=sys.stderr)
                told = True
            link.advance(poll_s)  # link time: the vehicles' (poll_s / their speed of wall time)
    finally:
        link.close()


def fly_over_endpoint(mission: FlightMission, out: Path, endpoint: str, *,
                      connect_timeout_s: float | None = None, reset_timeout_s: float = RESET_TIMEOUT_S,
                      quiet: bool = False) -> dict[str, Any]:
    """One field's flight into ``out`` against ``endpoint``, once its vehicles are reset
    (:func:`wait_for_reset`); its summary."""
    wait_for_reset(mission, endpoint, timeout_s=reset_timeout_s)
    progress = FlightBar(mission.field.value, quiet=quiet)
    try:
        return fly(mission, out, endpoint=endpoint, progress=progress,
                   connect_timeout_s=connect_timeout_s).summary
    finally:
        progress.close()


def compare_fields(out: Path, dirs: list[Path]) -> None:
    """The comparison of the flights in ``dirs``: the table on stdout, ``out/plots`` and
    ``out/comparison.json``."""
    compare(dirs, plots=out / "plots", json_path=out / "comparison.json")


def unflown(summaries: list[dict[str, Any]], dirs: list[Path]) -> list[Path]:
    """The run directories whose flight never reached the formation phase (nothing to compare)."""
    return [d for s, d in zip(summaries, dirs, strict=True) if s.get("formation_start_s") is None]


def check_endpoint(args: argparse.Namespace, mission: FlightMission) -> None:
    """``--endpoint`` and its companions, refused (one ``CommandLineError``) before anything flies."""
    if args.endpoint is None:
        for flag, value, default in (("--connect-timeout", args.connect_timeout, None),
                                     ("--reset-timeout", args.reset_timeout, RESET_TIMEOUT_S)):
            if value != default:
                raise CommandLineError(f"{flag} applies with --endpoint only")
        return
    refuse_bad_endpoint(args, mission)
    if args.jobs is not None and args.jobs != 1:
        raise CommandLineError(f"--endpoint flies the fields one after the other on the same vehicles: "
                               f"--jobs must be 1, got {args.jobs}")
    if not is_positive_number(args.reset_timeout):
        raise CommandLineError(f"--reset-timeout must be > 0, got {args.reset_timeout}")
    if args.connect_timeout is not None and not is_positive_number(args.connect_timeout):
        raise CommandLineError(f"--connect-timeout must be > 0, got {args.connect_timeout}")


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


def _fly_in_turn(args: argparse.Namespace, missions: list[FlightMission],
                 dirs: list[Path]) -> list[dict[str, Any]]:
    """The fields one after the other against ``args.endpoint``; a flight whose vehicles were not
    reset is not flown (the message on stderr), nor any after it."""
    summaries: list[dict[str, Any]] = []
    for k, (m, d) in enumerate(zip(missions, dirs, strict=True)):
        if k:
            print(f"{missions[k - 1].field.value.upper()} flown ({summaries[-1].get('status')}); "
                  f"{m.field.value.upper()} next, on vehicles reset as for the first", file=sys.stderr)
        try:
            summaries.append(fly_over_endpoint(m, d, args.endpoint, connect_timeout_s=args.connect_timeout,
                                               reset_timeout_s=args.reset_timeout, quiet=args.quiet))
        except VehiclesNotReset as exc:
            print(f"dngvf paper: {m.field.value.upper()} not flown: {exc}", file=sys.stderr)
            summaries.append({"status": "not flown", "complete": False})
            break
    return summaries


def run_paper(args: argparse.Namespace) -> int:
    missions = [load_with_overrides(args, f) for f in FIELDS]  # refused here, before anything flies
    check_endpoint(args, missions[0])
    out = args.out if args.out is not None else Path(time.strftime("dngvf-paper-%Y%m%d-%H%M%S"))
    prepare_run_dir(out)
    dirs = [out / f.value for f in FIELDS]
    jobs = 1 if args.endpoint is not None else (
        args.jobs if args.jobs is not None else min(len(FIELDS), os.cpu_count() or 1))
    if jobs < 1:
        raise CommandLineError(f"--jobs must be >= 1, got {jobs}")
    where = f"over {args.endpoint}, one after the other" if args.endpoint else "in-process"
    print(f"flying {missions[0].name}: {missions[0].vehicles} vehicles, {missions[0].duration_s:g} s of "
          f"formation, {' and '.join(f.value.upper() for f in FIELDS)} {where} → {out}", file=sys.stderr)
    try:
        with sigterm_interrupts():
            if args.endpoint is not None:
                summaries = _fly_in_turn(args, missions, dirs)
                if any(s.get("status") == "not flown" for s in summaries):
                    return INCOMPLETE  # no comparison without both flights
                if none := unflown(summaries, dirs):
                    print(f"dngvf paper: no comparison: {', '.join(map(str, none))} never reached the "
                          "formation phase (events.log says why)", file=sys.stderr)
                    return INCOMPLETE
            elif jobs == 1:  # an interruption stops here: the next flight is not started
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
    compare_fields(out, dirs)
    statuses = {s.get("status") for s in summaries}
    if statuses <= {RunStatus.COMPLETE.value}:
        return 0
    # both flown to their end, one without every vehicle: as dngvf run says it (exit 4)
    return PARTIAL if statuses <= {RunStatus.COMPLETE.value, RunStatus.PARTIAL.value} else INCOMPLETE
