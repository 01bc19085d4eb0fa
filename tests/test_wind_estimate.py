"""The vehicle's own wind estimate (issue 14): the simulated firmware's estimator (from its sensed
state, never the air's truth), WIND_COV on the wire as PX4 sends it, ``Telemetry.wind_ned_m_s`` over
both links, the client's choice between the vehicle's estimate and its own, and the logs."""

from __future__ import annotations

import csv
import dataclasses
import math
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from mavlink_helpers import EndpointRig, free_port_block
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from autopilot.modes import VtolState
from missions.config.flight import FlightMission, load_flight, resolve_mission
from missions.link import InProcessLink
from missions.link.base import Telemetry
from missions.link.mavlink import CLIENT_STREAM_RATES, WIND_STALE_S, MavlinkLink
from missions.logs import CSV_COLUMNS
from missions.runner import Runner, make_world
from sim.aircraft import Aircraft, AircraftState
from sim.endpoint import StreamRates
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
    assert InProcessLink(world).telemetry(0).wind_ned_m_s is None  # type: ignore[union-attr]


# ------------------------------------------------------------------------------ WIND_COV on the wire
class _Rig(EndpointRig):
    """A world, one VehicleEndpoint and a pymavlink ground station on free ports; the test steps it."""

    def __init__(self, world: World) -> None:
        super().__init__(world)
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


# ------------------------------------------------------------------------------ the links
class _FakePx4:
    """A raw pymavlink peer as system 1 on a free port, sending what the test tells it to."""

    def __init__(self, link_port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.mav = mavlink.MAVLink(None, 1, 1)
        self.to = ("127.0.0.1", link_port)

    def send(self, msg: mavlink.MAVLink_message) -> None:
        self.sock.sendto(msg.pack(self.mav), self.to)

    def position(self, t_s: float) -> None:
        self.send(self.mav.global_position_int_encode(int(t_s * 1000), 473977420, 85455940, 568000, 80000,
                                                      1500, 0, 0, 0))

    def wind(self, n: float, e: float) -> None:
        self.send(self.mav.wind_cov_encode(0, n, e, 0.0, 0.1, 0.0, 568.0, 0.0, 0.0))


def _until(link: MavlinkLink, heard: float, wind: Vec3 | None) -> None:
    """Pump until the position stamped ``heard`` (s) has been taken in, then check the wind."""
    end = time.monotonic() + 0.5  # loopback delivers within a millisecond or two
    while time.monotonic() < end:
        link.pump()
        t = link.telemetry(0)
        if t is not None and t.time_s >= heard and t.wind_ned_m_s == wind:
            return
        time.sleep(0.001)
    raise AssertionError(f"telemetry at {heard} s with wind {wind} not seen: {link.telemetry(0)}")


def test_the_mavlink_link_keeps_the_last_wind_cov_until_it_is_stale() -> None:
    # link time is the vehicle's (GLOBAL_POSITION_INT's time_boot_ms; a WIND_COV is dated when heard):
    # the wind heard at t ≈ 0 is kept while the link's clock is within WIND_STALE_S of it (the clock
    # runs at most 0.5 s ahead of the freshest stamp, and this test takes milliseconds of wall time)
    assert mavlink.MAVLINK_MSG_ID_WIND_COV in CLIENT_STREAM_RATES and WIND_STALE_S == 5.0
    port = free_port_block(1)
    link = MavlinkLink(1, ports=(port,))
    v = _FakePx4(port)
    try:
        v.position(0.0)
        _until(link, 0.0, None)  # no WIND_COV yet
        v.wind(3.0, -2.0)
        v.position(0.05)
        _until(link, 0.05, (3.0, -2.0, 0.0))  # exact in float32
        v.send(v.mav.wind_cov_encode(0, math.nan, math.nan, 0.0, 0.0, 0.0, math.nan, 0.0, 0.0))
        v.position(4.4)  # < 4.9 s after it, and a NaN wind (PX4's "unknown") changes nothing
        _until(link, 4.4, (3.0, -2.0, 0.0))
        v.position(5.6)  # > 5 s after it: stale
        _until(link, 5.6, None)
        v.wind(1.0, 0.5)
        _until(link, 5.6, (1.0, 0.5, 0.0))  # heard again
    finally:
        link.close()
        v.sock.close()


def test_the_in_process_link_reports_the_firmwares_estimate() -> None:
    world = World(WorldConfig(placements=(Placement(), Placement(north_m=300.0, alt_agl_m=80.0,
                                                                 airspeed_m_s=15.0, pitch_deg=3.4)),
                              wind_ned_m_s=(-3.0, 0.0, 0.0)))
    link = InProcessLink(world)
    link.advance(2.0)
    ground, flying = link.telemetry(0), link.telemetry(1)
    assert ground is not None and flying is not None
    assert ground.wind_ned_m_s is None  # on the ground: none, as over MAVLink (no WIND_COV)
    assert flying.wind_ned_m_s == world.vehicle(1).wind_estimate_ned and flying.wind_ned_m_s is not None


# ------------------------------------------------------------------------------ client and logs
def _mission(wind: Vec3) -> FlightMission:
    return load_flight(resolve_mission("sitl_8vtol")).with_overrides(vehicles=1, duration_s=6.0,
                                                                       wind_ned_m_s=wind)


class _NoWindLink(InProcessLink):
    """An in-process link to vehicles that send no wind estimate (as a PX4 without WIND_COV)."""

    def telemetry(self, i: int) -> Telemetry | None:
        t = super().telemetry(i)
        return None if t is None else dataclasses.replace(t, wind_ned_m_s=None)


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "log.csv").open(newline="") as fh:
        rd = csv.DictReader(fh)
        assert tuple(rd.fieldnames or ()) == CSV_COLUMNS
        return list(rd)


