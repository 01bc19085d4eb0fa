"""A wind estimate from what every fixed-wing telemetry carries: ground velocity, airspeed, attitude.

The wind triangle: the ground velocity is the air-relative velocity plus the wind,
``v_g = V_a · (cos θ cos ψ, cos θ sin ψ, −sin θ) + w`` (NED), with the air-relative velocity taken
along the body's nose (no sideslip, angle of attack folded into the pitch). Each sample's
``v_g − V_a · d(θ, ψ)`` is low-passed (first order, time constant ``tau_s``): the estimate
converges to a steady wind within ``3 · tau_s`` (95 %), and the errors of the no-sideslip model
(a few tenths of m/s in turns) average out over the turns a formation flies. Only the horizontal
wind is estimated (the vertical is the model's weakest part: the angle of attack); samples below
``min_airspeed_m_s`` (hover, take-off) are ignored.

Beside the estimate it keeps the samples' spread about it, :attr:`WindEstimator.sample_variance`:
each sample's residual ``‖sample − estimate‖²`` (north and east, before the update) low-passed with
the same ``tau_s``. It is the wind's variability (gusts, turbulence) plus the no-sideslip model's
error as the samples see it, not the estimate's error variance (which is smaller by about
``dt / (2 tau_s)`` for independent samples, and not known for correlated ones).
"""

from __future__ import annotations

import math

from .errors import ParameterError
from .validation import check_dt, finite, finite3

__all__ = ["WindEstimator"]


class WindEstimator:
    """Stepper: :meth:`step` with each telemetry sample, :attr:`wind_ned` the estimate (m/s, NED)."""

    def __init__(self, tau_s: float = 10.0, min_airspeed_m_s: float = 8.0) -> None:
        self.tau_s = finite("tau_s", tau_s)
        self.min_airspeed = finite("min_airspeed_m_s", min_airspeed_m_s)
        if self.tau_s <= 0 or self.min_airspeed <= 0:
            raise ParameterError(f"tau_s and min_airspeed_m_s must be > 0, got {tau_s!r}, "
                                 f"{min_airspeed_m_s!r}")
        self.reset()

    def reset(self) -> None:
        self._w: tuple[float, float] | None = None
        self._var = 0.0
        self.samples = 0

    @property
    def wind_ned(self) -> tuple[float, float, float]:
        """The estimate (north, east, 0); zero before the first sample in flight."""
        return (0.0, 0.0, 0.0) if self._w is None else (self._w[0], self._w[1], 0.0)

    @property
    def sample_variance(self) -> float:
        """The samples' spread about the estimate, north + east ((m/s)², see the module docstring);
        0 before the second sample."""
        return self._var

    def step(self, dt: float, velocity_ned: tuple[float, float, float], airspeed: float, pitch: float,
             heading: float) -> tuple[float, float, float]:
        """Take one sample ``dt`` (s) after the last: ground velocity (m/s, NED), airspeed (m/s),
        pitch and NED heading (rad). Returns the estimate."""
        dt = check_dt(dt)
        vn, ve, _ = finite3("velocity_ned", velocity_ned)
        va, theta, psi = finite("airspeed", airspeed), finite("pitch", pitch), finite("heading", heading)
        if va < self.min_airspeed:
            return self.wind_ned
        h = va * math.cos(theta)
        sample = (vn - h * math.cos(psi), ve - h * math.sin(psi))
        if self._w is None:
            self._w = sample
        else:
            k = 1.0 - math.exp(-dt / self.tau_s)
            rn, re = sample[0] - self._w[0], sample[1] - self._w[1]
            self._var += k * (rn * rn + re * re - self._var)
            self._w = (self._w[0] + k * rn, self._w[1] + k * re)
        self.samples += 1
        return self.wind_ned
