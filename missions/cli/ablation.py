"""``dngvf ablation``: the Sec. IV.A ablation (Table I) - four fields, 51 robots, 500 s."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from missions.config.kinds import FieldKind
from missions.config.kinematic import MissionConfig, load_mission
from missions.errors import CommandLineError
from missions.experiments import PAPER_TABLE_I, MethodRun, mission_path, run_fields, with_seed

FORMATIONS = ("taes", "uniform")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "ablation",
        help="the ablation of Sec. IV.A: Table I for GVF, DGVF, NGVF and DNGVF",
        description="Run the four fields on the Appendix A surface (51 robots, 500 s, 10 Hz) and "
        "print the averages over the window beside the paper's Table I.",
    )
    p.add_argument("--formation", choices=FORMATIONS, default="taes",
                   help="TAES lettering (Table I) or robots evenly along τf (default taes)")
    p.add_argument("--seed", type=int, default=None, help="seed of the initial positions")
    p.add_argument("--json", type=Path, metavar="PATH", help="write the averages as JSON")
    p.add_argument("--plots", type=Path, metavar="DIR", help="write PNG figures into DIR")
    p.add_argument("--mission", type=Path, metavar="TOML",
                   help="use this mission file instead of missions/ablation-<formation>.toml")
    p.add_argument("--jobs", type=int, default=min(4, os.cpu_count() or 1),
                   help="processes to spread the four fields over (default: CPU count, max 4)")
    p.add_argument("--quiet", action="store_true", help="no progress bars (they show on a terminal only)")
    p.add_argument("--reference", action="store_true",
                   help="run the numpy reference path instead of the compiled kernels (docs/kinematic.md)")
    p.set_defaults(func=run_ablation)


def run_ablation(args: argparse.Namespace) -> int:
    path = args.mission or mission_path(f"ablation-{args.formation}")
    cfg = with_seed(load_mission(path), args.seed)
    if args.jobs < 1:
        raise CommandLineError(f"--jobs must be >= 1, got {args.jobs}")
    if args.plots is not None:
        args.plots.mkdir(parents=True, exist_ok=True)
    print(f"{cfg.name}: {cfg.robots} robots, {cfg.duration:g} s at {1 / cfg.dt:g} Hz "
          f"({cfg.scheme.value}, {cfg.integrator.value} × {cfg.substeps}), seed "
          f"{cfg.initial.seed}; running {len(cfg.fields)} fields on {args.jobs} process(es)",
          file=sys.stderr)
    start = time.perf_counter()
    runs = run_fields(cfg, jobs=args.jobs, show_progress=not args.quiet, reference=args.reference)
    total = time.perf_counter() - start
    print(format_table(cfg, runs, paper=path.name == "ablation-taes.toml"))
    print(f"wall time {total:.1f} s", file=sys.stderr)
    if args.json is not None:
        write_json(args.json, cfg, runs)
    if args.plots is not None:
        write_plots(args.plots, cfg, runs)
    return 0


def format_table(cfg: MissionConfig, runs: dict[FieldKind, MethodRun], paper: bool) -> str:
    a, b = cfg.window
    head = (f"{cfg.name} (seed {cfg.initial.seed}): averages over [{a:g}, {b:g}] s"
            + ("; paper = Table I" if paper else ""))
    m = cfg.surface.m
    cols = f"{'method':<8}{'avg‖e_s‖ [m]':>14}" + "".join(f"{f'avg|e_c{k + 1}|':>11}" for k in range(m))
    if paper:
        cols += f"{'paper ‖e_s‖':>14}{'|e_c1|':>8}{'|e_c2|':>8}"
    cols += f"{'wall [s]':>10}"
    lines = [head, cols]
    for kind, run in runs.items():
        av = run.averages
        row = f"{kind.value.upper():<8}{av.es:>14.3f}" + "".join(f"{x:>11.3f}" for x in av.ec)
        if paper:
            pe = PAPER_TABLE_I[kind]
            row += f"{pe[0]:>14.2f}{pe[1]:>8.2f}{pe[2]:>8.2f}"
        row += f"{run.result.wall_s:>10.1f}"
        if run.result.diverged_at is not None:
            row += f"  diverged at {run.result.diverged_at:g} s"
        lines.append(row)
    return "\n".join(lines)


def write_json(path: Path, cfg: MissionConfig, runs: dict[FieldKind, MethodRun]) -> None:
    doc = {
        "mission": cfg.name,
        "seed": cfg.initial.seed,
        "window": list(cfg.window),
        "methods": {
            kind.value: {
                "avg_es": _num(run.averages.es),
                **{f"avg_ec{k + 1}": _num(float(x)) for k, x in enumerate(run.averages.ec)},
                "wall_s": run.result.wall_s,
                "diverged_at": run.result.diverged_at,
            }
            for kind, run in runs.items()
        },
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2) + "\n")


def _num(x: float) -> float | None:
    return None if x != x else float(x)  # NaN (a diverged run) -> null


def write_plots(outdir: Path, cfg: MissionConfig, runs: dict[FieldKind, MethodRun]) -> list[Path]:
    from missions.plots import kinematic as plots

    surface = cfg.surface.build()
    out = [plots.errors_vs_time(runs, outdir / f"{cfg.name}-errors.png",
                                title=f"{cfg.name}: mean errors (Figs. 15-16)")]
    last = max(r.result.times[-1] for r in runs.values())
    instants = [t for t in (0.0, 25.0, 100.0, 250.0, last) if t <= last]
    for kind, run in runs.items():
        out.append(plots.formation_snapshots(
            run, surface, outdir / f"{cfg.name}-{kind.value}-formation.png", instants,
            title=f"{cfg.name}: {kind.value.upper()} (Fig. 12)"))
    out.append(plots.formation_virtual(runs, outdir / f"{cfg.name}-virtual.png", last,
                                       title=f"{cfg.name}: formation in (τr, τf)"))
    out.append(plots.reference_points_physical(
        runs, outdir / f"{cfg.name}-reference-points-physical.png",
        title=f"{cfg.name}: reference points ξ*^ph = f(τ*) (Fig. 13)"))
    out.append(plots.reference_points(runs, outdir / f"{cfg.name}-reference-points.png",
                                      title=f"{cfg.name}: reference points τ* (Fig. 14)"))
    for p in out:
        print(f"wrote {p}", file=sys.stderr)
    return out
