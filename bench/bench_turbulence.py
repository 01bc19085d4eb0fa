"""The turbulence levels of ``[faults] turbulence`` measured where the mission flies (in-process).

    PYTHONPATH=. python bench/bench_turbulence.py [--seconds 600] [--seeds 4] [--indices 1-6]

One vehicle loitering at 80 m and 15 m/s over the mission origin (488 m, PX4 SITL's home), in JSBSim's
MIL-F-8785C turbulence at each level's W20 (15, 30, 45 kt) with each severity index asked for: the
standard deviation of JSBSim's turbulence velocity (``atmosphere/turb-{north,east,down}-fps``, after
20 s), the mean over the seeds, against the specification's low-altitude σ at 80 m (σ_w = 0.1·W20,
σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4, h in ft) and the mismatch Σ ln²(σ / σ_spec) over the
three axes; the index :class:`missions.config.faults.TurbulenceLevel` uses is marked. Not a test: it
only prints (docs/missions.md, "Faults").
"""

from __future__ import annotations

import argparse

import numpy as np

from missions.config.faults import KT, TurbulenceLevel
from sim.world import Placement, Turbulence, World, WorldConfig

FT = 0.3048  # m per ft
ALT_M = 80.0


def spec_sigma(w20_kt: float, alt_m: float = ALT_M) -> tuple[float, float]:
    """MIL-F-8785C's low-altitude (σ_u, σ_w) in m/s at ``alt_m`` for a wind of ``w20_kt`` at 20 ft."""
    sw = 0.1 * w20_kt * KT
    return sw / (0.177 + 0.000823 * alt_m / FT) ** 0.4, sw


def measure(w20_kt: float, index: int, seed: int, seconds: float) -> np.ndarray:
    w = World(WorldConfig(placements=(Placement(alt_agl_m=ALT_M, airspeed_m_s=15.0),),
                          turbulence=Turbulence("milspec", w20_kt * KT, index), seed=seed))
    ac = w.vehicle(0).aircraft
    props = ("atmosphere/turb-north-fps", "atmosphere/turb-east-fps", "atmosphere/turb-down-fps")
    rows, t = [], 0.0
    while t < seconds + 20.0:
        t += 0.1
        w.run_until(t)
        if t > 20.0:
            rows.append([ac.get_property(p) * FT for p in props])
    return np.asarray(rows).std(axis=0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=600.0, help="seconds measured per run (default 600)")
    ap.add_argument("--seeds", type=int, default=4, help="seeds 0..N-1 per cell (default 4)")
    ap.add_argument("--indices", default="", help="severity indices to try, e.g. 1-6 (default: the chosen "
                    "one and the next toward the specification)")
    args = ap.parse_args()
    print(f"{'level':9} {'W20':>4} {'index':>5}  {'σ N, E, D measured [m/s]':28} {'spec σ_u, σ_w':14} "
          f"{'Σ ln²':>6}")
    for level in TurbulenceLevel:
        su, sw = spec_sigma(level.w20_kt)
        if args.indices:
            lo, _, hi = args.indices.partition("-")
            indices = list(range(int(lo), int(hi or lo) + 1))
        else:
            indices = sorted({level.severity, level.severity - 1 if level is TurbulenceLevel.LIGHT
                              else level.severity + 1})
        for index in indices:
            sd = np.mean([measure(level.w20_kt, index, s, args.seconds) for s in range(args.seeds)], axis=0)
            err = float(np.sum(np.log(sd / np.array([su, su, sw])) ** 2))
            mark = "  <- used" if index == level.severity else ""
            print(f"{level.value:9} {level.w20_kt:4.0f} {index:5d}  "
                  f"{', '.join(f'{x:.2f}' for x in sd):28} {su:.2f}, {sw:.2f}{'':4} {err:6.3f}{mark}")


if __name__ == "__main__":
    main()
