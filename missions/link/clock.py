"""The link clock of a MAVLink team: time kept from the vehicles' own clocks, not from the wall.

Every vehicle stamps its telemetry with its own time since boot (``time_boot_ms``). A simulator that
runs slower than it was asked to, a PX4 SITL under load, a radio that stalls: in each case the
vehicles' time and the wall's part, and guidance integrated on wall time runs ahead of the aircraft.
:class:`VehicleClock` keeps the link's time on the vehicles' time instead:

* vehicle ``i``'s stamps are mapped onto link time by an offset fixed when it is first heard (each
  vehicle booted at its own instant): its first stamp is the link time of that wall instant. The
  vehicles first heard before the rate was measured had that instant guessed at ``initial_rate``;
  their offsets are set again once, from the measured rate, so that a wrong guess leaves no vehicle
  looking older than another. An offset is also set again when the vehicle's stamps jump back by
  more than ``resync_s`` (a reboot);
* between stamps the clock runs at the vehicles' measured rate (vehicle seconds per wall second,
  the median over the vehicles of ``Δtime_boot / Δwall`` over ``rate_window_s`` of wall time), so it
  keeps running when every vehicle falls silent — staleness and timeouts still fire;
* the clock is the freshest stamp run on at that rate since it was heard; a reading never goes back
  (when the run-on has gone ahead of the vehicles, readings wait for them).

Before the first rate has been measured (about ``rate_window_s`` after first contact) the clock runs
at ``initial_rate`` (the speed the simulator was asked for; 1 for PX4 or an aircraft).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable

from autopilot.validation import is_positive_number

__all__ = ["ClockError", "VehicleClock"]


class ClockError(ValueError):
    """A clock was built or fed with invalid arguments."""


class VehicleClock:
    """Link time (s) for ``n`` vehicles from their ``time_boot`` stamps (see the module docstring).

    ``wall`` is the wall clock (s, monotonic), injectable for tests.
    """

    def __init__(self, n: int, *, initial_rate: float = 1.0, rate_window_s: float = 1.0,
                 resync_s: float = 2.0, wall: Callable[[], float] = time.monotonic) -> None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ClockError(f"a clock needs n >= 1 vehicles, got {n!r}")
        for name, v in (("initial_rate", initial_rate), ("rate_window_s", rate_window_s),
                        ("resync_s", resync_s)):
            if not is_positive_number(v):
                raise ClockError(f"{name} must be a finite number > 0, got {v!r}")
        self._wall = wall
        self._window = float(rate_window_s)
        self._resync = float(resync_s)
        self._rate = float(initial_rate)
        # the freshest stamp heard (link time) and the wall time it was heard: the clock runs on from it
        self._anchor_t = 0.0
        self._anchor_w = wall()
        self._read = 0.0  # the latest reading: readings never go back
        self._offset: list[float | None] = [None] * n  # link time − vehicle time
        self._last_boot: list[float | None] = [None] * n
        self._window_start: list[tuple[float, float] | None] = [None] * n  # (boot s, wall s)
        self._rates: list[tuple[float, float] | None] = [None] * n  # (rate, wall s measured)
        self._first: list[tuple[float, float] | None] = [None] * n  # (boot s, wall s) when first heard
        self._last_wall: list[float] = [0.0] * n
        self._start: tuple[float, float] | None = None  # (link s, wall s) of the first stamp heard
        self._aligned = False
        self.resyncs = 0  # offsets set again after a vehicle's clock jumped back

    @property
    def rate(self) -> float:
        """Vehicle seconds per wall second the clock runs at between stamps."""
        return self._rate

    @property
    def measured(self) -> bool:
        """A rate has been measured from the vehicles' stamps (else ``initial_rate`` is used)."""
        return any(r is not None for r in self._rates)

    def now(self) -> float:
        """Link time (s) now: the freshest stamp, run on at :attr:`rate` since it was heard. When that
        runs ahead of the vehicles (a rate guessed too high) the reading waits for them, never goes back."""
        self._read = max(self._read, self._anchor_t + (self._wall() - self._anchor_w) * self._rate)
        return self._read

    def heard(self, i: int, boot_s: float) -> float:
        """Vehicle ``i`` sent a message stamped ``boot_s`` (its time since boot, s): the link time of
        that stamp (earlier than :meth:`now` when the message is older than the freshest heard)."""
        if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < len(self._offset):
            raise ClockError(f"no vehicle {i!r} on this clock (it has {len(self._offset)})")
        if isinstance(boot_s, bool) or not isinstance(boot_s, int | float) or not math.isfinite(boot_s):
            raise ClockError(f"vehicle {i}: time stamp must be a finite number, got {boot_s!r}")
        w = self._wall()
        last = self._last_boot[i]
        off = self._offset[i]
        if off is None or (last is not None and boot_s < last - self._resync):
            if off is not None:
                self.resyncs += 1
            off = self._offset[i] = self.now() - boot_s  # first heard, or rebooted: it is "now"
            self._window_start[i] = (boot_s, w)
            self._first[i] = (boot_s, w)
            if self._start is None:
                self._start = (off + boot_s, w)
        self._last_boot[i] = boot_s
        self._last_wall[i] = w
        self._measure(i, boot_s, w)
        off = self._offset[i]
        assert off is not None
        t = boot_s + off
        if t >= self._anchor_t:
            self._anchor_t, self._anchor_w = t, w
        return t

    def _measure(self, i: int, boot_s: float, w: float) -> None:
        start = self._window_start[i]
        if start is None or boot_s < start[0]:
            self._window_start[i] = (boot_s, w)
            return
        if w - start[1] < self._window:
            return
        self._rates[i] = ((boot_s - start[0]) / (w - start[1]), w)
        self._window_start[i] = (boot_s, w)
        recent = [r for r, at in (x for x in self._rates if x is not None) if w - at <= 3.0 * self._window]
        rate = statistics.median(recent) if recent else self._rate
        if rate > 0:  # a vehicle paused for a whole window says nothing of how fast the others run
            self._rate = rate
            if not self._aligned:
                self._aligned = True
                self._align()

    def _align(self) -> None:
        """Offsets of the vehicles heard so far from the measured rate: vehicle i's first stamp is the
        link time of its first wall instant, ``t_start + (w_i − w_start) · rate``."""
        assert self._start is not None
        t0, w0 = self._start
        fresh = -math.inf
        for i, first in enumerate(self._first):
            last = self._last_boot[i]
            if first is None or last is None:
                continue
            off = t0 + (first[1] - w0) * self._rate - first[0]
            self._offset[i] = off
            if last + off > fresh:
                fresh, self._anchor_w = last + off, self._last_wall[i]
        self._anchor_t = fresh
