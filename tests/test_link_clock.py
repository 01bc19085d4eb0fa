"""The MAVLink link's clock runs on the vehicles' time stamps, not on the wall (VehicleClock)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from missions.link.clock import ClockError, VehicleClock


class Wall:
    def __init__(self) -> None:
        self.t = 5000.0

    def __call__(self) -> float:
        return self.t


def fly(clock: VehicleClock, wall: Wall, rates: list[float], boots: list[float], wall_s: float,
        period_s: float = 0.02, heard: tuple[int, ...] | None = None) -> list[float]:
    """Vehicles i stamp messages every ``period_s`` of wall time, their clocks at ``rates[i]`` × wall;
    returns the vehicle times after ``wall_s``."""
    who = range(len(rates)) if heard is None else heard
    for _ in range(round(wall_s / period_s)):
        wall.t += period_s
        for i in range(len(rates)):
            boots[i] += rates[i] * period_s
        for i in who:
            clock.heard(i, boots[i])
    return boots


@pytest.mark.parametrize("rate", [0.3, 1.0, 4.9, 37.0])
def test_link_time_follows_the_vehicles_not_the_wall(rate: float) -> None:
    # a simulator asked for 1× (initial_rate 1) that runs at `rate`: after the rate window the clock
    # runs at the vehicles' rate; over 10 s of wall the link's time and the vehicles' agree to within
    # one stamp period (the run-on between two stamps), whether the initial 1x guess was low or high
    wall = Wall()
    clock = VehicleClock(2, wall=wall, rate_window_s=1.0)
    boots = [12.0, 3.0]  # booted at different instants
    t0 = clock.now()
    fly(clock, wall, [rate, rate], boots, 0.02)
    v0 = list(boots)
    fly(clock, wall, [rate, rate], boots, 10.0)
    assert clock.rate == pytest.approx(rate, rel=1e-9)  # stamps exact here: the estimate is exact
    assert clock.measured
    elapsed_vehicle = boots[0] - v0[0]
    # the first stamp was mapped onto the initial 1x run-on (0.02 s); then stamp for stamp
    assert clock.now() - t0 == pytest.approx(elapsed_vehicle + 0.02, abs=rate * 0.02 + 1e-9)


def test_the_clock_runs_on_when_every_vehicle_falls_silent() -> None:
    # staleness must still fire when nobody is heard: the clock keeps the measured rate (5x)
    wall = Wall()
    clock = VehicleClock(1, wall=wall)
    boots = fly(clock, wall, [5.0], [0.0], 3.0)
    t = clock.now()
    wall.t += 2.0
    assert clock.now() - t == pytest.approx(10.0, rel=1e-9)
    # heard again: its stamps are behind the run-on clock, which does not go back
    later = clock.now()
    assert clock.heard(0, boots[0] + 0.5) <= clock.now() == pytest.approx(later)


def test_one_vehicle_silent_the_clock_follows_the_others() -> None:
    wall = Wall()
    clock = VehicleClock(2, wall=wall)
    boots = fly(clock, wall, [2.0, 2.0], [0.0, 0.0], 2.0)
    t = clock.now()
    fly(clock, wall, [2.0, 2.0], boots, 3.0, heard=(1,))
    assert clock.now() - t == pytest.approx(6.0, abs=0.05)


def test_a_reboot_resynchronises_and_the_clock_stays_monotonic() -> None:
    wall = Wall()
    clock = VehicleClock(1, wall=wall, resync_s=2.0)
    boots = fly(clock, wall, [1.0], [100.0], 2.0)
    before = clock.now()
    wall.t += 0.02
    t = clock.heard(0, 0.5)  # rebooted: its time since boot starts again
    assert clock.resyncs == 1 and t == pytest.approx(before + 0.02)
    fly(clock, wall, [1.0], [0.5], 1.0)
    assert clock.now() == pytest.approx(before + 1.02, abs=0.03)
    assert boots[0] > 100.0


def test_clock_is_monotonic_under_jittered_stamps() -> None:
    # messages arrive late and out of order by up to 50 ms: the clock never reads backwards
    rng = np.random.default_rng(7)
    wall = Wall()
    clock = VehicleClock(3, wall=wall)
    last = clock.now()
    vt = 0.0
    for _ in range(3000):
        wall.t += float(rng.uniform(0.0, 0.01))
        vt += 0.01 * 3.0
        clock.heard(int(rng.integers(3)), vt - float(rng.uniform(0.0, 0.05)))
        now = clock.now()
        assert now >= last - 1e-12
        last = now
    assert clock.rate == pytest.approx(3.0 / 0.5, rel=0.1)  # stamps 0.03 s per 0.005 s mean wall step


@pytest.mark.parametrize(("kw", "match"), [
    ({"n": 0}, "n >= 1"), ({"n": True}, "n >= 1"), ({"n": 1, "initial_rate": 0.0}, "initial_rate"),
    ({"n": 1, "rate_window_s": math.nan}, "rate_window_s"), ({"n": 1, "resync_s": -1.0}, "resync_s")])
def test_clock_refuses_bad_arguments(kw: dict, match: str) -> None:
    with pytest.raises(ClockError, match=match):
        VehicleClock(**kw)


def test_clock_refuses_bad_stamps() -> None:
    clock = VehicleClock(2)
    with pytest.raises(ClockError, match="no vehicle 2"):
        clock.heard(2, 1.0)
    with pytest.raises(ClockError, match="finite"):
        clock.heard(0, math.inf)
    assert issubclass(ClockError, ValueError)
