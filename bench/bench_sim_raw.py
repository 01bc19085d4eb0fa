"""Physics steps per second for 8 quadplanes stepped round-robin in one process: raw JSBSim
(nothing but ``run()``) and through the ``Aircraft`` wrapper with its per-step reads and writes
(``state()`` + ``set_controls()`` + ``step()``).

    PYTHONPATH=. python bench/bench_sim_raw.py [--seconds 2] [--n 8]
"""

from __future__ import annotations

import argparse
import time

from sim.aircraft import Aircraft, InitialConditions


def _fleet(n: int) -> list[Aircraft]:
    fleet = [Aircraft(ic=InitialConditions(lat_deg=47.0 + 1e-3 * i, alt_agl_m=100.0, airspeed_m_s=15.0,
                                           pitch_deg=3.4)) for i in range(n)]
    for ac in fleet:  # cruise trim, so every variant integrates the same kind of flight
        ac.set_controls(0.0, 0.011, 0.0, [0.0] * 4, 0.616)
    return fleet


def raw(n: int, seconds: float) -> float:
    runs = [ac._fdm.run for ac in _fleet(n)]  # the bare JSBSim method: no wrapper in the loop
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(100):
            for run in runs:
                run()
        steps += 100 * n
    return steps / (time.perf_counter() - t0)


def wrapped(n: int, seconds: float) -> float:
    fleet = _fleet(n)
    lift = [0.0] * 4
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(100):
            for ac in fleet:
                s = ac.state()
                ac.set_controls(-0.5 * s.euler_rad[0], 0.011, 0.0, lift, 0.616)
                ac.step()
        steps += 100 * n
    return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="wall time per measurement")
    parser.add_argument("--n", type=int, default=8, help="aircraft stepped round-robin")
    args = parser.parse_args()
    dt = Aircraft().dt
    r = raw(args.n, args.seconds)
    w = wrapped(args.n, args.seconds)
    print(f"{args.n} quadplanes, dt = 1/{round(1 / dt)} s, one core")
    print(f"  raw JSBSim run():             {r:>9.0f} steps/s  ({r * dt / args.n:6.1f}x real time per fleet)")
    print(f"  wrapper state+controls+step: {w:>9.0f} steps/s  ({w * dt / args.n:6.1f}x real time per fleet,"
          f" {100 * w / r:.0f}% of raw)")


if __name__ == "__main__":
    main()
