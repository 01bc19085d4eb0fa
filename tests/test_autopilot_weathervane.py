"""The weathervane law (PX4's WeatherVane) against its definition computed here independently: the
thrust setpoint tilted by φ toward the vehicle's right, at any heading, asks WV_GAIN·(φ − WV_ROLL_MIN)
within ±WV_YRATE_MAX; the parameter set is checked where it enters."""

from __future__ import annotations

import math

import pytest

from autopilot import ParameterError, WeathervaneParams, weathervane_yaw_rate


def _tilted(roll: float, yaw: float, pitch: float = 0.0, mag: float = 0.7) -> tuple[float, float, float]:
    """A thrust vector (NED, up) tilted ``roll`` toward the right of heading ``yaw`` and ``pitch``
    toward the nose (pitch < 0 tilts it forward, as a nose-down attitude)."""
    fwd = (math.cos(yaw), math.sin(yaw), 0.0)
    right = (-math.sin(yaw), math.cos(yaw), 0.0)
    up = (0.0, 0.0, -1.0)
    # body z (down) of roll then pitch, negated: thrust along −z
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    x_b, y_b, z_b = -sp * cr, sr, cp * cr  # thrust direction in (fwd, right, up) components
    return tuple(mag * (x_b * f + y_b * r + z_b * u) for f, r, u in zip(fwd, right, up, strict=True))  # type: ignore[return-value]


@pytest.mark.parametrize("yaw_deg", [-170.0, -90.0, 0.0, 37.0, 135.0])
@pytest.mark.parametrize("roll_deg", [-30.0, -5.0, 0.5, 3.0, 20.0])
def test_yaw_rate_is_the_roll_beyond_the_deadband_times_the_gain(yaw_deg: float, roll_deg: float) -> None:
    p = WeathervaneParams(wv_gain=1.5, wv_roll_min=1.0, wv_yrate_max=90.0)
    roll = math.radians(roll_deg)
    expected = 1.5 * math.copysign(max(0.0, abs(roll) - math.radians(1.0)), roll)
    got = weathervane_yaw_rate(_tilted(roll, math.radians(yaw_deg)), math.radians(yaw_deg), p)
    assert got == pytest.approx(expected, abs=1e-12)


def test_a_nose_into_the_wind_tilt_asks_no_yaw_and_a_crosswind_turns_the_nose_into_it() -> None:
    # nose into the wind: the thrust leans forward only
    assert weathervane_yaw_rate(_tilted(0.0, 0.3, pitch=math.radians(-10.0)), 0.3) == 0.0
    # wind from the right: the hover leans right (roll > 0) and the nose turns right (yaw rate > 0)
    assert weathervane_yaw_rate(_tilted(math.radians(8.0), 0.3), 0.3) > 0.0
    assert weathervane_yaw_rate(_tilted(math.radians(-8.0), 0.3), 0.3) < 0.0


def test_a_tailwind_turns_the_nose_round_at_the_rate_of_its_whole_tilt() -> None:
    # leaning straight back by 6°: PX4's law would ask nothing (roll 0); here the whole tilt counts
    p = WeathervaneParams(wv_gain=1.0, wv_roll_min=1.0)
    back = _tilted(0.0, 0.4, pitch=math.radians(6.0))
    assert weathervane_yaw_rate(back, 0.4, p) == pytest.approx(math.radians(5.0), abs=1e-12)
    # leaning back and to the left: the nose turns left, at the rate of the whole tilt
    r, q = math.radians(-4.0), math.radians(3.0)
    tilt = math.acos(math.cos(r) * math.cos(q))  # the angle between the thrust and the vertical
    got = weathervane_yaw_rate(_tilted(r, 0.4, pitch=q), 0.4, p)
    assert got == pytest.approx(-(tilt - math.radians(1.0)), abs=1e-12)


def test_the_rate_is_clipped_to_wv_yrate_max_and_off_with_wv_en_0() -> None:
    p = WeathervaneParams(wv_gain=3.0, wv_yrate_max=10.0)
    t = _tilted(math.radians(40.0), 0.0)
    assert weathervane_yaw_rate(t, 0.0, p) == pytest.approx(math.radians(10.0), abs=1e-15)
    assert weathervane_yaw_rate(t, 0.0, WeathervaneParams(wv_en=0)) == 0.0
    assert weathervane_yaw_rate((0.0, 0.0, 0.0), 0.0) == 0.0


@pytest.mark.parametrize(("field", "value"), [("wv_en", 2), ("wv_en", 0.5), ("wv_gain", -0.1),
                                              ("wv_gain", 3.5), ("wv_roll_min", 6.0),
                                              ("wv_yrate_max", 121.0), ("wv_gain", math.nan)])
def test_out_of_range_parameters_are_refused_by_name(field: str, value: float) -> None:
    with pytest.raises(ParameterError, match=f"WeathervaneParams.{field}"):
        WeathervaneParams(**{field: value})  # type: ignore[arg-type]


def test_non_finite_thrust_or_yaw_is_refused() -> None:
    with pytest.raises(ValueError, match="thrust_ned"):
        weathervane_yaw_rate((math.nan, 0.0, -0.7), 0.0)
    with pytest.raises(ValueError, match="yaw"):
        weathervane_yaw_rate((0.0, 0.0, -0.7), math.inf)
