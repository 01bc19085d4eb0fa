"""The 8-VTOL mission through faults (issue 15), headless and in-process.

    PYTHONPATH=. python bench/bench_faults.py [--duration S] [--fields dngvf,gvf] [--jobs N] [--out DIR]

One row per case: fault-free; packet loss 10/20/40 %; latency 100/200/500 ms; 20 % loss with
200 ms latency; vehicle 3 dropped at 200 s of formation; 0, 5 and 8 m/s of wind (blowing east) with
moderate turbulence; and every fault at once. Each flies ``--duration`` s of formation (300: the
dropout leaves 100 s). Prints avg‖e_s‖, avg|e_c1|, avg|e_c2| (window 50 s to the end), the least
separation (whole flight), whether every vehicle stayed in the team to the end, the errors over
the last 40 s (for the dropout: of the other seven, 60-100 s after it) against the fault-free
run's, and each against the issue's bound (3× fault-free at 20 %/200 ms; 1.5× after a dropout).
Not a test: it only prints.
"""

from __future__ import annotations

import argparse
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from missions.config.flight import load_flight, resolve_mission
from missions.config.kinds import FieldKind
from missions.logs.csv import team_surface_error
from missions.runner import Runner, make_link

CASES: tuple[tuple[str, tuple[str, ...], tuple[float, float, float]], ...] = (
    ("fault-free", (), (0.0, 0.0, 0.0)),
    ("loss 10 %", ("loss=0.1",), (0.0, 0.0, 0.0)),
    ("loss 20 %", ("loss=0.2",), (0.0, 0.0, 0.0)),
    ("loss 40 %", ("loss=0.4",), (0.0, 0.0, 0.0)),
    ("latency 100 ms", ("latency_ms=100",), (0.0, 0.0, 0.0)),
    ("latency 200 ms", ("latency_ms=200",), (0.0, 0.0, 0.0)),
    ("latency 500 ms", ("latency_ms=500",), (0.0, 0.0, 0.0)),
    ("20 % + 200 ms", ("loss=0.2", "latency_ms=200"), (0.0, 0.0, 0.0)),
    ("dropout 3 @ 200 s", ("dropout=3@200",), (0.0, 0.0, 0.0)),
    ("0 m/s + moderate", ("turbulence=moderate",), (0.0, 0.0, 0.0)),
    ("5 m/s + moderate", ("turbulence=moderate",), (0.0, 5.0, 0.0)),
    ("8 m/s + moderate", ("turbulence=moderate",), (0.0, 8.0, 0.0)),
    ("everything", ("loss=0.2", "loss_burst=2", "latency_ms=200", "jitter_ms=50", "duplicate=0.05",
                    "outage=5@120-130", "dropout=3@200", "gust=150:0,4,0:10", "turbulence=light",
                    "sensor_noise=0.5,0.2"), (0.0, 5.0, 0.0)),
)
DROP_AT = 200.0  # [s] of formation, in the dropout cases


def fly(args: tuple[str, str, tuple[str, ...], tuple[float, float, float], float, Path]) -> dict[str, Any]:
    name, field, faults, wind, duration, out = args
    m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(
        duration_s=duration, field=FieldKind(field), wind_ned_m_s=wind, faults=list(faults) or None)
    s = Runner(m, make_link(m), out).run().summary
    t, es = team_surface_error(out / "log.csv")  # the team in each tick, dropped vehicles not
    return {"name": name, "field": field, "summary": s, "t": np.asarray(t), "es": np.asarray(es)}


def tail_mean(run: dict[str, Any], lo: float, hi: float) -> float:
    sel = (run["t"] >= lo) & (run["t"] <= hi)
    return float(np.mean(run["es"][sel])) if np.any(sel) else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=300.0, help="seconds of formation (default 300)")
    ap.add_argument("--fields", default="dngvf", help="comma-separated fields (default dngvf)")
    ap.add_argument("--jobs", type=int, default=2, help="runs at once (default 2)")
    ap.add_argument("--only", default="", help="only the cases whose name contains this")
    ap.add_argument("--out", type=Path, help="run directories here (default: a temporary folder)")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-faults-"))
    jobs = [(name, f, faults, wind, args.duration, out / f"{f}_{i:02d}")
            for f in args.fields.split(",") for i, (name, faults, wind) in enumerate(CASES)
            if args.only in name or name == "fault-free"]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        runs = list(pool.map(fly, jobs))
    end = args.duration
    print(f"{'case':>18} {'field':>6} {'status':>9} {'avg_es':>8} {'avg_ec1':>8} {'avg_ec2':>8} "
          f"{'min sep m':>9} {'all in':>6} {'late e_s':>8} {'× free':>7}  bound")
    for f in args.fields.split(","):
        free = next(r for r in runs if r["field"] == f and r["name"] == "fault-free")
        for r in (r for r in runs if r["field"] == f):
            s, m = r["summary"], r["summary"]["metrics"]
            dropped = s["dropped"]
            if "dropout" in " ".join(next(c[1] for c in CASES if c[0] == r["name"])):
                lo, hi = DROP_AT + 60.0, min(end, DROP_AT + 100.0)
            else:
                lo, hi = end - 40.0, end
            late, ref = tail_mean(r, lo, hi), tail_mean(free, lo, hi)
            ratio = late / ref
            bound = ""
            if r["name"] == "20 % + 200 ms":
                worst = max(m[k] / free["summary"]["metrics"][k] for k in ("avg_es", "avg_ec1")
                            if free["summary"]["metrics"][k])
                bound = f"≤ 3× on e_s, e_c1: {worst:.2f}× {'met' if worst <= 3 else 'NOT met'}"
            elif r["name"].startswith("dropout"):
                bound = f"≤ 1.5× 60 s after: {'met' if ratio <= 1.5 else 'NOT met'}"

            def cell(x: float | None, fmt: str = ".3f") -> str:
                return f"{x:{fmt}}" if x is not None else "—"

            lost = "yes" if not dropped else str([d[0] if isinstance(d, list) else d for d in dropped])
            print(f"{r['name']:>18} {f:>6} {s['status']:>9} {cell(m['avg_es']):>8} {cell(m['avg_ec1']):>8} "
                  f"{cell(m['avg_ec2']):>8} {cell(m['min_separation_m'], '.1f'):>9} {lost:>6} "
                  f"{late:8.3f} {ratio:7.2f}  {bound}", flush=True)
    print(f"logs in {out}")


if __name__ == "__main__":
    main()
