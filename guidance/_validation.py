"""Input checks shared by the guidance layer: shapes, finiteness, positivity, counts."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .errors import GuidanceError, GuidanceTypeError, NonFiniteError, ParameterError, ShapeError


def as_float_array(name: str, value: object, shape: Sequence[int | None] | None = None) -> np.ndarray:
    """Return ``value`` as a float array, checking its shape (``None`` = any length) and finiteness."""
    if type(value) is np.ndarray and value.dtype == np.float64:
        arr = value  # the hot path: already what we need
    else:
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError) as exc:
            raise GuidanceTypeError(
                f"{name} must be a numeric array, got {type(value).__name__}"
            ) from exc
        # integers and floats only: None, strings, booleans and complex numbers are refused rather
        # than turned into NaN, 0/1 or their real part
        if raw.dtype.kind not in "iuf":
            raise GuidanceTypeError(
                f"{name} must be a real numeric array, got {type(value).__name__} of dtype {raw.dtype}"
            )
        arr = raw.astype(float)
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            want is None or want == got for want, got in zip(shape, arr.shape, strict=False)
        )
        if not ok:
            want_s = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            raise ShapeError(f"{name} must have shape {want_s}, got {arr.shape}")
    # a finite sum proves every entry finite (one reduction); a non-finite one may be overflow
    if not np.isfinite(arr.sum()) and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))
        raise NonFiniteError(
            f"{name} holds non-finite values at index {tuple(int(i) for i in bad[0])}"
            f" ({len(bad)} entries in all)"
        )
    return arr


def to_float(value: object) -> float:
    """``float(value)`` for what ``float()`` takes (numbers, numeric strings); ``TypeError`` otherwise."""
    if isinstance(value, (int, float, str, bytes, bytearray)):
        return float(value)
    if hasattr(value, "__float__"):  # numpy scalars and 0-d arrays
        return float(value)
    if hasattr(value, "__index__"):
        return float(value)
    raise TypeError(f"float() argument must be a string or a real number, not {type(value).__name__!r}")


def _number(name: str, value: object) -> float:
    try:
        return to_float(value)
    except (TypeError, ValueError) as exc:
        raise GuidanceTypeError(f"{name} must be a number, got {type(value).__name__}") from exc


def finite(name: str, value: object) -> float:
    """Return ``value`` as a float, requiring it finite (of any sign)."""
    x = _number(name, value)
    if not math.isfinite(x):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return x


def positive(name: str, value: object, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float, requiring it finite and > 0 (or >= 0)."""
    x = _number(name, value)
    if not np.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        rule = ">= 0" if allow_zero else "> 0"
        raise ParameterError(f"{name} must be finite and {rule}, got {value!r}")
    return x


def positive_vector(name: str, value: object, length: int, *, allow_zero: bool = False) -> np.ndarray:
    """Return a length-``length`` vector of positive (or non-negative) finite floats."""
    arr = as_float_array(name, value, (length,))
    bad = arr < 0 if allow_zero else arr <= 0
    if np.any(bad):
        rule = ">= 0" if allow_zero else "> 0"
        raise ParameterError(f"{name} must be {rule} entrywise, got {arr.tolist()}")
    return arr


def count(name: str, value: object, minimum: int = 1, error: type[GuidanceError] = ParameterError) -> int:
    """Return ``value`` as an int, requiring an integer (not a bool) >= ``minimum``; ``error`` is raised
    otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        rule = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise error(f"{name} must be {rule}, got {value!r}")
    return int(value)
