"""Wall time of the kinematic runner against its numpy reference path, and the ablation's figures.

    python bench/bench_kinematic.py [--formation taes|uniform] [--duration S] [--jobs 2]
                                    [--rk4] [--ref-substeps 50] [--ref-fields gvf,dngvf] [--study]

First, in this one process with one BLAS thread: each field of the ablation (4 fields × 51 robots,
500 s at 10 Hz by default) run by the reference path (``run(..., reference=True)``, the numpy
implementation) and by the compiled kernels (the default path), their wall times and ratio (per
core: one process), and the largest deviation between the two records (states, normwise) and
Table I averages. Then the four-field ablation as ``dngvf ablation`` runs it (``--jobs``
processes), and the stiffness figures. ``--rk4`` adds a plain fixed-step RK4 reference of the same
scheme (held physical velocity, τ by RK4 at h / ``--ref-substeps``) and how far the Table I metrics
move between the two. ``--study`` adds the sensitivity tables of docs/kinematic.md: the
gain-adaptation threshold ``singular_threshold`` and the integration step.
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

from guidance.kinematic import TauIntegrator, run
from missions.config.kinds import FieldKind
from missions.config.kinematic import MissionConfig
from missions.experiments import (
    MethodRun,
    build_phases,
    initial_state,
    load_bundled,
    run_fields,
    run_mission,
)


def _row(label: str, run: MethodRun) -> str:
    a = run.averages
    return f"{label:<28}{a.es:>10.4f}{a.ec1:>10.4f}{a.ec2:>10.4f}{run.result.wall_s:>9.1f}"


def _dev(a: MethodRun, b: MethodRun) -> float:
    x = np.array([a.averages.es, *a.averages.ec])
    y = np.array([b.averages.es, *b.averages.ec])
    return float(np.max(np.abs(x - y) / np.abs(y)))


def _stiffness(cfg: MissionConfig, run: MethodRun) -> tuple[float, float]:
    """Median and max over the run of ``h k_c,max λmax(D L)``: explicit Euler needs < 2."""
    fld = build_phases(cfg, run.field)[0].field
    lap = fld.graph.laplacian()
    vals = []
    for k in range(0, run.result.times.size, 50):
        t = fld.terms(run.result.states[k])
        d = np.sqrt(t.scale * t.r)
        lam = np.linalg.eigvalsh(d[:, None] * lap * d[None, :]).max()
        vals.append(cfg.dt * fld.kc.max() * lam)
    return float(np.median(vals)), float(np.max(vals))


def _state_dev(a: MethodRun, b: MethodRun) -> float:
    """max |Δ state| / max |state| over the whole record (normwise relative)."""
    x, y = a.result.states, b.result.states
    if x.shape != y.shape:
        return float("inf")
    return float(np.max(np.abs(x - y)) / np.max(np.abs(x)))


def speed(cfg: MissionConfig, duration: float | None, ulp: bool = False) -> dict[FieldKind, MethodRun]:
    """Reference path against the compiled kernels, field by field in this process; with ``ulp``
    also the reference against itself from ξ0 · (1 + 2⁻⁵²) (how far rounding alone moves a run)."""
    from guidance import _kernels

    if duration is not None:
        cfg = dataclasses.replace(cfg, duration=duration, window=(duration * 0.3, duration))
    t0 = time.perf_counter()
    if not _kernels.available():
        print("numba is not installed: no compiled path to time (pip install '.[fast]')")
        return {}
    _kernels.kernels()
    warm = run_mission(dataclasses.replace(cfg, duration=cfg.dt, window=(0.0, cfg.dt)), FieldKind.DNGVF)
    print(f"kernels loaded (compiled, or from numba's cache) in {time.perf_counter() - t0:.1f} s; "
          f"compiled path taken: {warm.result.compiled}")
    print(f"== reference path vs compiled kernels: {cfg.name}, {cfg.robots} robots, "
          f"{cfg.duration:g} s, one process, OPENBLAS_NUM_THREADS="
          f"{os.environ.get('OPENBLAS_NUM_THREADS')} ==")
    print("wall = elapsed seconds, cpu = this process's CPU seconds (the per-core cost; on a shared "
          "machine the wall time also counts the other jobs' turns)")
    print(f"{'field':<8}{'ref wall':>9}{'fast wall':>10}{'ratio':>7}{'ref cpu':>9}{'fast cpu':>9}"
          f"{'ratio':>7}{'evals ref/fast':>16}"
          f"{'state dev':>12}{'avg dev':>11}" + (f"{'1-ulp state':>13}{'1-ulp avg':>11}" if ulp else ""))
    fast_runs: dict[FieldKind, MethodRun] = {}
    tr = tf = cr = cf = 0.0
    worst_s = worst_a = 0.0
    for kind in cfg.fields:
        c0 = time.process_time()
        ref = run_mission(cfg, kind, reference=True)
        c1 = time.process_time()
        fast = run_mission(cfg, kind)
        c2 = time.process_time()
        fast_runs[kind] = fast
        a, b = ref.result.wall_s, fast.result.wall_s
        tr, tf, cr, cf = tr + a, tf + b, cr + c1 - c0, cf + c2 - c1
        ds, da = _state_dev(ref, fast), _dev(fast, ref)
        worst_s, worst_a = max(worst_s, ds), max(worst_a, da)
        ev = f"{ref.result.evaluations}/{fast.result.evaluations}"
        line = (f"{kind.value:<8}{a:>9.2f}{b:>10.2f}{a / b:>7.2f}{c1 - c0:>9.2f}{c2 - c1:>9.2f}"
                f"{(c1 - c0) / (c2 - c1):>7.2f}{ev:>16}{ds:>12.1e}{da:>11.1e}")
        if ulp:
            xi0 = initial_state(cfg) * (1.0 + 2.0**-52)
            res = run(xi0, build_phases(cfg, kind), cfg.duration, dt=cfg.dt, scheme=cfg.scheme,
                      integrator=cfg.integrator, substeps=cfg.substeps, reference=True)
            pert = MethodRun(kind, res, res.averages(*cfg.window))
            line += f"{_state_dev(ref, pert):>13.1e}{_dev(pert, ref):>11.1e}"
        print(line)
    print(f"{'all':<8}{tr:>9.2f}{tf:>10.2f}{tr / tf:>7.2f}{cr:>9.2f}{cf:>9.2f}{cr / cf:>7.2f}{'':>16}"
          f"{worst_s:>12.1e}{worst_a:>11.1e}")
    return fast_runs


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--formation", choices=("taes", "uniform"), default="taes")
    p.add_argument("--duration", type=float, default=None,
                   help="shorten the mission for the speed comparison (s, multiple of dt)")
    p.add_argument("--jobs", type=int, default=min(4, os.cpu_count() or 1))
    p.add_argument("--speed-only", action="store_true", help="only the reference-vs-compiled table")
    p.add_argument("--ulp", action="store_true",
                   help="add the reference's own deviation under a 1-ulp change of the start")
    p.add_argument("--rk4", action="store_true", help="add the fixed-step RK4 reference")
    p.add_argument("--ref-substeps", type=int, default=50, help="RK4 sub-steps per 0.1 s")
    p.add_argument("--ref-fields", default="gvf,dgvf,ngvf,dngvf")
    p.add_argument("--no-reference", action="store_true", help=argparse.SUPPRESS)  # the old default
    p.add_argument("--study", action="store_true", help="threshold and step sensitivity tables")
    args = p.parse_args()
    cfg = load_bundled(f"ablation-{args.formation}")
    head = f"{'':<28}{'avg‖e_s‖':>10}{'|e_c1|':>10}{'|e_c2|':>10}{'wall s':>9}"

    speed(cfg, args.duration, args.ulp)
    if args.speed_only:
        return 0
    print(f"\n== {cfg.name}: {cfg.robots} robots, {cfg.duration:g} s, dt {cfg.dt} s, "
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

    if args.rk4:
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
