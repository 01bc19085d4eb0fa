"""Evaluations per second of each field for n = 8, 51 and 1000 robots on the Appendix A PT-frame
surface and on a torus (ring graph). Prints a table; figures are ratios within one run.

    python bench/bench_fields.py [--repeat SECONDS]
"""

from __future__ import annotations

import argparse
import sys
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout, uninstalled

import guidance as g
from guidance.ptframe import appendix_a_surface


def _state(surface: object, n: int, rng: np.random.Generator) -> np.ndarray:
    tau = np.column_stack([rng.uniform(0, 100, n), rng.uniform(0, 50, n)])
    x = surface.f(tau) + rng.normal(scale=5.0, size=(n, 3))  # type: ignore[attr-defined]
    return np.concatenate([x, tau], axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=float, default=0.3, help="seconds per measurement")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    surfaces = {"appendix-A PT": appendix_a_surface(), "torus": g.Torus(30.0, 10.0)}
    print(f"{'surface':<15}{'n':>6}" + "".join(f"{name:>14}" for name in g.FIELD_NAMES)
          + "   (evaluations/s; µs per evaluation in brackets)")
    for sname, surface in surfaces.items():
        for n in (8, 51, 1000):
            graph = g.Graph.ring(n)
            form = g.Formation.from_offsets(np.zeros(n), np.linspace(0, 40, n))
            xi = _state(surface, n, rng)
            cells = []
            for name in g.FIELD_NAMES:
                field = g.make_field(name, surface=surface, graph=graph, formation=form,
                                     k=0.1, kc=(0.5, 0.2), v=(0.5, 1.0), vc=10.0)
                field(xi)
                number = max(1, int(args.repeat / max(_once(field, xi), 1e-7)))
                best = min(timeit.repeat(lambda f=field, x=xi: f(x), number=number, repeat=5)) / number
                cells.append(f"{1 / best:>8.0f} ({best * 1e6:>5.0f})")
            print(f"{sname:<15}{n:>6}" + "".join(f"{c:>14}" for c in cells))


def _once(field: g.GuidingField, xi: np.ndarray) -> float:
    return min(timeit.repeat(lambda: field(xi), number=3, repeat=3)) / 3


if __name__ == "__main__":
    main()
