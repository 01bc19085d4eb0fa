"""``dngvf demo``: five robots on a torus under each of the four fields, errors side by side."""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

import guidance as g
from autopilot.validation import is_positive_number


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="built-in demo: the four fields on a torus (no files needed)")
    p.add_argument("--robots", type=int, default=5, help="team size (default 5)")
    p.add_argument("--duration", type=float, default=60.0, help="simulated seconds (default 60)")
    p.add_argument("--seed", type=int, default=0, help="seed of the initial positions")
    p.set_defaults(func=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    n = args.robots
    if n < 2:
        raise g.ParameterError(f"--robots must be >= 2, got {n}")
    if not is_positive_number(args.duration):
        raise g.ParameterError(f"--duration must be a finite number > 0, got {args.duration}")
    surface = g.Torus(major_radius=30.0, minor_radius=10.0)
    graph = g.Graph.ring(n)
    formation = g.Formation.from_offsets(np.zeros(n), np.linspace(0, 2 * np.pi, n, endpoint=False))
    rng = np.random.default_rng(args.seed)
    tau0 = np.zeros((n, 2))
    xi0 = np.concatenate([surface.f(tau0) + rng.uniform(-15, 15, (n, 3)), tau0], axis=1)
    half = args.duration / 2
    print(
        f"{n} robots on a torus (R = 30 m, r = 10 m), ring graph, v_c = 10 m/s, "
        f"{args.duration:g} s; errors averaged over [{half:g}, {args.duration:g}] s",
    )
    print(f"{'field':<7}{'avg ‖e_s‖ [m]':>15}{'avg |e_c1|':>12}{'avg |e_c2|':>12}{'wall [s]':>10}")
    for name in g.FIELD_NAMES:
        field = g.make_field(name, surface=surface, graph=graph, formation=formation,
                             k=0.1, kc=(0.5, 0.2), v=(0.0, 1.0), vc=10.0)
        start = time.perf_counter()
        print(f"  running {name} ...", file=sys.stderr, flush=True)
        times = np.linspace(0, args.duration, int(args.duration * 10) + 1)
        sol = solve_ivp(lambda t, y, f=field: f(y.reshape(n, 5)).ravel(), (0, args.duration),
                        xi0.ravel(), t_eval=times, method="RK45", rtol=1e-7, atol=1e-9)
        if not sol.success:
            raise RuntimeError(f"integration of {name} failed: {sol.message}")
        states = sol.y.T.reshape(-1, n, 5)
        es = np.linalg.norm(states[:, :, :3] - surface.f(states[:, :, 3:].reshape(-1, 2)).reshape(
            -1, n, 3), axis=2).mean(axis=1)
        ec = np.abs(np.stack([field.coordination_error(s[:, 3:]) for s in states])).mean(axis=1)
        window = times >= half
        wall = time.perf_counter() - start
        print(f"{name:<7}{es[window].mean():>15.4f}{ec[window, 0].mean():>12.4f}"
              f"{ec[window, 1].mean():>12.4f}{wall:>10.2f}")
    return 0
