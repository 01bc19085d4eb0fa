"""A 16-cell flight study (4 fields x 4 seeds of a short 2-vehicle flight) on a local Ray runtime with 1
and 2 workers, against the same cells in a plain loop: the speed-up of 2 workers (expect about 2 on two
free cores), Ray's overhead per cell (1 worker against the loop) and per empty task, and the runtime's
start-up. Every way gives the same table (checked, wall times aside).

    PYTHONPATH=. python bench/bench_sweep.py [--vehicles N] [--duration S] [--keep DIR]
"""

from __future__ import annotations

import argparse
import logging
import shutil
import tempfile
import time
from pathlib import Path

import ray

from missions.sweep.cells import run_cell
from missions.sweep.results import load_study_dir
from missions.sweep.run import cell_record, run_study, tasks
from missions.sweep.study import Study, load_study

STUDY = """
[study]
name = "bench-sweep"
base = "sitl_8vtol"
[axes]
field = ["gvf", "dgvf", "ngvf", "dngvf"]
seed = [0, 1, 2, 3]
"team.vehicles" = [{vehicles}]
"flight.duration_s" = [{duration}]
"metrics.settle_s" = [{settle}]
"""

WALL = ("wall_time_s", "real_time_factor")


def _rows(records: dict[str, dict]) -> dict[str, tuple]:
    """Each cell's result without the machine's times."""
    return {k: (r["status"], r["sim_time_s"], tuple(sorted((m, v) for m, v in r["metrics"].items()
                                                           if m not in WALL)))
            for k, r in records.items()}


def _on_ray(study: Study, workers: int, out: Path) -> tuple[float, float, dict[str, dict]]:
    """(runtime start-up s, study wall s, results) with a local runtime of ``workers`` CPUs."""
    t0 = time.perf_counter()
    ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False,
             logging_level=logging.WARNING)
    try:
        ray.get(ray.remote(lambda: None).remote())  # the first worker up: the runtime is ready
        t1 = time.perf_counter()
        run_study(study, out, quiet=True)
        t2 = time.perf_counter()
        empty = ray.remote(lambda: None)
        ray.get([empty.remote() for _ in range(20)])  # warm
        n = 500
        t3 = time.perf_counter()
        ray.get([empty.remote() for _ in range(n)])
        per_empty = (time.perf_counter() - t3) / n
    finally:
        ray.shutdown()
    results = load_study_dir(out).results
    # the cells' own wall times: their sum over the workers is the study's floor; above the plain
    # loop's sum, the cells ran slower (cores shared with other work)
    own = sum(r["wall_time_s"] or 0.0 for r in results.values())
    print(f"  {workers} worker(s): start-up {t1 - t0:5.1f} s, study {t2 - t1:6.1f} s (cells' own wall time "
          f"{own:.1f} s), empty task {1e3 * per_empty:.2f} ms each ({n} at once)")
    return t1 - t0, t2 - t1, results


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vehicles", type=int, default=2)
    ap.add_argument("--duration", type=float, default=30.0, help="seconds of formation flight per cell")
    ap.add_argument("--keep", type=Path, help="keep the study directories under DIR")
    args = ap.parse_args()
    base = args.keep if args.keep is not None else Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    base.mkdir(parents=True, exist_ok=True)
    try:
        sf = base / "study.toml"
        sf.write_text(STUDY.format(vehicles=args.vehicles, duration=args.duration,
                                   settle=min(50.0, args.duration / 3)))
        study = load_study(sf)
        n = len(study.cells)
        print(f"{n} cells: {args.vehicles} vehicles, {args.duration:g} s of formation flight each")
        t0 = time.perf_counter()
        loop = {t.cell.id: cell_record(t.cell, run_cell(t)) for t in tasks(study)}
        t_loop = time.perf_counter() - t0
        own = sum(r["wall_time_s"] or 0.0 for r in loop.values())
        print(f"  plain loop: {t_loop:6.1f} s ({t_loop / n:.2f} s a cell; the runs' own wall time "
              f"{own:.1f} s)")
        _, t1, r1 = _on_ray(study, 1, base / "w1")
        _, t2, r2 = _on_ray(study, 2, base / "w2")
        same = _rows(loop) == _rows(r1) == _rows(r2)
        print(f"speed-up, 2 workers against 1: {t1 / t2:.2f}x; against the plain loop: {t_loop / t2:.2f}x")
        print(f"Ray's overhead per cell (1 worker against the loop): {1e3 * (t1 - t_loop) / n:+.0f} ms "
              f"({100 * (t1 - t_loop) / t_loop:+.1f} %)")
        print(f"same results every way (wall times aside): {same}")
        return 0 if same else 1
    finally:
        if args.keep is None:
            shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