def test_the_client_flies_the_vehicles_estimate_and_logs_it(tmp_path: Path) -> None:
    m = _mission((0.0, 4.0, 0.0))
    link = InProcessLink(make_world(m))
    truth: dict[float, Vec3 | None] = {}  # the firmware's estimate at each log sample

    def sampled(t: float, stage: object) -> None:
        truth[round(t, 3)] = link.world.vehicle(0).wind_estimate_ned

    out = tmp_path / "run"
    assert Runner(m, link, out, on_sample=sampled).run().status.value == "complete"
    rows = _rows(out)
    assert {"wind_n_m_s", "wind_e_m_s", "wind_source"} <= set(CSV_COLUMNS)
    ticks = [r for r in rows if r["t_formation_s"]]
    assert len(ticks) >= 25  # 6 s at 5 Hz
    for r in rows:
        w = truth[round(float(r["time_s"]), 3)]
        if w is None:  # take-off and most of the transition: no estimate yet, empty cells
            assert (r["wind_n_m_s"], r["wind_e_m_s"], r["wind_source"]) == ("", "", "")
        else:  # the firmware's estimate, flown at the ticks: 4 decimals in the CSV
            assert r["wind_source"] == "vehicle"
            assert float(r["wind_n_m_s"]) == pytest.approx(w[0], abs=5e-5)
            assert float(r["wind_e_m_s"]) == pytest.approx(w[1], abs=5e-5)
    assert all(r["wind_source"] == "vehicle" for r in ticks)
    assert all(not r["wind_source"] for r in rows if r["stage"] == "takeoff")  # hovering: none
    events = (out / "events.log").read_text().splitlines()
    assert sum("flying with the vehicle's own wind estimate" in e for e in events) == 1
    assert not any("flying with the client's own" in e for e in events)
    # the encoded tlog: a WIND_COV per log sample once the vehicle has an estimate, the CSV's values
    by_t = {round(float(r["time_s"]), 3): r for r in rows}
    mlog = mavutil.mavlink_connection(str(out / "vehicle0.tlog"))
    covs = []
    while (msg := mlog.recv_match(type="WIND_COV")) is not None:
        covs.append(msg)
    assert len(covs) == sum(1 for r in rows if r["wind_source"]) and covs
    for c in covs:
        r = by_t[round(c.time_usec * 1e-6, 3)]
        assert f"{c.wind_x:.4f}" == r["wind_n_m_s"] and f"{c.wind_y:.4f}" == r["wind_e_m_s"]
        assert (c.wind_z, c.var_vert) == (0.0, 0.0)


