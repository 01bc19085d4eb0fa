"""``dngvf plan``: plan an obstacle-free PT-frame surface (Remark 5) from a mission's planning section.

Exit status: 0 when the planned surface clears ``d_safe``, 3 when planning ended without a clear
surface (infeasible or iteration limit; the report says which and where), 1 on bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from guidance.planning import PlanResult, plan_surface
from missions.config.plan import PlanConfig, load_plan
from missions.data import PLANS_DIR
from missions.errors import CommandLineError
from missions.progress import bar

NOT_CLEAR = 3
PLOT_SUFFIXES = ("top", "3d", "profiles", "clearance")  # NAME-<suffix>.png, missions/plots/planning.py


def plot_paths(outdir: Path, cfg: PlanConfig) -> list[Path]:
    """The figures ``--plots`` writes for ``cfg``."""
    return [outdir / f"{cfg.name}-{suffix}.png" for suffix in PLOT_SUFFIXES]


def check_outputs(cfg: PlanConfig, plots: Path | None, json_path: Path | None) -> None:
    """Refuse outputs that exist (before planning): nothing already written is overwritten."""
    if json_path is not None and json_path.exists():
        raise FileExistsError(f"{json_path}: exists; it is never overwritten — choose another --json "
                              f"or remove it")
    if plots is not None:
        if plots.exists() and not plots.is_dir():
            raise FileExistsError(f"{plots}: exists and is not a directory; choose another --plots")
        there = [q.name for q in plot_paths(plots, cfg) if q.exists()]
        if there:
            raise FileExistsError(f"{plots}: already holds {', '.join(there)}; figures are never "
                                  f"overwritten — choose another --plots or remove them")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plan",
        help="plan k(τr), β(τr) of a PT-frame surface so that it clears the mission's obstacles",
        description="Remark 5: start from k = 1, β = 0, fix the worst cross-section, insert its "
        "(τr, k, β) as a knot of the C² profiles, repeat until the sampled surface clears d_safe. "
        "MISSION is a TOML file with [planning] and [[obstacle]] tables, or the name of one in "
        "missions/data/plans/.",
    )
    p.add_argument("mission", metavar="MISSION.toml", help="mission file (or a missions/data/plans/ name)")
    p.add_argument("--plots", type=Path, metavar="DIR",
                   help="write PNG figures into DIR (refused if they exist there)")
    p.add_argument("--json", type=Path, metavar="PATH",
                   help="write the result as JSON (refused if PATH exists)")
    p.add_argument("--max-iterations", type=int, metavar="N", help="override planning.max_iterations")
    p.add_argument("--quiet", action="store_true", help="no progress bar (it shows on a terminal only)")
    p.set_defaults(func=run_plan)


def resolve(name: str) -> Path:
    """A path as given, else ``missions/data/plans/<name>.toml`` for a bundled plan name."""
    p = Path(name)
    if p.exists() or p.suffix:
        return p
    return PLANS_DIR / f"{name}.toml"


def run_plan(args: argparse.Namespace) -> int:
    cfg = load_plan(resolve(args.mission))
    check_outputs(cfg, args.plots, args.json)
    st = cfg.settings
    if args.max_iterations is not None:
        if args.max_iterations < 0:
            raise CommandLineError(f"--max-iterations must be >= 0, got {args.max_iterations}")
        from dataclasses import replace

        st = replace(st, max_iterations=args.max_iterations)
    print(f"{cfg.name}: {len(cfg.obstacles)} obstacles, d_safe {st.d_safe:g} m, "
          f"k in [{st.k_min:g}, {st.k_max:g}], |β| <= {math.degrees(st.beta_max):g}°", file=sys.stderr)
    with bar(f"{cfg.name}: planning", None, unit=" iterations", quiet=args.quiet) as progress:

        def iterated(i: int) -> None:
            progress.update(i - progress.n)

        res = plan_surface(cfg.build_reference(), cfg.build_formation(), cfg.obstacles, st,
                           progress=iterated)
    print(format_report(cfg, res))
    if args.json is not None:
        write_json(args.json, cfg, res)
        print(f"wrote {args.json}", file=sys.stderr)
    if args.plots is not None:
        from missions.plots import planning as plan_plots

        for path in plan_plots.write_all(args.plots, cfg, res):
            print(f"wrote {path}", file=sys.stderr)
    return 0 if res.clear else NOT_CLEAR


def _deg(x: float) -> float:
    return math.degrees(x)


def format_report(cfg: PlanConfig, res: PlanResult) -> str:
    lines = [
        f"{cfg.name}: sampling {res.n_tau_r} τr × {res.n_tau_f} τf "
        f"(guard <= {res.sampling_guard_m:.2f} m)",
        f"{'it':>3} {'worst [m]':>10} {'τr*':>10}  {'obstacle':<12} {'action':<10} "
        f"{'knot τr':>10} {'k':>13} {'β [°]':>15}",
    ]
    for h in res.history:
        row = (f"{h.iteration:>3} {h.worst_clearance_m:>10.3f} {h.tau_r:>10.1f}  {h.obstacle:<12} "
               f"{h.action:<10}")
        if not math.isnan(h.k):
            row += (f" {h.knot_tau_r:>10.1f} {h.k_before:>6.3f}→{h.k:<6.3f} "
                    f"{_deg(h.beta_before):>7.2f}→{_deg(h.beta):<7.2f}")
        elif not math.isnan(h.knot_tau_r):
            row += f" {h.knot_tau_r:>10.1f}"
        lines.append(row)
    planned = res.planned_knots
    ks = [kn.k for kn in planned] or [1.0]
    bs = [_deg(kn.beta) for kn in planned] or [0.0]
    verdict = "CLEAR" if res.clear else f"NOT CLEAR ({res.status})"
    lines += [
        f"{verdict}: {res.message}",
        f"min clearance {res.initial_min_clearance_m:.3f} m (k = 1, β = 0) -> "
        f"{res.min_clearance_m:.3f} m planned; d_safe {res.d_safe:g} m; reference curve "
        f"{res.reference_min_clearance_m:.3f} m",
        f"{res.iterations} iterations, {len(planned)} planned knots (k {min(ks):.3f}..{max(ks):.3f}, "
        f"β {min(bs):.1f}..{max(bs):.1f}°), {len(res.knots)} knots with anchors, "
        f"wall time {res.wall_s:.2f} s",
    ]
    for c in res.collisions:
        lines.append(f"still colliding: {c.obstacle}: clearance {c.clearance_m:.3f} m at "
                     f"({c.point[0]:.1f}, {c.point[1]:.1f}, {c.point[2]:.1f}), τr in "
                     f"[{c.tau_r_min:.1f}, {c.tau_r_max:.1f}]")
    return "\n".join(lines)


def _num(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def result_dict(cfg: PlanConfig, res: PlanResult) -> dict[str, Any]:
    st = res.settings
    return {
        "mission": cfg.name,
        "clear": bool(res.clear),
        "status": res.status,
        "message": res.message,
        "min_clearance_m": _num(res.min_clearance_m),
        "initial_min_clearance_m": _num(res.initial_min_clearance_m),
        "reference_min_clearance_m": _num(res.reference_min_clearance_m),
        "d_safe": res.d_safe,
        "sampling_guard_m": res.sampling_guard_m,
        "iterations": res.iterations,
        "wall_s": res.wall_s,
        "sampling": {"tau_r": res.n_tau_r, "tau_f": res.n_tau_f},
        "settings": {"k_min": st.k_min, "k_max": st.k_max, "beta_max_deg": _deg(st.beta_max),
                     "spacing_m": st.spacing_m, "transition_m": st.transition_m,
                     "window_m": st.window_m, "margin_m": st.margin_m,
                     "max_iterations": st.max_iterations},
        "knots": [{"tau_r": kn.tau_r, "k": kn.k, "beta": kn.beta, "kind": kn.kind}
                  for kn in res.knots],
        "history": [{"iteration": h.iteration, "worst_clearance_m": _num(h.worst_clearance_m),
                     "tau_r": _num(h.tau_r), "obstacle": h.obstacle, "action": h.action,
                     "knot_tau_r": _num(h.knot_tau_r), "k": _num(h.k), "beta": _num(h.beta)}
                    for h in res.history],
        "collisions": [{"obstacle": c.obstacle, "clearance_m": c.clearance_m,
                        "tau_r_range": [c.tau_r_min, c.tau_r_max], "point": list(c.point)}
                       for c in res.collisions],
        "obstacles": [o.name for o in cfg.obstacles],
    }


def write_json(path: Path, cfg: PlanConfig, res: PlanResult) -> None:
    if path.exists():
        raise FileExistsError(f"{path}: exists; it is never overwritten — choose another --json")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result_dict(cfg, res), indent=2) + "\n")
