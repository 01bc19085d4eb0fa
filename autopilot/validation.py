"""Scalar input checks: the one "is this a usable number" test of the layers above (``sim``,
``missions``), and the autopilot's own checks (plain floats: these run in every control step)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import TypeGuard, TypeVar

from .errors import AutopilotTypeError, NonFiniteError, ParameterError, ShapeError, TimeStepError

__all__ = [
    "check_dt",
    "checked_params",
    "finite",
    "finite3",
    "is_finite_number",
    "is_number",
    "is_positive_number",
    "ordered",
    "param",
]


def is_number(x: object) -> TypeGuard[int | float]:
    """Whether ``x`` is a real number (int, float or a numpy real), not a bool: ``True`` is no count."""
    return type(x) is float or (isinstance(x, numbers.Real) and not isinstance(x, bool))


def is_finite_number(x: object) -> TypeGuard[int | float]:
    """Whether ``x`` is a real number (:func:`is_number`) with a finite float value."""
    if type(x) is float:
        return x - x == 0.0  # fast path: x - x is NaN for NaN and ±inf
    if not is_number(x):
        return False
    try:
        return math.isfinite(x)
    except OverflowError:  # an int too large for a float
        return False


def is_positive_number(x: object) -> TypeGuard[int | float]:
    """Whether ``x`` is a finite real number > 0 (:func:`is_finite_number`)."""
    return is_finite_number(x) and bool(x > 0)


def _to_float(value: object) -> float:
    """``float(value)`` for what ``float()`` takes (numbers, numeric strings); ``TypeError`` otherwise.
    (guidance has the same conversion; the autopilot layer imports no other layer.)"""
    if isinstance(value, (int, float, str, bytes, bytearray)):
        return float(value)
    if hasattr(value, "__float__"):  # numpy scalars and 0-d arrays
        return float(value)
    if hasattr(value, "__index__"):
        return float(value)
    raise TypeError(f"float() argument must be a string or a real number, not {type(value).__name__!r}")


def _number(label: str, value: object) -> float:
    """``value`` as a float; :class:`AutopilotTypeError` (naming ``label``) for what is not a number,
    numeric strings included (``float("5")`` would pass silently)."""
    if isinstance(value, str | bytes):
        raise AutopilotTypeError(f"{label} must be a number, got {type(value).__name__}")
    try:
        return _to_float(value)
    except (TypeError, ValueError) as exc:
        raise AutopilotTypeError(f"{label} must be a number, got {type(value).__name__}") from exc


def finite(name: str, value: object) -> float:
    """Return ``value`` as a float, requiring it finite."""
    if type(value) is float and value - value == 0.0:  # fast path: x - x is NaN for NaN and ±inf
        return value
    x = _number(name, value)
    if not math.isfinite(x):
        raise NonFiniteError(f"{name} must be finite, got {x!r}")
    return x


def finite3(name: str, value: Sequence[float]) -> tuple[float, float, float]:
    """Return a length-3 sequence as three finite floats."""
    if type(value) is tuple and len(value) == 3:  # fast path: three floats whose sum is finite
        a, b, c = value  # (±inf and NaN carry into the sum; an overflowing sum takes the slow path)
        if type(a) is float and type(b) is float and type(c) is float and (a + b + c) - (a + b + c) == 0.0:
            return (a, b, c)
    try:
        n = len(value)
    except TypeError as exc:
        raise AutopilotTypeError(f"{name} must be a length-3 sequence, got {type(value).__name__}") from exc
    if n != 3:
        raise ShapeError(f"{name} must have length 3, got {n}")
    return finite(f"{name}[0]", value[0]), finite(f"{name}[1]", value[1]), finite(f"{name}[2]", value[2])


def check_dt(dt: object) -> float:
    """Return ``dt`` as a float, requiring it finite and > 0 (a bad clock is a caller bug)."""
    if type(dt) is float and dt > 0.0 and dt - dt == 0.0:  # fast path
        return dt
    x = _number("dt", dt)
    if not (math.isfinite(x) and x > 0.0):
        raise TimeStepError(f"dt must be finite and > 0, got {x!r}")
    return x


def param(owner: str, name: str, value: object, *, lo: float | None = None, hi: float | None = None,
          lo_open: bool = False) -> float:
    """Check one dataclass field: finite and within ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
    if isinstance(value, bool):  # True would pass as 1.0 silently
        raise AutopilotTypeError(f"{owner}.{name} must be a number, got bool")
    x = _number(f"{owner}.{name}", value)
    if not math.isfinite(x):
        raise ParameterError(f"{owner}.{name} must be finite, got {x!r}")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        rule = ">" if lo_open else ">="
        raise ParameterError(f"{owner}.{name} must be {rule} {lo}, got {x!r}")
    if hi is not None and x > hi:
        raise ParameterError(f"{owner}.{name} must be <= {hi}, got {x!r}")
    return x


def ordered(owner: str, lo_name: str, lo: float, hi_name: str, hi: float, *, strict: bool = False) -> None:
    """Reject an inverted pair of limits (``lo > hi``, or ``lo >= hi`` with ``strict``)."""
    if lo > hi or (strict and lo == hi):
        rule = "<" if strict else "<="
        raise ParameterError(
            f"{owner}: {lo_name} ({lo!r}) must be {rule} {hi_name} ({hi!r}); the limits are inverted"
        )


_P = TypeVar("_P")


def checked_params(params: object, cls: type[_P]) -> _P:
    """A controller's parameters: ``params``, or ``cls()`` for None; anything but a ``cls`` is refused."""
    p = cls() if params is None else params
    if not isinstance(p, cls):
        raise ParameterError(f"params must be {cls.__name__}, got {type(p).__name__}")
    return p
