"""Scalar input checks shared by the autopilot layer (plain floats: these run in every control step)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from .errors import AutopilotTypeError, NonFiniteError, ParameterError, ShapeError, TimeStepError


def _to_float(value: object) -> float:
    """``float(value)`` for what ``float()`` takes (numbers, numeric strings); ``TypeError`` otherwise."""
    if isinstance(value, (int, float, str, bytes, bytearray)):
        return float(value)
    if hasattr(value, "__float__"):  # numpy scalars and 0-d arrays
        return float(value)
    if hasattr(value, "__index__"):
        return float(value)
    raise TypeError(f"float() argument must be a string or a real number, not {type(value).__name__!r}")


def finite(name: str, value: object) -> float:
    """Return ``value`` as a float, requiring it finite."""
    if type(value) is float and value - value == 0.0:  # fast path: x - x is NaN for NaN and ±inf
        return value
    if isinstance(value, str | bytes):  # float("5") would pass silently
        raise AutopilotTypeError(f"{name} must be a number, got {type(value).__name__}")
    try:
        x = _to_float(value)
    except (TypeError, ValueError) as exc:
        raise AutopilotTypeError(f"{name} must be a number, got {type(value).__name__}") from exc
    if not math.isfinite(x):
        raise NonFiniteError(f"{name} must be finite, got {x!r}")
    return x


def finite3(name: str, value: Sequence[float]) -> tuple[float, float, float]:
    """Return a length-3 sequence as three finite floats."""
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
    if isinstance(dt, str | bytes):
        raise AutopilotTypeError(f"dt must be a number, got {type(dt).__name__}")
    try:
        x = _to_float(dt)
    except (TypeError, ValueError) as exc:
        raise AutopilotTypeError(f"dt must be a number, got {type(dt).__name__}") from exc
    if not (math.isfinite(x) and x > 0.0):
        raise TimeStepError(f"dt must be finite and > 0, got {x!r}")
    return x


def param(owner: str, name: str, value: object, *, lo: float | None = None, hi: float | None = None,
          lo_open: bool = False) -> float:
    """Check one dataclass field: finite and within ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
    if isinstance(value, str | bytes | bool):  # True would pass as 1.0 silently
        raise AutopilotTypeError(f"{owner}.{name} must be a number, got {type(value).__name__}")
    try:
        x = _to_float(value)
    except (TypeError, ValueError) as exc:
        raise AutopilotTypeError(f"{owner}.{name} must be a number, got {type(value).__name__}") from exc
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
