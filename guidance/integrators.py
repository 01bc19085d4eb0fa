"""Fixed-step integrators of the virtual coordinates τ shared by the kinematic runner and the flight
client, both of which hold the robots' velocity over a guidance period."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["rk4_substeps"]


def rk4_substeps(rate: Callable[[np.ndarray, np.ndarray], np.ndarray], x0: np.ndarray, vel: np.ndarray,
                 tau: np.ndarray, h: float, n: int) -> np.ndarray:
    """τ after ``h`` seconds of ``τ̇ = rate(x0 + s · vel, τ)``: classic RK4 on ``n`` equal sub-steps.

    ``x0`` and ``vel`` are (robots, d) positions and held velocities, ``tau`` (robots, k); ``rate``
    maps positions and τ to τ̇ of the shape of ``tau``."""
    hs = h / n
    for j in range(n):
        xa = x0 + (j * hs) * vel
        xm, xb = xa + 0.5 * hs * vel, xa + hs * vel
        k1 = rate(xa, tau)
        k2 = rate(xm, tau + 0.5 * hs * k1)
        k3 = rate(xm, tau + 0.5 * hs * k2)
        k4 = rate(xb, tau + hs * k3)
        tau = tau + (hs / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return tau
