"""The public surface checker's catalogue: every built-in surface, with an instance and a τ box.

``check_all_surfaces()`` runs :func:`guidance.surfaces.check_surface` over all of them (as Gymnasium
ships its env checker and runs it over every registered environment); the test suite runs it once
per entry, so a new surface type is covered by adding it here. A user checks their own surface with
``check_surface`` directly.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .curves import C2Profile, Circle, Line
from .ptframe import PTFrameSurface, appendix_a_surface, appendix_b_surface
from .surfaces import CirclePath, Cylinder, Plane, Surface, SurfaceCheck, Torus, check_surface


@dataclass(frozen=True)
class SurfaceEntry:
    """A surface type's example: ``make()`` builds it; τ is sampled in ``[low, high)`` per axis."""

    make: Callable[[], Surface]
    low: tuple[float, ...]
    high: tuple[float, ...]


def _entries() -> dict[str, SurfaceEntry]:
    base = {
        "cylinder": SurfaceEntry(lambda: Cylinder(radius=2.0), (-4.0, -10.0), (4.0, 10.0)),
        "torus": SurfaceEntry(lambda: Torus(10.0, 3.0), (-4.0, -4.0), (4.0, 4.0)),
        "plane": SurfaceEntry(lambda: Plane((1, 2, 3), (1, 0.5, 0), (0, 1, 1)), (-5.0, -5.0),
                              (5.0, 5.0)),
        "circle-path": SurfaceEntry(lambda: CirclePath(1.0, 2.0), (-4.0,), (4.0,)),
    }
    base.update(
        {
            "ptframe-appendix-a": SurfaceEntry(appendix_a_surface, (0.0, 0.0), (28496.0, 2000.0)),
            "ptframe-appendix-b": SurfaceEntry(appendix_b_surface, (0.0, 0.0), (23617.0, 1885.0)),
            "ptframe-line-tube": SurfaceEntry(
                lambda: PTFrameSurface(Line((0, 0, 0), (1, 1, 0.5), domain=(0.0, 10.0)),
                                       Circle(2.0)),
                (0.0, -4.0), (10.0, 4.0),
            ),
            "ptframe-circle-profiles": SurfaceEntry(_circle_with_profiles, (-10.0, -4.0),
                                                    (10.0, 4.0)),
        }
    )
    return base


def _circle_with_profiles() -> PTFrameSurface:
    period = 2 * np.pi / 0.5
    scale = C2Profile(np.linspace(0, period, 6), [1.0, 1.4, 0.8, 1.2, 0.9, 1.0], periodic=True)
    rotation = C2Profile(np.linspace(0, period, 5), [0.0, 0.6, -0.4, 0.3, 0.0], periodic=True)
    return PTFrameSurface(Circle(20.0, rate=0.5), Circle(3.0), scale=scale, rotation=rotation)


SURFACES: Mapping[str, SurfaceEntry] = MappingProxyType(_entries())


def check_all_surfaces(n_points: int = 64, seed: int = 0) -> dict[str, SurfaceCheck]:
    """Run :func:`check_surface` on every registered surface; raises on the first failure."""
    rng = np.random.default_rng(seed)
    out = {}
    for name, entry in SURFACES.items():
        tau = rng.uniform(entry.low, entry.high, size=(n_points, len(entry.low)))
        out[name] = check_surface(entry.make(), tau)
    return out
