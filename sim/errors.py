"""Exceptions raised by the simulation layer.

Every error subclasses ``ValueError`` so callers can catch either the specific class or the built-in
one; messages name the offending argument or file (a wrong type is reported as a bad value too).
"""

from __future__ import annotations


class SimError(Exception):
    """Base of every simulation-layer error."""


class AircraftError(SimError, ValueError):
    """An aircraft model cannot be used (base of the model errors below)."""


class UnknownAircraftError(AircraftError):
    """No model folder of that name exists under the aircraft folder."""


class MalformedAircraftError(AircraftError):
    """The model folder exists but JSBSim cannot load it, or it lacks what the wrapper needs."""


class ControlError(SimError, ValueError):
    """A control command is non-finite, out of range or of the wrong length."""


class PhysicsStepError(SimError, ValueError):
    """A physics time step is not a number in (0, 1/200] s."""


class AtmosphereError(SimError, ValueError):
    """A wind or turbulence setting is non-finite, out of range or of the wrong type."""


class SimDivergedError(SimError, ValueError):
    """The flight dynamics produced a non-finite state; the vehicle cannot be controlled further."""


class InitialConditionError(SimError, ValueError):
    """Initial conditions are non-finite or out of range."""


class SetpointError(SimError, ValueError):
    """An offboard setpoint is non-finite, out of range or malformed; it is refused, never used."""


class VehicleParamError(SimError, ValueError):
    """A vehicle (firmware) parameter is non-finite or out of range."""


class WorldConfigError(SimError, ValueError):
    """A world configuration is inconsistent or out of range."""


class UnknownVehicleError(SimError, ValueError, IndexError):
    """No vehicle with that index exists in the world."""
