"""The paper's flight experiment (Sec. IV.B) on PX4 SITL: the 8-VTOL mission flown by PX4's SIH standard
VTOL under GVF, then under DNGVF, PX4 restarted between the two so that both flights start from the
ground as the first did; then `dngvf compare`'s table (avg‖e_s‖, avg|e_c1|, avg|e_c2|, max bank, min
airspeed, ...), figures and JSON, as `dngvf paper` writes them.

    PYTHONPATH=. python bench/bench_px4_paper.py [--vehicles N] [--duration S] [--speed F] [--out DIR]
                                                 [--px4 DIR] [--keep-px4]

Per field: ``start.sh N --speed F --dir TMP`` (the peer build, ``--px4``: default ``$DNGVF_PX4_SITL``
or ``../shared/peers/px4-sitl`` from the repository root) → ``dngvf paper``'s flight over
udp://127.0.0.1:14540 (:func:`missions.cli.paper.fly_over_endpoint`: it waits until the N vehicles are
heard disarmed on the ground, then :func:`missions.runner.fly`) → ``stop.sh`` (always; an instance
that has not exited 10 s later is killed by its process id). Each instance's console log is copied to
``DIR/px4-logs/<field>/``; its ULog (≈ 0.3 MB/s per instance) is deleted with TMP unless ``--keep-px4``.
PX4 runs at ``--speed`` (PX4_SIM_SPEED_FACTOR; the link keeps the vehicles' own clock, whatever their
speed); at 1x a flight takes its simulated time, ≈ 45 s of take-off and transition plus ``--duration``
(400 s by default). Not a test: it only prints. PX4's ports are fixed: nothing else may use 14540..
or run PX4 meanwhile.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from missions.cli.paper import FIELDS, compare_fields, fly_over_endpoint, unflown
from missions.config.flight import FlightMission, load_flight, resolve_mission
from missions.logs import prepare_run_dir
from missions.runner import sigterm_interrupts

ROOT = Path(__file__).resolve().parents[1]
ENDPOINT = "udp://127.0.0.1:14540"


def _peer(arg: Path | None) -> Path:
    env = os.environ.get("DNGVF_PX4_SITL")
    home = arg or (Path(env) if env else ROOT.parent / "shared" / "peers" / "px4-sitl")
    if not (home / "start.sh").is_file() or not (home / "stop.sh").is_file():
        sys.exit(f"bench_px4_paper: no PX4 SITL at {home} (start.sh, stop.sh); pass --px4 DIR")
    return home


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def _start(home: Path, n: int, speed: float, work: Path) -> list[int]:
    r = subprocess.run([str(home / "start.sh"), str(n), "--speed", f"{speed:g}", "--dir", str(work)],
                       capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    pids = [int(w) for w in r.stdout.split() if w.isdigit()]
    if r.returncode != 0 or len(pids) != n:
        raise RuntimeError(f"start.sh {n} failed ({r.returncode}): {r.stdout!r} {r.stderr.strip()!r}")
    return pids


def _stop(home: Path, work: Path, pids: list[int]) -> None:
    subprocess.run([str(home / "stop.sh"), "--dir", str(work)], capture_output=True, timeout=30,
                   stdin=subprocess.DEVNULL)
    deadline = time.monotonic() + 10.0
    while any(_running(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    for p in pids:
        if _running(p):  # only the instances this script started, by their ids
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _fly_field(home: Path, m: FlightMission, d: Path, out: Path, tmp: Path,
               args: argparse.Namespace) -> tuple[str, float, dict[str, Any]]:
    """Start PX4, fly ``m`` into ``d``, stop PX4 (whatever happened), keep its console logs."""
    name = m.field.value
    work = (out / "px4" / name) if args.keep_px4 else tmp / name
    print(f"{name.upper()}: starting {m.vehicles} PX4 SITL instances (speed {args.speed:g}) in {work}",
          file=sys.stderr, flush=True)
    t0 = time.monotonic()
    pids: list[int] = []
    try:
        pids = _start(home, m.vehicles, args.speed, work)
        s = fly_over_endpoint(m, d, ENDPOINT, reset_timeout_s=args.reset_timeout)
    finally:
        _stop(home, work, pids)
        logs = out / "px4-logs" / name
        logs.mkdir(parents=True, exist_ok=True)
        for i in range(m.vehicles):
            src = work / "rootfs" / str(i) / "px4.log"
            if src.is_file():
                shutil.copy(src, logs / f"px4-{i}.log")
    wall = time.monotonic() - t0
    print(f"{name.upper()}: {s.get('status')}, sim {s.get('sim_time_s', 0.0):.1f} s in "
          f"{s.get('wall_time_s', 0.0):.1f} s wall ({wall:.1f} s with PX4's start and stop)",
          file=sys.stderr, flush=True)
    return name, wall, s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vehicles", type=int, default=8, help="PX4 instances and vehicles (1..10, default 8)")
    ap.add_argument("--duration", type=float, default=None,
                    help="seconds of formation flight (default: the mission's 400)")
    ap.add_argument("--speed", type=float, default=1.0, help="PX4_SIM_SPEED_FACTOR (default 1)")
    ap.add_argument("--out", type=Path, help="output directory (default dngvf-px4-paper-<date>-<time>)")
    ap.add_argument("--px4", type=Path, help="the PX4 SITL peer folder (start.sh, stop.sh)")
    ap.add_argument("--keep-px4", action="store_true", help="keep PX4's folders (ULogs) under OUT/px4")
    ap.add_argument("--reset-timeout", type=float, default=120.0,
                    help="wall seconds for the fresh instances to be heard disarmed on the ground")
    args = ap.parse_args()
    if not 1 <= args.vehicles <= 10:
        sys.exit("bench_px4_paper: --vehicles 1..10 (PX4 SITL tells at most 10 instances apart)")
    home = _peer(args.px4)
    out = args.out if args.out is not None else Path(time.strftime("dngvf-px4-paper-%Y%m%d-%H%M%S"))
    base = load_flight(resolve_mission("sitl_8vtol"))
    missions = [base.with_overrides(field=f, vehicles=args.vehicles, duration_s=args.duration)
                for f in FIELDS]
    prepare_run_dir(out)
    dirs = [out / f.value for f in FIELDS]
    tmp = Path(tempfile.mkdtemp(prefix="bench-px4-"))
    walls: list[tuple[str, float, str]] = []
    summaries: list[dict[str, Any]] = []
    try:
        with sigterm_interrupts():  # SIGTERM as Ctrl-C: the finally clauses stop PX4
            for m, d in zip(missions, dirs, strict=True):
                name, wall, s = _fly_field(home, m, d, out, tmp, args)
                walls.append((name, wall, str(s.get("status"))))
                summaries.append(s)
            if none := unflown(summaries, dirs):
                print(f"no comparison: {', '.join(map(str, none))} never reached the formation phase "
                      "(events.log says why)")
            else:
                compare_fields(out, dirs)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for name, wall, status in walls:
        print(f"{name}: {wall:.1f} s wall, {status}")
    print(f"logs, figures and comparison.json in {out}")
    return 0 if all(st == "complete" for _, _, st in walls) else 3


if __name__ == "__main__":
    sys.exit(main())
