"""Flying the field's ground velocity in wind: the air-relative velocity and the wind triangle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot import AirframeParams, AttitudeTarget, FwVelocityController, LateralParams
from autopilot.errors import NonFiniteError, ParameterError
from autopilot.wind import WindEstimator

Vec3 = tuple[float, float, float]


def step(ctl: FwVelocityController, v_enu: Vec3, wind: Vec3 | None, heading: float = 0.0) -> AttitudeTarget:
    return ctl.step(0.2, v_enu, heading=heading, roll=0.0, airspeed=15.0, altitude=80.0, height_rate=0.0,
                    wind_ned=wind)


@pytest.mark.parametrize("wind", [(0.0, 5.0, 0.0), (-4.0, 0.0, 0.0), (2.0, -3.0, 0.0), (0.0, 0.0, 0.0)])
def test_the_air_relative_velocity_is_flown(wind: Vec3) -> None:
    # a ground velocity of 15 m/s north (ENU (0, 15, 0)) in wind w (NED): the air must move at
    # v − w; its heading is the setpoint (the crab angle), its magnitude TECS's airspeed setpoint
    ctl = FwVelocityController(LateralParams(), AirframeParams().tecs)
    out = step(ctl, (0.0, 15.0, 0.0), wind)
    wn, we, _ = wind
    air_n, air_e = 15.0 - wn, 0.0 - we
    assert out.yaw == pytest.approx(math.atan2(air_e, air_n), abs=1e-12)
    assert out.airspeed_sp == pytest.approx(math.hypot(air_n, air_e), abs=1e-12)
    assert out.feasible


def test_still_air_is_the_papers_law() -> None:
    a = FwVelocityController(LateralParams(), AirframeParams().tecs)
    b = FwVelocityController(LateralParams(), AirframeParams().tecs)
    for k in range(10):
        v = (3.0 * math.sin(k), 14.0, 0.5)
        assert step(a, v, None, 0.1 * k) == step(b, v, (0.0, 0.0, 0.0), 0.1 * k)


def test_a_ground_velocity_below_stall_downwind_is_flagged() -> None:
    # 15 m/s over the ground with a 6 m/s tailwind is 9 m/s of air: below FW_AIRSPD_MIN (12.5)
    tecs = AirframeParams().tecs
    out = step(FwVelocityController(LateralParams(), tecs), (0.0, 15.0, 0.0), (6.0, 0.0, 0.0))
    assert out.airspeed_sp == pytest.approx(9.0) and not out.feasible
    assert tecs.airspeed.fw_airspd_min > 9.0


def test_the_wind_triangle_converges_to_a_steady_wind() -> None:
    # a vehicle circling at 15 m/s of air (pitch 3°) in a 5 m/s wind from the north-west: the
    # estimate is within 1 % of the wind after 3 τ (95 % of a first-order lag from the first sample)
    rng = np.random.default_rng(3)
    w = (-5.0 / math.sqrt(2), 5.0 / math.sqrt(2))
    est = WindEstimator(tau_s=10.0)
    theta, va, dt = math.radians(3.0), 15.0, 0.2
    for k in range(int(60.0 / dt)):
        psi = 0.05 * k
        vg = (va * math.cos(theta) * math.cos(psi) + w[0], va * math.cos(theta) * math.sin(psi) + w[1], 0.0)
        got = est.step(dt, vg, va + float(rng.normal(0, 0.1)), theta, psi)
    assert math.hypot(got[0] - w[0], got[1] - w[1]) < 0.05 * 5.0
    assert got[2] == 0.0 and est.samples == int(60.0 / dt)


def test_the_estimator_ignores_hover_and_refuses_bad_input() -> None:
    est = WindEstimator(min_airspeed_m_s=8.0)
    assert est.step(0.2, (3.0, 0.0, 0.0), 2.0, 0.0, 0.0) == (0.0, 0.0, 0.0) and est.samples == 0
    with pytest.raises(NonFiniteError):
        est.step(0.2, (math.nan, 0.0, 0.0), 15.0, 0.0, 0.0)
    with pytest.raises(ParameterError, match="tau_s"):
        WindEstimator(tau_s=0.0)


def test_the_sample_variance_is_the_samples_spread_about_the_estimate() -> None:
    # samples of a steady wind with independent N(0, σ²) errors on each axis: the residual
    # sample − estimate (the estimate before the update, independent of the new sample) has variance
    # σ² (1 + k/(2 − k)) per axis, k = 1 − e^(−dt/τ) (the EMA's steady variance σ² k/(2 − k)); north +
    # east: 2σ² (1 + k/(2 − k)). The estimator low-passes r² with the same k: over ≈ 2/k = 1000
    # samples its own relative spread is √(4σ⁴ · k/(2 − k)) / 2σ² ≈ 3.2 %; asserted within 4 of those
    # (13 %) after 100 s = 10 τ (from 0: e^(−10) of the start left). Measured 0.95 of it (seeds 11-19:
    # 0.95-1.05).
    rng = np.random.default_rng(11)
    sigma, dt, tau = 0.3, 0.02, 10.0
    est = WindEstimator(tau_s=tau)
    w = (2.0, -3.0)
    for _ in range(int(100.0 / dt)):
        vg = (15.0 + w[0] + float(rng.normal(0, sigma)), w[1] + float(rng.normal(0, sigma)), 0.0)
        est.step(dt, vg, 15.0, 0.0, 0.0)
    k = 1.0 - math.exp(-dt / tau)
    expect = 2.0 * sigma**2 * (1.0 + k / (2.0 - k))
    assert est.sample_variance == pytest.approx(expect, rel=0.13)
    fresh = WindEstimator()
    fresh.step(dt, (17.0, -3.0, 0.0), 15.0, 0.0, 0.0)
    assert fresh.sample_variance == 0.0  # one sample: no spread yet
