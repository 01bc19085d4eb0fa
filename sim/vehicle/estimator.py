"""The simulated firmware's wind estimate: what PX4's EKF2 publishes as ``vehicle_wind`` (and its
MAVLink stream sends as WIND_COV), here from the wind triangle of :mod:`autopilot.wind`.

The estimator sees what the firmware senses — ground velocity, true airspeed, pitch and yaw of the
aircraft state the outer loop flies on — never the air's true wind (``Aircraft.wind_ned``). It takes
a sample at every outer-loop run in fixed-wing flight in the air only: PX4's EKF2 learns the wind
from airspeed and synthetic-sideslip fusion, which it runs in the air in fixed-wing flight only (a
hovering quadplane's nose is not its air-relative course). Out of fixed-wing flight the last
estimate is held for :data:`WIND_TIMEOUT_S`, then dropped, as EKF2 declares its wind states invalid
10 s after both fusions stopped (and starts them again from the next airspeed sample). Without an
estimate :attr:`VehicleWindEstimator.wind_ned` is None, and the endpoint sends no WIND_COV, as PX4
sends none before its EKF estimates the wind. Convergence: 95 % of a steady wind within
``3 tau_s`` (30 s) of fixed-wing flight (``docs/autopilot.md``).
"""

from __future__ import annotations

from autopilot.modes import VtolState
from autopilot.wind import WindEstimator
from sim.aircraft import AircraftState
from sim.vehicle.records import Vec3

__all__ = ["WIND_TIMEOUT_S", "VehicleWindEstimator"]

WIND_TIMEOUT_S = 10.0  # an estimate this long without a sample is dropped (PX4 EKF2's 10 s)


class VehicleWindEstimator:
    """One vehicle's wind estimate; :meth:`step` at every outer-loop run (see the module docstring)."""

    def __init__(self, tau_s: float = 10.0, min_airspeed_m_s: float = 8.0) -> None:
        self._est = WindEstimator(tau_s=tau_s, min_airspeed_m_s=min_airspeed_m_s)
        self._quiet_s = 0.0  # time since the last sample

    @property
    def tau_s(self) -> float:
        """The low-pass time constant (s)."""
        return self._est.tau_s

    @property
    def samples(self) -> int:
        """Samples the estimate holds (fixed-wing, in the air, at or above the minimum airspeed; 0
        again once it was dropped)."""
        return self._est.samples

    @property
    def valid(self) -> bool:
        """There is an estimate: a sample, the last one at most :data:`WIND_TIMEOUT_S` ago."""
        return self._est.samples > 0 and self._quiet_s <= WIND_TIMEOUT_S

    @property
    def wind_ned(self) -> Vec3 | None:
        """The estimate (north, east, 0; m/s, NED: where the air moves to); None without one."""
        return self._est.wind_ned if self.valid else None

    @property
    def variance_horiz(self) -> float | None:
        """The wind-triangle samples' spread about the estimate, north + east ((m/s)²,
        :attr:`autopilot.wind.WindEstimator.sample_variance`); None without an estimate."""
        return self._est.sample_variance if self.valid else None

    def step(self, dt: float, s: AircraftState, vtol_state: VtolState) -> None:
        """One sample ``dt`` (s) after the last outer-loop run, from the sensed state ``s`` (skipped
        unless ``vtol_state`` is fixed-wing and ``s`` is off the ground)."""
        self._quiet_s += dt
        if s.on_ground or vtol_state is not VtolState.FW:
            return
        if self._est.samples and self._quiet_s > WIND_TIMEOUT_S + dt:
            self._est.reset()  # dropped: start again from this sample
        before = self._est.samples
        _, pitch, yaw = s.euler_rad
        self._est.step(dt, s.vel_ned_m_s, s.airspeed_m_s, pitch, yaw)
        if self._est.samples > before:
            self._quiet_s = 0.0
