"""The vehicle's own wind estimate (issue 14): the simulated firmware's estimator (from its sensed
state, never the air's truth) and WIND_COV on the wire as PX4 sends it."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator

import pytest
from mavlink_helpers import Gcs, free_port_block
from pymavlink.dialects.v20 import common as mavlink

from autopilot.modes import VtolState
from sim.aircraft import Aircraft, AircraftState
from sim.endpoint import EndpointConfig, StreamRates, VehicleEndpoint
from sim.vehicle.estimator import WIND_TIMEOUT_S, VehicleWindEstimator
from sim.world import Placement, World, WorldConfig

Vec3 = tuple[float, float, float]
TAU_S = 10.0  # the estimator's time constant (VehicleWindEstimator's default)


def _loiter(wind: Vec3, heading_deg: float = 0.0, alt_agl_m: float = 80.0) -> World:
    """One vehicle starting in fixed-wing flight at 15 m/s of air, HOLD (it loiters), in ``wind``."""
    return World(WorldConfig(placements=(Placement(alt_agl_m=alt_agl_m, airspeed_m_s=15.0,
                                                   heading_deg=heading_deg, pitch_deg=3.4),),
                             wind_ned_m_s=wind))


def _no_truth(monkeypatch: pytest.MonkeyPatch) -> None:
    """Reading the air's true wind fails the test: the estimate must come from the sensed state."""
    def refuse(self: Aircraft) -> Vec3:
        raise AssertionError("the wind estimate read the aircraft's true wind")

    monkeypatch.setattr(Aircraft, "wind_ned", refuse)


