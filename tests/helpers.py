"""Plain helper functions shared by the tests (imported as ``from helpers import ...``; conftest.py
puts this directory on ``sys.path``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

# the smallest flight mission file: every table but [mission], [team] and [guidance] takes its defaults
MINIMAL_FLIGHT = """
[mission]
name = "t"

[team]
vehicles = 3

[guidance]
k = [0.002, 0.002, 0.002]
kc = [0.02, 0.01]
v = [0.0, -1.0]
vc = 15.0
"""


def write_file(directory: Path, text: str, name: str = "m.toml") -> Path:
    """Write ``text`` to ``directory / name`` (a mission or plan file for a test) and return the path."""
    p = directory / name
    p.write_text(text)
    return p


def replace_once(text: str, old: str, new: str, count: int = 1) -> str:
    """``text`` with ``old`` replaced by ``new``; ``old`` must occur exactly ``count`` times.

    A test that patches a mission file or an XML by ``str.replace`` silently tests the unpatched
    file when the file's wording changes; this raises instead, naming the text it did not find.
    """
    found = text.count(old)
    if found != count:
        raise AssertionError(
            f"expected {count} occurrence(s) of {old!r} in the text to patch, found {found}"
        )
    return text.replace(old, new)


def appendix_a_point(omega: float) -> tuple[float, float, float]:
    """The Appendix A curve as printed: ``[100 cos 2ω (cos 3ω + 2), 100 sin 2ω (cos 3ω + 2), 10]``."""
    r = 100.0 * (math.cos(3.0 * omega) + 2.0)
    return r * math.cos(2.0 * omega), r * math.sin(2.0 * omega), 10.0


def polygon_length(points: Sequence[Sequence[float]], closed: bool) -> float:
    """Length of the polygon through ``points`` (closing it back to the first when ``closed``),
    summed with ``math.fsum`` (no numpy: an independent reference for the Hermite fit (42))."""
    pts = [tuple(float(c) for c in p) for p in points]
    pairs = zip(pts, pts[1:] + pts[:1] if closed else pts[1:], strict=False)
    return math.fsum(math.dist(p, q) for p, q in pairs)


def tlog_messages(path: Path) -> list[str]:
    """The type of every message pymavlink reads from the tlog at ``path``, to the end (``BAD_DATA``
    for what it cannot parse)."""
    from pymavlink import mavutil

    mlog = mavutil.mavlink_connection(str(path))
    types = []
    while (msg := mlog.recv_match()) is not None:
        types.append(msg.get_type())
    mlog.close()
    return types