def test_without_the_vehicles_estimate_the_client_flies_its_own(tmp_path: Path) -> None:
    m = _mission((0.0, 4.0, 0.0))
    world = make_world(m)
    out = tmp_path / "run"
    assert Runner(m, _NoWindLink(world), out).run().status.value == "complete"
    rows = _rows(out)
    ticks = [r for r in rows if r["t_formation_s"]]
    assert ticks and all(r["wind_source"] == "client" for r in ticks)
    assert all(r["wind_source"] == "" for r in rows if not r["t_formation_s"])  # nothing reported
    # the client's wind triangle: its own numbers, not the firmware's (which it never saw)
    own = world.vehicle(0).wind_estimate_ned
    assert own is not None
    last = ticks[-1]
    assert (float(last["wind_n_m_s"]), float(last["wind_e_m_s"])) != pytest.approx(own[:2], abs=1e-3)
    assert 0.0 < float(last["wind_e_m_s"]) < 4.5  # under way toward the 4 m/s east
    events = (out / "events.log").read_text()
    assert events.count("the vehicle's wind estimate is not reported: flying with the client's own") == 1
    assert "flying with the vehicle's own" not in events
    mlog = mavutil.mavlink_connection(str(out / "vehicle0.tlog"))
    assert mlog.recv_match(type="WIND_COV") is None  # the vehicle reported none: none recorded


@pytest.mark.slow
def test_over_mavlink_the_raw_tlog_carries_the_vehicles_wind_cov(tmp_path: Path) -> None:
    """``dngvf sim --wind`` and ``dngvf run --endpoint``: the vehicle's WIND_COV (at the 2 Hz the link
    asks) is on the wire once it flies fixed-wing, pymavlink reads it from the raw tlog, and what the
    client flew at every tick is one of those messages."""
    from mavlink_helpers import dngvf_sim

    from missions.cli import main

    base, speed = free_port_block(2), 4.0  # 1 vehicle at 4x: well within what the server keeps up
    out = tmp_path / "udp"
    with dngvf_sim(1, base, speed, params={"COM_OF_LOSS_T": speed * 1.0}, wind=(0.0, 4.0, 0.0)):
        assert main(["run", "sitl_8vtol", "--out", str(out), "--vehicles", "1", "--duration", "6", "--quiet",
                     "--endpoint", f"udp://127.0.0.1:{base}"]) == 0
    mlog = mavutil.mavlink_connection(str(out / "vehicle0.tlog"))
    covs, fw_seen, cov_before_fw = [], False, False
    while (msg := mlog.recv_match()) is not None:
        if msg.get_srcSystem() != 1:
            continue
        if msg.get_type() == "EXTENDED_SYS_STATE" and msg.vtol_state == mavlink.MAV_VTOL_STATE_FW:
            fw_seen = True
        elif msg.get_type() == "WIND_COV":
            cov_before_fw |= not fw_seen
            covs.append(msg)
    assert covs and not cov_before_fw  # none before the vehicle flew fixed-wing
    span_s = (covs[-1].time_usec - covs[0].time_usec) * 1e-6
    assert (len(covs) - 1) / span_s == pytest.approx(CLIENT_STREAM_RATES[mavlink.MAVLINK_MSG_ID_WIND_COV],
                                                     rel=0.02)  # on the vehicle's own clock
    assert all((c.wind_z, c.var_vert, c.horiz_accuracy, c.vert_accuracy) == (0, 0, 0, 0) for c in covs)
    sent = {(f"{c.wind_x:.4f}", f"{c.wind_y:.4f}") for c in covs}
    ticks = [r for r in _rows(out) if r["t_formation_s"]]
    assert ticks and all(r["wind_source"] == "vehicle" for r in ticks)
    assert all((r["wind_n_m_s"], r["wind_e_m_s"]) in sent for r in ticks)
    assert "flying with the vehicle's own wind estimate" in (out / "events.log").read_text()
