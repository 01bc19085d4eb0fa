"""The full 8-VTOL mission headless (take-off, transition, 400 s of formation flight): wall time,
CPU time and real-time factor per field. Target: < 60 s of wall time per flight on this machine.

    PYTHONPATH=. python bench/bench_mission.py [--fields gvf dngvf] [--duration S] [--keep DIR]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

from missions.config.flight import load_flight, resolve_mission
from missions.config.kinds import FieldKind
from missions.runner import fly


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fields", nargs="+", default=["gvf", "dngvf"], choices=[f.value for f in FieldKind])
    ap.add_argument("--duration", type=float, default=None, help="formation seconds (default: mission's)")
    ap.add_argument("--keep", type=Path, help="keep the run directories under DIR")
    args = ap.parse_args()
    base = args.keep if args.keep is not None else Path(tempfile.mkdtemp(prefix="bench_mission_"))
    print(f"{'field':<6} {'sim s':>7} {'wall s':>7} {'cpu s':>7} {'RTF':>6} {'avg‖e_s‖':>9} {'avg|e_c1|':>9} "
          f"{'avg|e_c2|':>9}")
    try:
        for name in args.fields:
            m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(field=FieldKind(name),
                                                                           duration_s=args.duration)
            cpu0 = time.process_time()
            s = fly(m, base / name).summary
            cpu = time.process_time() - cpu0
            mt = s["metrics"]
            print(f"{name:<6} {s['sim_time_s']:7.1f} {s['wall_time_s']:7.1f} {cpu:7.1f} "
                  f"{s['real_time_factor']:6.1f} {mt['avg_es']:9.3f} {mt['avg_ec1']:9.4f} "
                  f"{mt['avg_ec2']:9.4f}",
                  flush=True)
    finally:
        if args.keep is None:
            shutil.rmtree(base, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
