"""The link clock of a MAVLink team: time kept at the vehicles' pace, not the wall's.

Every vehicle stamps its telemetry with its own time since boot (``time_boot_ms``). A simulator that
runs slower than it was asked to, a PX4 SITL under load: the vehicles' time and the wall's part, and
guidance integrated on wall time runs ahead of the aircraft. :class:`VehicleClock` keeps the link's
time on the vehicles' stamps, and tells how old each vehicle's information is in that time:

* **One frame for all.** The first vehicle heard is the reference: its stamps are link time plus a
  fixed offset. Another vehicle's offset follows from the wall instants its messages were sent at:
  a message stamped ``b`` by vehicle i was sent at wall ``c_i + b / r``, where ``c_i`` is the least
  ``w − b / r`` over its messages received at wall ``w`` in the last two ``rate_window_s`` windows —
  the one that came with the least delay (NTP's minimum-delay filter). So the order in which the
  sockets are read never makes one vehicle look older than another, and a queue of late messages
  from one vehicle is seen for what it is: old information.
* **The clock** is the freshest stamp heard (in that frame), run on at the vehicles' rate r by at
  most ``lead_s`` while messages keep coming: a simulator that stalls (all its vehicles' clocks stop)
  stops the link's clock too, and no vehicle looks stale for it. When nothing at all has been heard
  for ``silence_s`` of wall time, the clock runs on at r without bound, so staleness and timeouts
  fire when every link is lost. Readings never go back.
* **Rate.** r (vehicle seconds per wall second) is measured per vehicle between the least-delayed
  messages of consecutive windows (a queue of late messages biases neither), the median over the
  vehicles; ``initial_rate`` until the first measurement, about two windows after first contact.
  A change is taken when it exceeds ``rate_tolerance``; each ``c_i`` is carried over exactly.
* After a reboot (stamps back by more than ``resync_s``) a vehicle's ``c_i`` starts again (the
  reference's offset is set so that its new stamp is of now).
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


class _Vehicle:
    """What the clock keeps of one vehicle."""

    __slots__ = ("bucket", "last_boot", "prev", "rate", "rate_at")

    def __init__(self) -> None:
        self.last_boot: float | None = None
        self.rate: float | None = None  # its last measured rate
        self.rate_at = -math.inf  # wall s of that measurement
        # least w − b / r in the current window and in the one before, with the b it was seen at
        self.bucket: tuple[float, float] = (math.inf, 0.0)
        self.prev: tuple[float, float] = (math.inf, 0.0)

    def reset_delay(self) -> None:
        self.bucket = self.prev = (math.inf, 0.0)

    def rescale(self, old: float, new: float) -> None:
        """The least ``w − b / r`` as it is for the rate ``new``, from the sample it was seen at."""
        self.bucket = (self.bucket[0] + self.bucket[1] * (1.0 / old - 1.0 / new), self.bucket[1])
        self.prev = (self.prev[0] + self.prev[1] * (1.0 / old - 1.0 / new), self.prev[1])

    def least(self) -> float:
        return min(self.bucket[0], self.prev[0])


class VehicleClock:
    """Link time (s) for ``n`` vehicles from their ``time_boot`` stamps (see the module docstring).

    ``wall`` is the wall clock (s, monotonic), injectable for tests.
    """

    def __init__(self, n: int, *, initial_rate: float = 1.0, rate_window_s: float = 1.0,
                 rate_tolerance: float = 0.005, resync_s: float = 2.0, lead_s: float = 0.5,
                 silence_s: float = 1.0, wall: Callable[[], float] = time.monotonic) -> None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ClockError(f"a clock needs n >= 1 vehicles, got {n!r}")
        for name, v in (("initial_rate", initial_rate), ("rate_window_s", rate_window_s),
                        ("rate_tolerance", rate_tolerance), ("resync_s", resync_s), ("lead_s", lead_s),
                        ("silence_s", silence_s)):
            if not is_positive_number(v):
                raise ClockError(f"{name} must be a finite number > 0, got {v!r}")
        self._wall = wall
        self._window = float(rate_window_s)
        self._tol = float(rate_tolerance)
        self._resync = float(resync_s)
        self._rate = float(initial_rate)
        self._lead, self._silence = float(lead_s), float(silence_s)
        self._fresh, self._fresh_w = 0.0, wall()  # the freshest stamp (link s) and its wall s
        self._last_w = -math.inf  # wall s of the last message from anyone
        self._ref: int | None = None  # the reference vehicle and its offset (link s − its stamp)
        self._ref_off = 0.0
        self._read = 0.0
        self._bucket_start = wall()
        self._v = [_Vehicle() for _ in range(n)]
        self.resyncs = 0  # vehicles whose stamps jumped back (reboots)

    @property
    def rate(self) -> float:
        """Vehicle seconds per wall second the clock runs at."""
        return self._rate

    @property
    def measured(self) -> bool:
        """A rate has been measured from the vehicles' stamps (else ``initial_rate`` is used)."""
        return any(v.rate is not None for v in self._v)

    def now(self) -> float:
        """Link time (s) now; readings never go back."""
        w = self._wall()
        run = (w - self._fresh_w) * self._rate
        if w - self._last_w < self._silence:
            run = min(run, self._lead)
        self._read = max(self._read, self._fresh + run)
        return self._read

    def heard(self, i: int, boot_s: float) -> float:
        """Vehicle ``i`` sent a message stamped ``boot_s`` (its time since boot, s): the link time it
        was sent at (at most :meth:`now`)."""
        if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < len(self._v):
            raise ClockError(f"no vehicle {i!r} on this clock (it has {len(self._v)})")
        if isinstance(boot_s, bool) or not isinstance(boot_s, int | float) or not math.isfinite(boot_s):
            raise ClockError(f"vehicle {i}: time stamp must be a finite number, got {boot_s!r}")
        now = self.now()
        w = self._wall()
        v = self._v[i]
        if v.last_boot is not None and boot_s < v.last_boot - self._resync:
            self.resyncs += 1  # rebooted: its time since boot starts again
            v.reset_delay()
            if i == self._ref:
                self._ref_off = now - boot_s
        v.last_boot = boot_s
        if self._ref is None:
            self._ref, self._ref_off = i, now - boot_s
        if w - self._bucket_start >= self._window:
            # every vehicle's windows turn at the same instants: offsets compare minima of one span
            # (with a rate still off, each minimum sits at the same end of it)
            self._bucket_start = w
            for x in self._v:
                self._measure(x, w)
                if math.isfinite(x.bucket[0]):  # a silent vehicle keeps its last minimum
                    x.prev = x.bucket
                x.bucket = (math.inf, 0.0)
        c = w - boot_s / self._rate
        if c < v.bucket[0]:
            v.bucket = (c, boot_s)
        off = self._ref_off
        if i != self._ref:
            ref = self._v[self._ref]
            off += (v.least() - ref.least()) * self._rate if math.isfinite(ref.least()) else now - boot_s
        t = boot_s + off
        if t > self._fresh:
            self._fresh, self._fresh_w = t, w
        self._last_w = w
        return min(t, self.now())

    def _measure(self, v: _Vehicle, w: float) -> None:
        """The vehicle's rate from the least-delayed message of each of its last two windows (a
        queue of late messages biases neither), then the team's: the median."""
        (c1, b1), (c2, b2) = v.prev, v.bucket
        if not (math.isfinite(c1) and math.isfinite(c2)):
            return
        w1, w2 = c1 + b1 / self._rate, c2 + b2 / self._rate  # the wall times they were received
        if w2 - w1 < 0.5 * self._window:
            return
        v.rate, v.rate_at = (b2 - b1) / (w2 - w1), w
        recent = [x.rate for x in self._v if x.rate is not None and w - x.rate_at <= 3.0 * self._window]
        rate = statistics.median(recent)
        first = sum(x.rate is not None for x in self._v) == 1 and v.rate is not None
        # a vehicle paused for a whole window says nothing of how fast the others run
        if rate > 0 and (first or abs(rate - self._rate) > self._tol * self._rate):
            for x in self._v:  # each c_i was the least w − b / r for the old r
                x.rescale(self._rate, rate)
            self._rate = rate
