"""How the headless in-process flight's cost grows with the team: wall time per simulated second for
N vehicles, split into physics (JSBSim's ``run()``), firmware (the simulated vehicles' loops),
guidance (the client's ticks: field, separation, controllers) and logging (CSV, tlog encoding), with
the rest (link, telemetry, the client's waits) beside it; per vehicle, and against raw JSBSim for
the same N models in the same run.

    PYTHONPATH=. python bench/bench_scale.py [--sizes 1,8,16,32,51,100] [--duration 20] [--raw-s 2]

Each N flies the 8-VTOL mission's surface and gains with N vehicles (``dataclasses.replace`` of
``sitl_8vtol``): the ground grid ⌈√N⌉ columns wide, the formation spread evenly along a formation
circle grown with N (radius 30 · N / 8 m, at least 30) so that the slots stay 23.6 m apart, the
whole flight (take-off, transition, ``--duration`` s of formation). Not a test: it only prints.
The split is measured by wrapping the four parts' entry points with a timer (≈ 0.3 µs a call,
< 2 % of a physics step; "firmware" is the vehicles' ``step`` without the physics inside it);
"raw" is a fleet of the same N models stepped by nothing but JSBSim's
``run()`` (``bench_sim_raw.raw``), so ``world % of raw`` is raw JSBSim's wall time per simulated
second over the whole flight's (physics + firmware + the rest, without guidance and logging),
raw JSBSim stepping each model 25 steps at a time as the world does (``raw_steps``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core: the field's small matrices
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_sim_raw import _fleet

from missions.client import MissionClient
from missions.config.flight import load_flight, resolve_mission
from missions.logs.flight_log import FlightLog
from missions.runner import Runner, make_link
from sim.aircraft.model import Aircraft
from sim.vehicle import Vehicle


class Timers:
    """Seconds spent inside wrapped methods, by part; a nested call of another part is subtracted
    from its caller's part (logging called from a link step counts as logging only)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self._stack: list[float] = []  # the time children took, per open call
        self._undo: list[Callable[[], None]] = []

    def wrap(self, owner: type, name: str, part: str) -> None:
        original = getattr(owner, name)
        seconds, stack, clock = self.seconds, self._stack, time.perf_counter
        seconds.setdefault(part, 0.0)

        def timed(*args: Any, **kwargs: Any) -> Any:
            stack.append(0.0)
            t0 = clock()
            try:
                return original(*args, **kwargs)
            finally:
                took = clock() - t0
                children = stack.pop()
                seconds[part] += took - children
                if stack:
                    stack[-1] += took

        setattr(owner, name, timed)
        self._undo.append(lambda: setattr(owner, name, original))

    def restore(self) -> None:
        for undo in reversed(self._undo):
            undo()
        self._undo.clear()


def raw_steps(n: int, seconds: float, block: int = 25) -> float:
    """Physics steps per second of ``n`` models stepped by nothing but JSBSim's ``run()``, each
    ``block`` steps at a time (vehicle by vehicle, as the world runs them: round-robin one step at a
    time, 100 models cost 3.5× as much per step, the cache holding no model's memory)."""
    runs = [ac._fdm.run for ac in _fleet(n)]
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for run in runs:
            for _ in range(block):
                run()
        steps += block * n
    return steps / (time.perf_counter() - t0)


def mission_for(n: int, duration_s: float) -> Any:
    m = load_flight(resolve_mission("sitl_8vtol"))
    return dataclasses.replace(m, vehicles=n, columns=max(1, math.ceil(math.sqrt(n))),
                               formation_radius=max(30.0, 30.0 * n / 8), duration_s=duration_s,
                               settle_s=min(m.settle_s, 0.5 * duration_s))


def fly(n: int, duration_s: float, out: Path) -> tuple[float, float, dict[str, float], str]:
    """(simulated s, wall s, seconds by part, status) of one whole flight with ``n`` vehicles."""
    m = mission_for(n, duration_s)
    timers = Timers()
    timers.wrap(Aircraft, "step", "physics")
    timers.wrap(Vehicle, "step", "firmware")
    timers.wrap(MissionClient, "_tick", "guidance")
    timers.wrap(FlightLog, "sample", "logging")
    timers.wrap(FlightLog, "wire", "logging")
    try:
        link = make_link(m)
        t0 = time.perf_counter()
        result = Runner(m, link, out).run()
        wall = time.perf_counter() - t0
    finally:
        timers.restore()
    sim_s = float(link.time_s)
    link.close()
    return sim_s, wall, timers.seconds, result.status.value


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1,8,16,32,51,100", help="team sizes (default 1,8,16,32,51,100)")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of formation (default 20)")
    ap.add_argument("--raw-s", type=float, default=2.0, help="wall seconds of each raw JSBSim measure")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    dt = Aircraft().dt
    parts = ("physics", "firmware", "guidance", "logging", "rest")
    print(f"one core, whole flights (take-off, transition, {args.duration:g} s of formation); "
          "ms of wall time per simulated second, per vehicle")
    print(f"{'N':>4} {'sim s':>6} {'wall s':>7} {'RTF':>6} " + " ".join(f"{p:>9}" for p in parts)
          + f" {'total':>8} {'raw':>7} {'world % raw':>11}  status")
    with tempfile.TemporaryDirectory(prefix="bench-scale-") as tmp:
        for n in sizes:
            raw_per_s = n / (raw_steps(n, args.raw_s) * dt)  # wall s per simulated s, whole fleet
            sim_s, wall, sec, status = fly(n, args.duration, Path(tmp) / f"n{n}")
            rest = wall - sum(sec.values())
            by = {**sec, "rest": rest}
            per = {p: 1e3 * by[p] / sim_s / n for p in parts}
            world = (by["physics"] + by["firmware"] + rest) / sim_s
            print(f"{n:>4} {sim_s:>6.0f} {wall:>7.1f} {sim_s / wall:>6.2f} "
                  + " ".join(f"{per[p]:>9.3f}" for p in parts)
                  + f" {1e3 * wall / sim_s / n:>8.3f} {1e3 * raw_per_s / n:>7.3f}"
                  f" {100 * raw_per_s / world:>10.0f}%  {status}", flush=True)


if __name__ == "__main__":
    main()
