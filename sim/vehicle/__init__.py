"""Simulated vehicle firmware: one :class:`Vehicle` per aircraft, doing what a PX4 standard VTOL does.

Split as PX4 splits its firmware, data flowing one way: the :mod:`~sim.vehicle.commander` decides
the state (arming, modes, failsafes), the :mod:`~sim.vehicle.navigator` turns the active mode into
setpoints (take-off, loiter, RTL, land), the :mod:`~sim.vehicle.controllers` (from ``autopilot/``)
fly them; :mod:`~sim.vehicle.offboard` holds the offboard setpoints received,
:mod:`~sim.vehicle.estimator` the firmware's wind estimate (from its sensed state), and
:mod:`~sim.vehicle.vehicle` composes the parts over one :class:`~sim.aircraft.Aircraft`. The modes
and states a vehicle reports (``Mode``, ``VtolState``, ``LandedState``, ``Result``) are
:mod:`autopilot.modes`'s.
"""

from sim.vehicle.records import (
    CommandAck,
    FailsafeAction,
    Quat,
    Vec3,
    VehicleEvent,
    VehicleParams,
    VehicleState,
)
from sim.vehicle.vehicle import Vehicle

__all__ = [
    "CommandAck",
    "FailsafeAction",
    "Quat",
    "Vec3",
    "Vehicle",
    "VehicleEvent",
    "VehicleParams",
    "VehicleState",
]
