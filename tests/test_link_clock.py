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
    # a simulator asked for 1x (initial_rate 1) that runs at `rate`: once the rate is measured (from
    # two 1-s windows) the link's time runs with the vehicles' — exactly here, the stamps being exact
    wall = Wall()
    clock = VehicleClock(2, wall=wall, rate_window_s=1.0)
    boots = fly(clock, wall, [rate, rate], [12.0, 3.0], 2.5)  # booted at different instants
    assert clock.measured and clock.rate == pytest.approx(rate, rel=1e-9)
    t0, v0 = clock.now(), boots[0]
    fly(clock, wall, [rate, rate], boots, 10.0)
    assert clock.now() - t0 == pytest.approx(boots[0] - v0, rel=1e-9)
    # and each vehicle's latest stamp is of now (sent and received at the same wall instant here)
    assert clock.heard(0, boots[0]) == pytest.approx(clock.now(), abs=1e-9)


def test_the_clock_runs_on_when_every_vehicle_falls_silent() -> None:
    # staleness must still fire when nobody is heard: the clock keeps the measured rate (5x)
    wall = Wall()
    clock = VehicleClock(1, wall=wall)
    boots = fly(clock, wall, [5.0], [0.0], 3.0)
    t = clock.now()
    wall.t += 2.0
    assert clock.now() - t == pytest.approx(10.0, rel=1e-9)
    # the last stamp is 10 s old; the next one, sent now, is of now again
    assert clock.now() - clock.heard(0, boots[0]) == pytest.approx(10.0, abs=1e-6)
    assert clock.heard(0, boots[0] + 10.0) == pytest.approx(clock.now(), abs=1e-6)


def test_one_vehicle_silent_the_clock_follows_the_others() -> None:
    wall = Wall()
    clock = VehicleClock(2, wall=wall)
    boots = fly(clock, wall, [2.0, 2.0], [0.0, 0.0], 3.0)
    t = clock.now()
    fly(clock, wall, [2.0, 2.0], boots, 3.0, heard=(1,))
    assert clock.now() - t == pytest.approx(6.0, abs=1e-6)


def test_read_latency_does_not_age_one_vehicle_against_another() -> None:
    # two vehicles on one clock (one simulator) at 16x; vehicle 1's messages are read 50 ms of wall
    # after they were sent (read order), vehicle 0's at once: a constant delay is no age, so both are
    # of now when read. (Mapping first stamps onto first-read instants made vehicle 1 0.8 s older.)
    wall = Wall()
    clock = VehicleClock(2, wall=wall)
    vt = 0.0
    ages: list[tuple[float, float]] = []
    for _ in range(300):  # 6 s of wall
        wall.t += 0.02
        vt += 16.0 * 0.02
        ages.append((clock.now() - clock.heard(0, vt), clock.now() - clock.heard(1, vt - 16.0 * 0.05)))
    assert clock.rate == pytest.approx(16.0, rel=1e-9)
    assert max(abs(a) for pair in ages[-100:] for a in pair) < 1e-6


def test_a_backlog_is_seen_as_old_information() -> None:
    # vehicle 1's radio queues: for 1 s of wall its messages arrive 0.4 s late, vehicle 0's on time;
    # vehicle 1's information is then 0.4 s old (at 1x), vehicle 0's of now
    wall = Wall()
    clock = VehicleClock(2, wall=wall)
    boots = fly(clock, wall, [1.0, 1.0], [0.0, 50.0], 3.0)
    ages = []
    for _ in range(50):
        wall.t += 0.02
        boots = [b + 0.02 for b in boots]
        ages.append((clock.now() - clock.heard(0, boots[0]), clock.now() - clock.heard(1, boots[1] - 0.4)))
    assert max(a0 for a0, _ in ages) < 1e-6
    assert all(a1 == pytest.approx(0.4, abs=1e-6) for _, a1 in ages)


def test_a_stalled_simulator_stops_the_clock_and_ages_no_one() -> None:
    # every vehicle's clock stops for 0.5 s of wall (the simulator stalls under load), at 10x: the
    # link's clock runs on by lead_s at most, so no vehicle is 5 s old when the stamps resume
    wall = Wall()
    clock = VehicleClock(2, wall=wall, lead_s=0.25, silence_s=1.0)
    boots = fly(clock, wall, [10.0, 10.0], [0.0, 7.0], 3.0)
    t = clock.now()
    wall.t += 0.5
    assert clock.now() - t <= 0.25 + 1e-9
    fly(clock, wall, [10.0, 10.0], boots, 0.1)
    assert all(clock.now() - clock.heard(i, boots[i]) < 0.25 + 1e-9 for i in range(2))
    # nothing at all for longer than silence_s: the clock runs on at the rate (every link lost)
    t = clock.now()
    wall.t += 1.5
    assert clock.now() - t == pytest.approx(15.0, rel=1e-9)


def test_a_reboot_resynchronises_and_the_clock_stays_monotonic() -> None:
    wall = Wall()
    clock = VehicleClock(1, wall=wall, resync_s=2.0)
    fly(clock, wall, [1.0], [100.0], 2.0)
    before = clock.now()
    wall.t += 0.02
    t = clock.heard(0, 0.5)  # rebooted: its time since boot starts again, and this stamp is of now
    assert clock.resyncs == 1 and t == pytest.approx(before + 0.02, abs=1e-9)
    fly(clock, wall, [1.0], [0.5], 1.0)
    assert clock.now() == pytest.approx(before + 1.02, abs=1e-9)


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
        t = clock.heard(int(rng.integers(3)), vt - float(rng.uniform(0.0, 0.05)))
        now = clock.now()
        assert now >= last - 1e-12 and t <= now + 1e-12
        last = now
    assert clock.rate == pytest.approx(0.03 / 0.005, rel=0.1)  # 0.03 s of stamps per 0.005 s of wall


@pytest.mark.parametrize(("kw", "match"), [
    ({"n": 0}, "n >= 1"), ({"n": True}, "n >= 1"), ({"n": 1, "initial_rate": 0.0}, "initial_rate"),
    ({"n": 1, "rate_window_s": math.nan}, "rate_window_s"), ({"n": 1, "resync_s": -1.0}, "resync_s"),
    ({"n": 1, "rate_tolerance": 0.0}, "rate_tolerance")])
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
