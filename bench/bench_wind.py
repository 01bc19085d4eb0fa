"""The 8-VTOL mission in steady wind, with and without the wind-aware controller (in-process).

    PYTHONPATH=. python bench/bench_wind.py [--field dngvf|gvf] [--duration S] [--out DIR]

For each wind (NED, m/s: none, 4 north, 3 east, 5 west) the mission flies twice: the client's
``MissionPlan.wind_aware`` off (the field's ground velocity flown as heading and airspeed, the
paper's law) and on (the air-relative velocity χ̂^ph − w with each vehicle's wind estimate,
docs/autopilot.md); prints avg‖e_s‖, avg|e_c1|, avg|e_c2|, max bank, min airspeed, min distance and
whether every vehicle flew to the end. Not a test: it only prints.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

from missions.config.flight import load_flight, resolve_mission
from missions.config.kinds import FieldKind
from missions.runner import Runner, make_link

WINDS = ((0.0, 0.0, 0.0), (4.0, 0.0, 0.0), (0.0, 3.0, 0.0), (0.0, -5.0, 0.0))
KEYS = ("avg_es", "avg_ec1", "avg_ec2", "max_bank_deg", "min_airspeed_m_s", "min_distance_m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--field", choices=[f.value for f in FieldKind], default="dngvf")
    ap.add_argument("--duration", type=float, default=100.0, help="seconds of formation (default 100)")
    ap.add_argument("--out", type=Path, help="run directories here (default: a temporary folder)")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-wind-"))
    print(f"{'wind NED':>16} {'controller':>10} {'status':>9} " + " ".join(f"{k:>16}" for k in KEYS))
    for w in WINDS:
        for aware in (False, True):
            m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(
                duration_s=args.duration, wind_ned_m_s=w, field=FieldKind(args.field))
            r = Runner(m, make_link(m), out / f"{args.field}_{w[0]:g}_{w[1]:g}_{int(aware)}")
            r.plan = dataclasses.replace(r.plan, wind_aware=aware)
            s = r.run().summary
            row = " ".join(f"{s['metrics'][k]:16.4f}" if s["metrics"][k] is not None else f"{'—':>16}"
                           for k in KEYS)
            print(f"{w!s:>16} {'aware' if aware else 'plain':>10} {s['status']:>9} {row}", flush=True)
    print(f"logs in {out}")


if __name__ == "__main__":
    main()
