"""``dngvf run``: fly a flight mission (take-off → transition → formation) and log it into a directory.

Headless and in-process by default (a lockstep JSBSim world, as fast as the machine allows); with
``--endpoint udp://HOST:PORT`` the same mission flies whatever serves PX4's API ports there
(``dngvf sim`` or PX4 SITL). Exit status: 0 when the mission completed, 1 on bad input, 3 when it
ended without its vehicles, 130 on Ctrl-C and 143 (128 + SIGTERM) on SIGTERM (either way the logs are
kept and flushed, the summary marked ``interrupted``).
"""

from __future__ import annotations

import argparse
import socket
import sys
from pathlib import Path
from typing import TextIO

from autopilot.validation import is_positive_number
from missions.cli.options import wind_ned
from missions.client import Stage
from missions.config.flight import FlightConfigError, FlightMission, load_flight, resolve_mission
from missions.config.kinds import FieldKind
from missions.errors import CommandLineError
from missions.logs import RunStatus, prepare_run_dir
from missions.progress import bar
from missions.runner import (
    Progress,
    RunResult,
    Terminated,
    endpoint_ports,
    fly,
    parse_endpoint,
    plan_flight,
    sigterm_interrupts,
)

# exit statuses of a flight (docs/missions.md): 0 complete; PARTIAL flown to its end without every
# vehicle; INCOMPLETE ended early (no vehicle left, an error); 130 / 143 interrupted
INCOMPLETE = 3
PARTIAL = 4
INTERRUPTED = 130  # Ctrl-C (128 + SIGINT)
TERMINATED = 143  # SIGTERM (128 + SIGTERM): stopped as on Ctrl-C, told apart by the shell
DEFAULT_MISSION = "sitl_8vtol"


class FlightBar:
    """A runner ``progress`` callback drawing a tqdm bar (see :mod:`missions.progress`): the share of
    formation flight flown, the stage and the flight time."""

    def __init__(self, label: str, *, quiet: bool = False, position: int | None = None) -> None:
        self._bar = bar(label, 100.0, quiet=quiet, position=position)  # position: its line among bars

    def __call__(self, p: Progress) -> None:
        self._bar.set_postfix_str(f"{p.stage.value} t = {p.time_s:.1f} s", refresh=False)
        self._bar.update(100.0 * p.formation_fraction - self._bar.n)
        if p.stage is Stage.DONE:
            self._bar.close()

    def close(self) -> None:
        self._bar.close()


