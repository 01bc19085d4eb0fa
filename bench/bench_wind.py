"""The 8-VTOL mission in steady wind with light turbulence, GVF against DNGVF (in-process).

    PYTHONPATH=. python bench/bench_wind.py [--duration S] [--seed N] [--speeds 0,3,5,8] [--vc V]
                                            [--no-wind-aware] [--out DIR]

Every cell: a wind of each speed blowing to north, east, south and west (the calm one once), with
JSBSim's MIL-F-8785C turbulence at the faults' "light" level (W20 = 15 kt, index 2), flown by both
fields with the wind-aware controller (``MissionPlan.wind_aware``, the vehicle's own wind
estimate; ``--no-wind-aware``: the paper's controller, no wind estimate). Prints avg‖e_s‖,
avg|e_c1|, avg|e_c2|, max bank, min airspeed, min separation, whether
every vehicle flew to the end, and whether DNGVF is below GVF on all three averages. Not a test:
it only prints.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

from missions.config.faults import TurbulenceLevel
from missions.config.flight import TurbulenceKind, load_flight, resolve_mission
from missions.config.kinds import FieldKind
from missions.runner import Runner, make_link

LIGHT = TurbulenceLevel.LIGHT  # W20 15 kt at the index measured for 80 m over our origin (docs/missions.md)
TO = {"N": (1.0, 0.0), "E": (0.0, 1.0), "S": (-1.0, 0.0), "W": (0.0, -1.0)}  # where the wind blows to
KEYS = ("avg_es", "avg_ec1", "avg_ec2", "max_bank_deg", "min_airspeed_m_s", "min_separation_m")


def fly(field: FieldKind, wind: tuple[float, float, float], duration: float, seed: int, out: Path,
        vc: float | None = None, wind_aware: bool = True) -> dict:
    m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(
        duration_s=duration, wind_ned_m_s=wind, field=field, seed=seed)
    m = dataclasses.replace(m, turbulence=TurbulenceKind.MILSPEC, turbulence_wind_m_s=LIGHT.w20_m_s,
                            turbulence_severity=LIGHT.severity, vc=m.vc if vc is None else vc)
    runner = Runner(m, make_link(m), out)
    runner.plan = dataclasses.replace(runner.plan, wind_aware=wind_aware)
    return runner.run().summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=100.0, help="seconds of formation (default 100)")
    ap.add_argument("--seed", type=int, default=0, help="turbulence seed (default 0)")
    ap.add_argument("--speeds", default="0,3,5,8", help="wind speeds, m/s (default 0,3,5,8)")
    ap.add_argument("--vc", type=float, help="the field's v_c, m/s (default: the mission's, 15)")
    ap.add_argument("--no-wind-aware", action="store_true",
                    help="fly the paper's controller (heading and airspeed of the ground velocity)")
    ap.add_argument("--out", type=Path, help="run directories here (default: a temporary folder)")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-wind-"))
    cells = []
    for speed in (float(s) for s in args.speeds.split(",")):
        for name, (n, e) in ({"—": (0.0, 0.0)} if speed == 0 else TO).items():
            cells.append((f"{speed:g} {name}", (speed * n, speed * e, 0.0)))
    print(f"{'wind m/s to':>11} {'field':>6} {'status':>8} " + " ".join(f"{k:>16}" for k in KEYS)
          + "  DNGVF<GVF on all three", flush=True)
    for label, wind in cells:
        rows = {}
        for field in (FieldKind.GVF, FieldKind.DNGVF):
            s = fly(field, wind, args.duration, args.seed, out / f"{field.value}_{label.replace(' ', '_')}",
                    args.vc, not args.no_wind_aware)
            rows[field] = s
            row = " ".join(f"{s['metrics'][k]:16.4f}" if s["metrics"][k] is not None else f"{'—':>16}"
                           for k in KEYS)
            print(f"{label:>11} {field.value:>6} {s['status']:>8} {row}", end="", flush=True)
            if field is FieldKind.DNGVF:
                g, d = rows[FieldKind.GVF]["metrics"], s["metrics"]
                better = all(d[k] is not None and g[k] is not None and d[k] < g[k]
                             for k in ("avg_es", "avg_ec1", "avg_ec2"))
                print(f"  {'yes' if better else 'NO'}", end="")
            print(flush=True)
    print(f"logs in {out}")


if __name__ == "__main__":
    main()
