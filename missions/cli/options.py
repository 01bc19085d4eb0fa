"""Command-line value parsers shared by the commands (argparse ``type=``), each refusing with a reason."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from autopilot.modes import MAX_WIND_M_S  # the bound on each --wind component, as the world checks it
from autopilot.validation import is_positive_number

__all__ = ["int_in", "positive_float", "wind_ned"]


def wind_ned(text: str) -> tuple[float, float, float]:
    """``N,E,D`` in m/s: a steady wind (air-mass velocity), each component within the world's bound."""
    bad = f"must be NORTH,EAST,DOWN in m/s (each finite, |x| <= {MAX_WIND_M_S:g}), got {text!r}"
    try:
        parts = tuple(float(x) for x in text.replace(" ", "").split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(bad) from None
    if len(parts) != 3 or not all(math.isfinite(x) and abs(x) <= MAX_WIND_M_S for x in parts):
        raise argparse.ArgumentTypeError(bad)
    return parts


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """A parser of an integer in ``[lo, hi]``."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = lo - 1
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"must be an integer in [{lo}, {hi}], got {text!r}")
        return v

    return parse


def positive_float(hi: float = math.inf) -> Callable[[str], float]:
    """A parser of a finite number in ``(0, hi]``."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not (is_positive_number(v) and v <= hi):
            within = "a finite number > 0" if math.isinf(hi) else f"a number in (0, {hi:g}]"
            raise argparse.ArgumentTypeError(f"must be {within}, got {text!r}")
        return v

    return parse
