"""Time one full controller step for 8 vehicles: guidance side + vehicle side.

Fixed-wing flight (the formation phase): FwVelocityController (heading, roll law (37), TECS (38),
quaternion) + FwAttitudeControl + VtolTransition, per vehicle. Multicopter flight (takeoff):
McPositionControl + McAttitudeControl (with the mixer) + VtolTransition. Target: < 500 µs per
8-vehicle step. Run: ``python bench/bench_autopilot.py``.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from autopilot import (
    FwAttitudeControl,
    FwVelocityController,
    McAttitudeControl,
    McPositionControl,
    VtolTransition,
)
from autopilot.modes import VtolState

N = 8
DT = 0.02


def bench_fw(steps: int) -> float:
    guid = [FwVelocityController() for _ in range(N)]
    att = [FwAttitudeControl() for _ in range(N)]
    vtol = [VtolTransition(state=VtolState.FW) for _ in range(N)]
    t0 = time.perf_counter()
    for k in range(steps):
        for i in range(N):
            s = 0.01 * (k + i)
            v_d = (15.0 * math.cos(s), 15.0 * math.sin(s), 0.3)
            tgt = guid[i].step(DT, v_d, heading=0.1 * i, roll=0.05, airspeed=15.0, altitude=80.0,
                               height_rate=0.1)
            att[i].step(DT, roll_sp=tgt.roll, pitch_sp=tgt.pitch, roll=0.05, pitch=0.02,
                        rates=(0.01, 0.0, 0.02), airspeed=15.0)
            vtol[i].step(DT, 15.0, True)
    return (time.perf_counter() - t0) / steps


def bench_mc(steps: int) -> float:
    pos = [McPositionControl() for _ in range(N)]
    att = [McAttitudeControl() for _ in range(N)]
    vtol = [VtolTransition() for _ in range(N)]
    t0 = time.perf_counter()
    for k in range(steps):
        for i in range(N):
            z = -0.01 * k
            sp = pos[i].step(DT, position=(0.1 * i, 0.0, z), velocity=(0.0, 0.0, -1.0),
                             position_sp=(0.0, 0.0, -80.0), yaw_sp=0.0, takeoff=True)
            att[i].step(DT, roll_sp=sp.roll, pitch_sp=sp.pitch, yaw_sp=sp.yaw, thrust=sp.thrust,
                        roll=0.01, pitch=-0.01, yaw=0.0, rates=(0.0, 0.0, 0.0))
            vtol[i].step(DT, 0.0, False)
    return (time.perf_counter() - t0) / steps


def main() -> None:
    steps = 2000
    bench_fw(100), bench_mc(100)  # warm-up
    fw = min(bench_fw(steps) for _ in range(3))
    mc = min(bench_mc(steps) for _ in range(3))
    print(f"fixed-wing step, {N} vehicles:   {fw * 1e6:7.1f} µs  ({fw * 1e6 / N:.1f} µs per vehicle)")
    print(f"multicopter step, {N} vehicles:  {mc * 1e6:7.1f} µs  ({mc * 1e6 / N:.1f} µs per vehicle)")
    print(f"target: < 500 µs per {N}-vehicle step: {'met' if max(fw, mc) < 500e-6 else 'NOT met'}")


if __name__ == "__main__":
    main()
