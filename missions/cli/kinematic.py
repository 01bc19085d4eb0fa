"""``dngvf kinematic MISSION.toml``: run any kinematic mission file (circle, cylinder, torus...)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from missions.cli.ablation import format_table, write_json
from missions.config.kinds import FieldKind
from missions.config.kinematic import MissionConfig, MissionConfigError, load_mission
from missions.experiments import MethodRun, run_fields, with_seed


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "kinematic",
        help="run a kinematic mission file (missions/data/*.toml) and print its window averages",
    )
    p.add_argument("mission", type=Path, metavar="MISSION.toml")
    p.add_argument("--field", action="append", metavar="NAME",
                   help="run only this field (gvf, dgvf, ngvf, dngvf); repeatable")
    p.add_argument("--seed", type=int, default=None, help="seed of the initial positions")
    p.add_argument("--json", type=Path, metavar="PATH", help="write the averages as JSON")
    p.add_argument("--plots", type=Path, metavar="DIR", help="write PNG figures into DIR")
    p.add_argument("--jobs", type=int, default=1, help="processes to spread the fields over")
    p.add_argument("--quiet", action="store_true", help="no progress bars (they show on a terminal only)")
    p.add_argument("--reference", action="store_true",
                   help="run the numpy reference path instead of the compiled kernels (docs/kinematic.md)")
    p.set_defaults(func=run_kinematic)


def run_kinematic(args: argparse.Namespace) -> int:
    cfg = with_seed(load_mission(args.mission), args.seed)
    fields = cfg.fields
    if args.field:
        picked = []
        for name in args.field:
            try:
                picked.append(FieldKind(name.lower()))
            except ValueError:
                allowed = ", ".join(f.value for f in FieldKind)
                raise MissionConfigError(args.mission, "--field",
                                         f"unknown field {name!r}; expected one of {allowed}") from None
        fields = tuple(picked)
    if args.plots is not None:
        args.plots.mkdir(parents=True, exist_ok=True)
    print(f"{cfg.name}: {cfg.description}", file=sys.stderr)
    runs = run_fields(cfg, fields, jobs=max(1, args.jobs), show_progress=not args.quiet,
                      reference=args.reference)
    print(format_table(cfg, runs, paper=False))
    if args.json is not None:
        write_json(args.json, cfg, runs)
    if args.plots is not None:
        write_plots(args.plots, cfg, runs)
    return 0


def write_plots(outdir: Path, cfg: MissionConfig, runs: dict[FieldKind, MethodRun]) -> list[Path]:
    from missions.plots import kinematic as plots

    surface = cfg.surface.build()
    out = [plots.errors_vs_time(runs, outdir / f"{cfg.name}-errors.png", title=cfg.name)]
    if cfg.surface.m == 1:
        out.append(plots.interaction_ratio(runs, outdir / f"{cfg.name}-rnc.png",
                                           title=f"{cfg.name}: r_n^c"))
    for kind, run in runs.items():
        out.append(plots.trajectories(run, surface, outdir / f"{cfg.name}-{kind.value}-paths.png",
                                      title=f"{cfg.name}: {kind.value.upper()}"))
    for p in out:
        print(f"wrote {p}", file=sys.stderr)
    return out
