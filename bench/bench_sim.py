"""Simulation speed on one core, in one run: raw JSBSim steps per second for N quadplanes (nothing
but ``run()``, default 8), then the full N-vehicle world (physics + firmware loops) as a real-time
factor and as a share of the raw rate, in fixed-wing flight (loiter: TECS + navigation + FW attitude
loops) and in multicopter hover (position + attitude loops + mixer).

    PYTHONPATH=. python bench/bench_sim.py [--seconds 3] [--n 8]

Raw JSBSim steps each model 25 steps at a time (``bench_scale.raw_steps``), as the world's
``run_until`` steps each vehicle over a span: round-robin one step at a time, JSBSim's per-step cost
grows with the fleet (cache), which would flatter the ratio of a large world.
"""

from __future__ import annotations

import argparse
import time

from bench_scale import raw_steps  # the same trimmed fleet, nothing but run(), vehicle by vehicle

from sim.world import Placement, World, WorldConfig


def world(n: int, seconds: float, fixed_wing: bool) -> tuple[float, float]:
    """(vehicle steps per second, real-time factor) of an ``n``-vehicle world."""
    if fixed_wing:
        pl = tuple(Placement(east_m=200.0 * i, alt_agl_m=100.0, airspeed_m_s=15.0, pitch_deg=3.4)
                   for i in range(n))
    else:
        pl = tuple(Placement(east_m=20.0 * i, alt_agl_m=50.0) for i in range(n))
    w = World(WorldConfig(placements=pl))
    w.run_for(2.0)  # past the start transient (rotor spin-up, loiter entry)
    sim0, t0 = w.time_s, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        w.run_for(1.0)
    wall = time.perf_counter() - t0
    rtf = (w.time_s - sim0) / wall
    return rtf * n / w.dt, rtf


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="wall time per measurement")
    parser.add_argument("--n", type=int, default=8, help="vehicles (default 8)")
    args = parser.parse_args()
    n = args.n
    cfg = WorldConfig()
    dt = cfg.physics_dt
    r = raw_steps(n, args.seconds)
    print(f"{n} quadplanes, physics dt = 1/{round(1 / dt)} s, attitude loops {cfg.attitude_hz:g} Hz, "
          f"outer loops {cfg.position_hz:g} Hz, one core")
    print(f"  raw JSBSim run():        {r:>8.0f} steps/s   {r * dt / n:6.1f}x real time")
    for label, fw in (("world, fixed-wing loiter", True), ("world, multicopter hover", False)):
        s, rtf = world(n, args.seconds, fw)
        print(f"  {label}: {s:>8.0f} steps/s   {rtf:6.1f}x real time   {100 * s / r:4.0f}% of raw")


if __name__ == "__main__":
    main()
