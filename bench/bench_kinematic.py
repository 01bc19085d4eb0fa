"""Wall time of the ablation (4 fields × 51 robots × 500 s at 10 Hz) with the default integrator,
beside a plain fixed-step RK4 reference of the same scheme (held physical velocity, τ integrated by
RK4 at h / substeps), and how far the Table I metrics move between the two.

    python bench/bench_kinematic.py [--formation taes|uniform] [--jobs 2] [--ref-substeps 50]
                                    [--ref-fields gvf,dngvf] [--no-reference] [--study]

``--study`` adds the sensitivity tables of docs/kinematic.md: the gain-adaptation threshold
``singular_threshold`` and the integration step (sub-steps per guidance period, and the guidance
period itself), each for all four fields.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

# single-threaded BLAS in this process too, as in run_fields' workers: "one field alone" is then
# timed like each worker's field (the 51 × 51 eigh is slower multi-threaded)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout, uninstalled

from guidance.kinematic import TauIntegrator
from missions.config.kinds import FieldKind
from missions.config.kinematic import MissionConfig
from missions.experiments import MethodRun, load_bundled, run_fields, run_mission


def _row(label: str, run: MethodRun) -> str:
    a = run.averages
    return f"{label:<28}{a.es:>10.4f}{a.ec1:>10.4f}{a.ec2:>10.4f}{run.result.wall_s:>9.1f}"


def _dev(a: MethodRun, b: MethodRun) -> float:
    x = np.array([a.averages.es, *a.averages.ec])
    y = np.array([b.averages.es, *b.averages.ec])
    return float(np.max(np.abs(x - y) / np.abs(y)))


def _stiffness(cfg: MissionConfig, run: MethodRun) -> tuple[float, float]:
    """Median and max over the run of ``h k_c,max λmax(D L)``: explicit Euler needs < 2."""
    from missions.experiments import build_phases

    fld = build_phases(cfg, run.field)[0].field
    lap = fld.graph.laplacian()
    vals = []
    for k in range(0, run.result.times.size, 50):
        t = fld.terms(run.result.states[k])
        d = np.sqrt(t.scale * t.r)
        lam = np.linalg.eigvalsh(d[:, None] * lap * d[None, :]).max()
        vals.append(cfg.dt * fld.kc.max() * lam)
    return float(np.median(vals)), float(np.max(vals))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--formation", choices=("taes", "uniform"), default="taes")
    p.add_argument("--jobs", type=int, default=min(4, os.cpu_count() or 1))
    p.add_argument("--ref-substeps", type=int, default=50, help="RK4 sub-steps per 0.1 s")
    p.add_argument("--ref-fields", default="gvf,dgvf,ngvf,dngvf")
    p.add_argument("--no-reference", action="store_true")
    p.add_argument("--study", action="store_true", help="threshold and step sensitivity tables")
    args = p.parse_args()
    cfg = load_bundled(f"ablation-{args.formation}")
    head = f"{'':<28}{'avg‖e_s‖':>10}{'|e_c1|':>10}{'|e_c2|':>10}{'wall s':>9}"

    print(f"== {cfg.name}: {cfg.robots} robots, {cfg.duration:g} s, dt {cfg.dt} s, "
          f"{cfg.integrator.value} × {cfg.substeps} sub-steps ==")
    t0 = time.perf_counter()
    fast = run_fields(cfg, jobs=args.jobs, show_progress=False)
    total = time.perf_counter() - t0
    print(head)
    for k, r in fast.items():
        print(_row(f"{k.value} ({r.result.evaluations} evals)", r))
    print(f"four-field ablation: {total:.1f} s wall on {args.jobs} process(es); "
          f"sum of per-field times {sum(r.result.wall_s for r in fast.values()):.1f} s")
    t0 = time.perf_counter()
    run_mission(cfg, FieldKind.DNGVF)
    print(f"one field alone (dngvf, this process): {time.perf_counter() - t0:.1f} s")
    for k, r in fast.items():
        med, mx = _stiffness(cfg, r)
        print(f"stiffness {k.value}: h·kc·λmax(D L) median {med:.1f}, max {mx:.1f} (explicit limit 2)")

    if not args.no_reference:
        kinds = tuple(FieldKind(x) for x in args.ref_fields.split(","))
        print(f"\n== RK4 reference: same scheme, τ by RK4 at h/{args.ref_substeps} ==")
        t0 = time.perf_counter()
        ref = run_fields(cfg, kinds, jobs=args.jobs, show_progress=False,
                         integrator=TauIntegrator.RK4, substeps=args.ref_substeps)
        print(f"({time.perf_counter() - t0:.1f} s wall on {args.jobs} process(es))")
        print(head + f"{'max rel dev':>13}")
        for k, r in ref.items():
            print(_row(f"{k.value} rk4", r) + f"{_dev(fast[k], r):>13.2%}")

    if args.study:
        print("\n== gain-adaptation threshold (singular_threshold ε) ==")
        print(head)
        for eps in (0.05, 0.1, 0.2, 0.4):
            c = dataclasses.replace(cfg, gains=dataclasses.replace(cfg.gains,
                                                                   singular_threshold=eps))
            for k, r in run_fields(c, jobs=args.jobs, show_progress=False).items():
                print(_row(f"ε = {eps:<5} {k.value}", r))
        print("\n== integration step ==")
        print(head)
        variants = [("exp-euler ×1", dict(integrator=TauIntegrator.EXPONENTIAL_EULER, substeps=1)),
                    ("exp-euler ×4", dict(integrator=TauIntegrator.EXPONENTIAL_EULER, substeps=4)),
                    ("etd2rk ×1", dict(substeps=1)), ("etd2rk ×2 (default)", dict(substeps=2)),
                    ("etd2rk ×4", dict(substeps=4)), ("etd2rk ×8", dict(substeps=8)),
                    ("dt 0.05, etd2rk ×2", dict(dt=0.05, substeps=2))]
        for label, opts in variants:
            for k, r in run_fields(cfg, jobs=args.jobs, show_progress=False, **opts).items():
                print(_row(f"{label} {k.value}", r))
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