def add_flight_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--duration", type=float, metavar="S", help="seconds of formation flight")
    p.add_argument("--vehicles", type=int, metavar="N", help="fly the mission's first N vehicles")
    p.add_argument("--seed", type=int, metavar="S", help="simulation seed (turbulence)")
    p.add_argument("--wind", type=wind_ned, metavar="N,E,D",
                   help="steady wind (air-mass velocity, NED, m/s), e.g. 3,0,0; in-process only")
    p.add_argument("--quiet", action="store_true", help="no progress bars (they show on a terminal only)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="fly a flight mission (take-off, transition, formation) and log it",
        description="Fly MISSION (a TOML file, or the name of a bundled one such as sitl_8vtol) under "
        "FIELD, in-process by default, and write vehicle<i>.tlog, log.csv, events.log and "
        "summary.json into DIR (refused if DIR exists and is not empty).",
    )
    p.add_argument("mission", metavar="MISSION", help="mission file or bundled name (sitl_8vtol)")
    p.add_argument("--field", choices=[f.value for f in FieldKind],
                   help="guiding field (default: the mission's guidance.field)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="run directory to create")
    add_flight_options(p)
    p.add_argument("--endpoint", metavar="URL",
                   help="fly over MAVLink: udp://HOST:PORT, vehicle i on PORT + i (PX4 SITL, dngvf sim)")
    p.add_argument("--connect-timeout", type=float, metavar="S",
                   help="seconds (link time) to wait for every vehicle's first HEARTBEAT and position "
                   "(default 30)")
    p.add_argument("--fault", action="append", metavar="KEY=VALUE",
                   help="inject a fault, as a [faults] key of the mission (repeatable; each replaces the "
                   "file's key): loss=P, loss_burst=L, latency_ms=MS, jitter_ms=MS, duplicate=P, "
                   "outage=V@T0-T1, dropout=V@T, gust=T:N,E,D:S, turbulence=light|moderate|severe, "
                   "sensor_noise=P,V (docs/missions.md, Faults)")
    p.set_defaults(func=run_run)


def load_with_overrides(args: argparse.Namespace, field: FieldKind | None = None) -> FlightMission:
    m = load_flight(resolve_mission(args.mission))
    fld = field if field is not None else (FieldKind(args.field) if getattr(args, "field", None) else None)
    return m.with_overrides(field=fld, vehicles=args.vehicles, duration_s=args.duration, seed=args.seed,
                            wind_ned_m_s=tuple(args.wind) if args.wind else None,
                            faults=getattr(args, "fault", None))


def report(res: RunResult, stream: TextIO | None = None) -> None:
    out = stream if stream is not None else sys.stdout
    s, m = res.summary, res.summary["metrics"]

    def f(x: object, fmt: str) -> str:
        return "—" if x is None else format(x, fmt)

    w = m.get("window_s")
    win = f"{w[0]:.0f}–{w[1]:.0f} s of formation flight" if w else "not reached"
    obst = ""
    if "min_obstacle_distance_m" in m:  # only missions with obstacles report it
        per = ", ".join(f(min(d.values(), default=None), ".2f") for d in m["obstacle_distances_m"])
        obst = f"  min obstacle distance {f(m['min_obstacle_distance_m'], '.2f')} m (per vehicle: {per})\n"
    print(f"{s['mission']} · {s['field'].upper()} · {s['vehicles']} vehicles · {s['status']}\n"
          f"  avg‖e_s‖ {f(m['avg_es'], '.3f')} m   avg|e_c1| {f(m['avg_ec1'], '.4f')}   "
          f"avg|e_c2| {f(m['avg_ec2'], '.4f')}   (window {win})\n"
          f"  max bank {f(m['max_bank_deg'], '.1f')}°   min airspeed {f(m['min_airspeed_m_s'], '.1f')} m/s   "
          f"min separation {f(m['min_separation_m'], '.1f')} m\n{obst}"
          f"  sim {s['sim_time_s']:.1f} s in {s['wall_time_s']:.1f} s wall "
          f"(real-time factor {f(s['real_time_factor'], '.1f')})   logs: {res.out_dir}", file=out)
    if s.get("faults"):  # each also in events.log, with its time
        kinds = dict.fromkeys(f["kind"] for f in s["faults"])
        print(f"  faults: {len(s['faults'])} injected ({', '.join(kinds)}; summary.json faults, "
              f"events.log)", file=out)
    if s.get("error"):
        print(f"  {s['error']}", file=out)


def interrupted(exc: KeyboardInterrupt, what: str) -> int:
    """Report an interruption on stderr; the exit status: 143 for SIGTERM, 130 for Ctrl-C."""
    term = isinstance(exc, Terminated)
    print(f"\ninterrupted{' (SIGTERM)' if term else ''}: {what}", file=sys.stderr)
    return TERMINATED if term else INTERRUPTED


def refuse_bad_endpoint(args: argparse.Namespace, mission: FlightMission) -> None:
    """Refuse ``--endpoint`` (with ``--wind``) before anything flies: a bad URL, too few ports for the
    team, a host that does not resolve, a wind the endpoint's own air would ignore."""
    host, port = parse_endpoint(args.endpoint)
    endpoint_ports(port, mission.vehicles)  # PORT + i for every vehicle
    try:
        socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
    except socket.gaierror as exc:
        raise CommandLineError(f"--endpoint {args.endpoint}: host {host!r} does not resolve "
                               f"({exc.strerror})") from exc
    if args.wind:
        raise CommandLineError("--wind applies to in-process flights only (the endpoint owns its air)")
    flags = {str(f).partition("=")[0].strip() for f in getattr(args, "fault", None) or ()}
    for key in mission.faults.in_process_only:  # gust, turbulence: the endpoint's air is its own
        if key in flags:
            raise CommandLineError(f"--fault {key} applies to in-process flights only (the endpoint owns "
                                   f"its air)")
        raise FlightConfigError(mission.path, f"faults.{key}", "applies to in-process flights only (the "
                                f"endpoint {args.endpoint} owns its air): fly without --endpoint, or "
                                f"without it")


def run_run(args: argparse.Namespace) -> int:
    mission = load_with_overrides(args)  # a bad file is refused here, before anything flies
    if args.endpoint is not None:
        refuse_bad_endpoint(args, mission)
    if args.connect_timeout is not None and not is_positive_number(args.connect_timeout):
        raise CommandLineError(f"--connect-timeout must be > 0, got {args.connect_timeout}")
    # with obstacles: plan first (once: the plan is passed on), refuse an unclear plan (exit 1)
    with bar(f"{mission.name}: planning", None, unit=" iterations",
             quiet=args.quiet or mission.plan is None) as planning:

        def iterated(i: int) -> None:
            planning.update(i - planning.n)

        planned = plan_flight(mission, iterated)
    if planned is not None and not args.quiet:
        r = planned.result
        print(f"planned {len(mission.obstacles)} obstacles: {r.iterations} iterations, min clearance "
              f"{r.initial_min_clearance_m:.2f} -> {r.min_clearance_m:.2f} m (flown strip "
              f"{planned.flown_min_clearance_m:.2f} m), d_safe {r.d_safe:g} m, {r.wall_s:.1f} s",
              file=sys.stderr)
    prepare_run_dir(args.out)
    progress = FlightBar(mission.field.value, quiet=args.quiet)
    try:
        with sigterm_interrupts():
            res = fly(mission, args.out, endpoint=args.endpoint,
                      progress=progress, connect_timeout_s=args.connect_timeout, planned=planned)
    except KeyboardInterrupt as exc:
        return interrupted(exc, f"logs kept in {args.out} (summary marked incomplete)")
    finally:
        progress.close()
    report(res)
    return exit_status(res.status)


def exit_status(status: RunStatus) -> int:
    """The process exit status of a flight that ended with ``status``."""
    return {RunStatus.COMPLETE: 0, RunStatus.PARTIAL: PARTIAL}.get(status, INCOMPLETE)
