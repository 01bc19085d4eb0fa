"""Exceptions raised by the autopilot layer.

Every error subclasses a built-in (``ValueError`` or ``TypeError``) so callers can catch either the
specific class or the built-in one. Messages name the offending argument and the problem.
"""

from __future__ import annotations


class AutopilotError(Exception):
    """Base of every autopilot-layer error."""


class ParameterError(AutopilotError, ValueError):
    """A parameter is out of its allowed range, or a pair of limits is inverted (min > max)."""


class NonFiniteError(AutopilotError, ValueError):
    """A measurement or setpoint is NaN or infinite."""


class TimeStepError(AutopilotError, ValueError):
    """A step was asked with ``dt`` that is not finite or not > 0."""


class ShapeError(AutopilotError, ValueError):
    """A vector argument has the wrong length or shape."""


class AutopilotTypeError(AutopilotError, TypeError):
    """An argument has the wrong type (e.g. a string where a number is needed)."""