# ------------------------------------------------------------------------------ the firmware's estimator
@pytest.mark.parametrize("to_deg", [0.0, 90.0, 180.0, 270.0, 45.0])
def test_the_vehicle_estimate_converges_to_a_steady_wind(to_deg: float,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    # 5 m/s blowing to ``to_deg``, 40 s (4 τ) of loiter in HOLD. The estimate is a first-order
    # low-pass of wind-triangle samples, so its error is the samples' error, weighted:
    # * the start's transient: the aircraft starts at 15 m/s along its heading over the ground and
    #   sideslips into the wind for ~5 s (samples then wrong by up to |w| = 5 m/s, measured 5.02);
    #   at 40 s they weigh exp(−35/10) = 0.03: ≤ 0.15 m/s;
    # * the no-sideslip model in the loiter turns: the air velocity's body-z part V_a sin α, banked by
    #   φ, is horizontal but not along the nose, plus the turn's small sideslip: ≲ V_a (sin α sin φ +
    #   |β|) ≈ 15.3 (sin 4.3° sin 28° + sin 1.5°) ≈ 0.9 m/s (measured ≤ 0.90 after 5 s); it turns with
    #   the heading, once per loiter (80 m at 15 m/s: T ≈ 33 s, ω = 2π/T), and a first-order filter
    #   passes such a rotating error with gain 1/√(1 + (ωτ)²) = 0.47: ≤ 0.42 m/s.
    # Together ≤ 0.57 m/s: asserted < 0.6 (measured 0.09-0.34 over the five directions).
    _no_truth(monkeypatch)
    w = (5.0 * math.cos(math.radians(to_deg)), 5.0 * math.sin(math.radians(to_deg)), 0.0)
    world = _loiter(w)
    v = world.vehicle(0)
    world.run_until(40.0)
    assert v.vtol_state is VtolState.FW
    est = v.wind_estimate_ned
    assert est is not None and est[2] == 0.0
    assert math.hypot(est[0] - w[0], est[1] - w[1]) < 0.6, est
    assert v.wind_estimator.samples == pytest.approx(40.0 * 50, abs=2)  # every outer-loop run (50 Hz)
    var = v.wind_estimator.variance_horiz
    assert var is not None and 0.0 < var < 1.0  # the samples' spread: the ≲ 0.9 m/s model error, squared


@pytest.mark.parametrize("to_deg", [90.0, 225.0])
def test_the_estimate_lags_a_wind_step_by_tau(to_deg: float, monkeypatch: pytest.MonkeyPatch) -> None:
    # 30 s of loiter in still air, then the air starts to move at 5 m/s (to the east, and to the
    # south-west): a first-order low-pass holds 1 − e^(−t/τ) of a step after t. Along the new wind
    # the no-sideslip model's error (≤ 0.47 m/s after the filter, as above) is ≤ 0.094 of the 5 m/s
    # step: asserted 0.1 around 1 − e^(−1) = 0.632 at τ (measured 0.59, 0.64), and > 0.95 − 0.1 at 3τ
    # (measured 0.93, 0.97). Right after the step the truth is 5 m/s but the estimate has moved by
    # 1 − e^(−0.02) = 2 % (+ the model's 0.094): < 0.12 (measured 0.01, 0.03).
    _no_truth(monkeypatch)
    world = _loiter((0.0, 0.0, 0.0))
    v = world.vehicle(0)
    world.run_until(30.0)
    w = (5.0 * math.cos(math.radians(to_deg)), 5.0 * math.sin(math.radians(to_deg)), 0.0)
    v.aircraft.set_wind_ned(*w)
    t0 = world.time_s

    def along() -> float:
        e = v.wind_estimate_ned
        assert e is not None
        return (e[0] * w[0] + e[1] * w[1]) / 25.0

    world.run_until(t0 + 0.2)
    assert along() < 0.12
    world.run_until(t0 + TAU_S)
    assert abs(along() - (1.0 - math.exp(-1.0))) < 0.1
    world.run_until(t0 + 3.0 * TAU_S)
    assert along() > 1.0 - math.exp(-3.0) - 0.1


def _state(*, on_ground: bool, airspeed: float) -> AircraftState:
    return AircraftState(time_s=0.0, lat_deg=0.0, lon_deg=0.0, alt_msl_m=80.0, alt_agl_m=80.0,
                         vel_ned_m_s=(15.0, 3.0, 0.0), quat_wxyz=(1.0, 0.0, 0.0, 0.0),
                         euler_rad=(0.0, 0.0, 0.0), rates_body_rad_s=(0.0, 0.0, 0.0), airspeed_m_s=airspeed,
                         accel_body_m_s2=(0.0, 0.0, -9.81), on_ground=on_ground)


def test_no_estimate_before_a_fixed_wing_sample() -> None:
    est = VehicleWindEstimator()
    assert est.wind_ned is None and est.variance_horiz is None
    # hovering in a 12 m/s wind, or on the ground: the nose is not the air's direction, no sample
    for vtol in (VtolState.MC, VtolState.TRANSITION_TO_FW, VtolState.TRANSITION_TO_MC):
        est.step(0.02, _state(on_ground=False, airspeed=12.0), vtol)
    est.step(0.02, _state(on_ground=True, airspeed=12.0), VtolState.FW)
    est.step(0.02, _state(on_ground=False, airspeed=7.9), VtolState.FW)  # below 8 m/s: none either
    assert est.wind_ned is None and est.samples == 0
    # the first fixed-wing sample in the air: v_g − V_a · nose = (15, 3) − (12, 0)
    est.step(0.02, _state(on_ground=False, airspeed=12.0), VtolState.FW)
    assert est.wind_ned == pytest.approx((3.0, 3.0, 0.0), abs=1e-12) and est.variance_horiz == 0.0
    # back in MC the estimate is held for WIND_TIMEOUT_S (PX4's EKF2: 10 s), then dropped
    assert WIND_TIMEOUT_S == 10.0
    for _ in range(495):  # 9.9 s of 0.02-s outer-loop runs without a sample
        est.step(0.02, _state(on_ground=False, airspeed=12.0), VtolState.MC)
    assert est.wind_ned == pytest.approx((3.0, 3.0, 0.0), abs=1e-12) and est.samples == 1
    for _ in range(10):  # 10.1 s
        est.step(0.02, _state(on_ground=False, airspeed=12.0), VtolState.MC)
    assert est.wind_ned is None and est.variance_horiz is None
    # fixed-wing again: it starts afresh from the next sample, as EKF2 resets its wind states
    s = dataclasses.replace(_state(on_ground=False, airspeed=12.0), vel_ned_m_s=(12.0, -1.0, 0.0))
    est.step(0.02, s, VtolState.FW)
    assert est.wind_ned == pytest.approx((0.0, -1.0, 0.0), abs=1e-12) and est.samples == 1


def test_a_vehicle_on_the_ground_in_a_breeze_has_no_estimate() -> None:
    world = World(WorldConfig(wind_ned_m_s=(9.0, 0.0, 0.0)))  # on its skids, disarmed, 9 m/s of air
    world.run_until(2.0)
    assert world.vehicle(0).wind_estimate_ned is None


# ------------------------------------------------------------------------------ WIND_COV on the wire
class _Rig:
    """A world, one VehicleEndpoint and a pymavlink ground station on free ports; the test steps it."""

    def __init__(self, world: World) -> None:
        self.world = world
        base = free_port_block(2)
        self.gcs = Gcs(base)
        self.ep = VehicleEndpoint(world, 0, EndpointConfig(local_port=base + 1, remote_port=base))
        self.addr = ("127.0.0.1", base + 1)
        # what the estimator held when each tick sent: time_usec → (wind, variance, altitude AMSL)
        self.held: dict[int, tuple[Vec3 | None, float | None, float]] = {}

    def run(self, seconds: float) -> None:
        v = self.world.vehicle(0)
        end = self.world.time_s + seconds
        k = 0
        while self.world.time_s < end:
            self.world.step()
            self.ep.poll()
            us = int(v.state().time_s * 1e6)
            self.held[us] = (v.wind_estimate_ned, v.wind_estimator.variance_horiz, v.state().alt_msl_m)
            self.ep.tick()
            k += 1
            if k % 10 == 0:
                self.gcs.read()
        self.gcs.read()

    def wind_covs(self) -> list[mavlink.MAVLink_message]:
        return [m for m in self.gcs.msgs if m.get_type() == "WIND_COV"]

    def interval(self, us: float) -> int:
        self.gcs.send(self.gcs.mav.command_long_encode(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                       float(mavlink.MAVLINK_MSG_ID_WIND_COV), us,
                                                       0, 0, 0, 0, 0), self.addr)
        self.run(0.02)
        return [m for m in self.gcs.msgs if m.get_type() == "COMMAND_ACK"][-1].result

    def close(self) -> None:
        self.ep.close()
        self.gcs.close()


@pytest.fixture
def rig_in_wind() -> Iterator[_Rig]:
    r = _Rig(_loiter((0.0, 4.0, 0.0)))
    yield r
    r.close()


def test_wind_cov_is_the_vehicles_estimate_as_px4_fills_it(rig_in_wind: _Rig) -> None:
    rig = rig_in_wind
    rig.run(3.0)
    msgs = rig.wind_covs()
    # PX4's onboard (API-link) rate, 10 Hz: ±1 message at each end of the 3 s
    assert StreamRates().wind_cov == 10.0 and abs(len(msgs) - 30) <= 2
    for m in msgs:
        w, var, alt = rig.held[m.time_usec]  # the estimator's at the instant it was sent ...
        assert w is not None and var is not None
        f32 = 1e-6  # ... as float32 (24-bit mantissa: 6e-8 relative, at most ~5 m/s and 500 m here)
        assert m.wind_x == pytest.approx(w[0], abs=f32 * 5) and m.wind_y == pytest.approx(w[1], abs=f32 * 5)
        assert m.var_horiz == pytest.approx(var, rel=f32, abs=1e-12)
        assert m.wind_alt == pytest.approx(alt, abs=f32 * 500)
        # what PX4 sends for what its EKF does not estimate: 0 (streams/WIND_COV.hpp)
        assert (m.wind_z, m.var_vert, m.horiz_accuracy, m.vert_accuracy) == (0.0, 0.0, 0.0, 0.0)


def test_wind_cov_rate_is_settable_and_silent_without_an_estimate(rig_in_wind: _Rig) -> None:
    rig = rig_in_wind
    rig.run(0.1)
    assert rig.interval(1e6) == mavlink.MAV_RESULT_ACCEPTED  # 1 Hz
    rig.gcs.msgs.clear()
    rig.run(3.0)
    assert abs(len(rig.wind_covs()) - 3) <= 1
    assert rig.interval(-1) == mavlink.MAV_RESULT_ACCEPTED  # off
    rig.gcs.msgs.clear()
    rig.run(1.0)
    assert rig.wind_covs() == [] and any(m.get_type() == "ATTITUDE" for m in rig.gcs.msgs)
    ground = _Rig(World(WorldConfig(wind_ned_m_s=(0.0, 4.0, 0.0))))  # no fixed-wing sample: nothing
    try:
        ground.run(1.0)
        assert ground.wind_covs() == [] and any(m.get_type() == "HEARTBEAT" for m in ground.gcs.msgs)
    finally:
        ground.close()
