"""What the client takes from each vehicle: its parameters, its pre-arm verdict and status texts,
and a guidance that runs on through every wait."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from test_client import plan

from autopilot import AirframeParams, LateralParams
from autopilot.modes import Mode
from missions.client import VEHICLE_PARAMS, ClientError, MissionClient, VehicleParam
from missions.config.flight import FlightConfigError, load_flight, resolve_mission
from missions.config.toml import ConfigError
from missions.link import InProcessLink, LinkAck, Telemetry
from sim.world import World, WorldConfig

TECS, LAT = AirframeParams().tecs, LateralParams()  # the simulated firmware's own set


def team() -> InProcessLink:
    return InProcessLink(World(WorldConfig(n_vehicles=2)))


def test_the_firmware_answers_every_parameter_and_its_values_are_flown() -> None:
    c = MissionClient(team(), plan())
    c.connect()
    res = c.result(False)
    for i in range(2):
        got = res.vehicle_params[i]
        assert set(got) == set(VEHICLE_PARAMS)
        assert all(p.source == "vehicle" for p in got.values())
        # against the parameter sets themselves (independent of the PX4-name mapping)
        assert got["FW_AIRSPD_TRIM"].value == TECS.airspeed.fw_airspd_trim
        assert got["FW_THR_TRIM"].value == TECS.fw_thr_trim
        assert got["FW_T_CLMB_MAX"].value == TECS.fw_t_clmb_max
        assert got["FW_R_LIM"].value == LAT.fw_r_lim
    assert not any("did not answer" in e for e in res.events)


def test_answers_are_flown_and_the_mission_overrides_them() -> None:
    link = team()
    answers = {0: {}, 1: {"FW_AIRSPD_TRIM": 16.5, "FW_THR_TRIM": 0.55, "FW_R_LIM": 30.0}}
    link.read_params = lambda i, names: dict(answers[i])  # type: ignore[method-assign]
    p = dataclasses.replace(plan(), vehicle_params={"FW_R_LIM": 35.0})
    c = MissionClient(link, p)
    c.connect()
    res = c.result(False)
    v0, v1 = res.vehicle_params
    assert v1["FW_AIRSPD_TRIM"] == VehicleParam(16.5, "vehicle")
    assert v1["FW_THR_TRIM"] == VehicleParam(0.55, "vehicle")
    assert v1["FW_R_LIM"] == VehicleParam(35.0, "mission") == v0["FW_R_LIM"]
    # vehicle 0 answered nothing: the plan's values (our airframe's), and a warning naming them
    assert v0["FW_AIRSPD_TRIM"] == VehicleParam(TECS.airspeed.fw_airspd_trim, "default")
    warned = [e for e in res.events if "vehicle 0 did not answer" in e]
    assert len(warned) == 1 and f"{len(VEHICLE_PARAMS) - 1} of {len(VEHICLE_PARAMS)}" in warned[0]
    # and the laws fly them
    tecs1 = c.controller(1).tecs.params
    assert (tecs1.airspeed.fw_airspd_trim, tecs1.fw_thr_trim) == (16.5, 0.55)
    assert c.controller(1).turn.params.fw_r_lim == 35.0 == c.controller(0).turn.params.fw_r_lim
    assert c.controller(0).tecs.params == TECS


def test_a_vehicle_whose_parameters_are_out_of_range_is_dropped() -> None:
    link = team()
    link.read_params = (  # type: ignore[method-assign]
        lambda i, names: {"FW_AIRSPD_MIN": 30.0} if i == 1 else {})
    c = MissionClient(link, plan())
    c.connect()
    res = c.result(False)
    assert res.members == (0,) and res.dropped[0][0] == 1
    assert any("vehicle 1 dropped: its parameters are out of range" in e and "fw_airspd_min" in e
               for e in res.events)


@pytest.mark.parametrize(("params", "match"), [
    ({"FW_NOPE": 1.0}, "'FW_NOPE' is not a parameter the client reads"),
    ({"FW_R_LIM": float("nan")}, "FW_R_LIM must be a finite number"),
    ({"FW_THR_TRIM": 1.5}, "fw_thr_trim")])
def test_plan_refuses_bad_overrides(params: dict, match: str) -> None:
    with pytest.raises(ClientError, match=match):
        dataclasses.replace(plan(), vehicle_params=params)


def _mission_file(tmp_path: Path, table: str) -> Path:
    text = resolve_mission("sitl_8vtol").read_text()
    p = tmp_path / "m.toml"
    p.write_text(text + "\n[vehicle_params]\n" + table + "\n")
    return p


def test_mission_file_vehicle_params(tmp_path: Path) -> None:
    m = load_flight(_mission_file(tmp_path, "FW_AIRSPD_TRIM = 16.0\nFW_R_LIM = 35"))
    assert dict(m.vehicle_params) == {"FW_AIRSPD_TRIM": 16.0, "FW_R_LIM": 35.0}
    assert m.to_dict()["vehicle_params"] == {"FW_AIRSPD_TRIM": 16.0, "FW_R_LIM": 35.0}
    with pytest.raises(FlightConfigError, match=r"vehicle_params\.FW_NOPE: unknown key"):
        load_flight(_mission_file(tmp_path, "FW_NOPE = 1.0"))
    with pytest.raises(FlightConfigError, match=r"vehicle_params: out of range .*fw_airspd_min"):
        load_flight(_mission_file(tmp_path, "FW_AIRSPD_MIN = 40.0"))
    with pytest.raises(ConfigError, match=r"vehicle_params\.FW_R_LIM"):
        load_flight(_mission_file(tmp_path, 'FW_R_LIM = "wide"'))


def test_arming_waits_for_the_pre_arm_checks_and_logs_the_vehicle_s_reasons() -> None:
    link = team()
    real_tel, real_arm = link.telemetry, link.arm
    ready_at = 3.0
    texts = {0: [(1.0, 2, "Arming denied: estimator not ready")], 1: []}
    arms: list[float] = []

    def telemetry(i: int) -> Telemetry | None:
        t = real_tel(i)
        return None if t is None else dataclasses.replace(t, ready_to_arm=link.time_s >= ready_at)

    def arm(i: int) -> LinkAck:
        arms.append(link.time_s)
        return real_arm(i)

    link.telemetry = telemetry  # type: ignore[method-assign]
    link.arm = arm  # type: ignore[method-assign]
    link.status_texts = lambda i: [texts[i].pop()] if texts[i] else []  # type: ignore[method-assign]
    c = MissionClient(link, plan())
    c.connect()
    c.arm()
    res = c.result(False)
    assert res.members == (0, 1) and len(arms) == 2 and min(arms) >= ready_at
    assert any("waiting for the vehicles' pre-arm checks: [0, 1]" in e for e in res.events)
    assert any("vehicle 0 says (CRITICAL, at 1.00): Arming denied: estimator not ready" in e
               for e in res.events)


def test_a_vehicle_never_ready_is_dropped_after_the_timeout() -> None:
    link = team()
    real_tel = link.telemetry

    def telemetry(i: int) -> Telemetry | None:
        t = real_tel(i)
        return None if t is None else dataclasses.replace(t, ready_to_arm=i == 0)

    link.telemetry = telemetry  # type: ignore[method-assign]
    c = MissionClient(link, dataclasses.replace(plan(), ready_timeout_s=2.0))
    c.connect()
    t0 = link.time_s
    c.arm()
    res = c.result(False)
    assert res.members == (0,) and res.dropped[0][0] == 1
    assert res.dropped[0][1] - t0 == pytest.approx(2.0, abs=0.1 + 1e-9)  # one poll late at most
    assert any("vehicle 1 dropped: pre-arm checks: timed out after 2 s" in e for e in res.events)


def test_tau_is_integrated_through_the_offboard_retries() -> None:
    """OFFBOARD refused twice for one vehicle (1 s apart): guidance ticks through the retries, and τ
    is integrated over exactly the link time that passed since guidance began."""
    link = team()
    real_set_mode = link.set_mode
    refusals = {1: 2}

    def set_mode(i: int, mode: Mode) -> LinkAck:
        if mode is Mode.OFFBOARD and refusals.get(i, 0) > 0:
            refusals[i] -= 1
            return LinkAck("set_mode(OFFBOARD)", None, "no COMMAND_ACK")
        return real_set_mode(i, mode)

    link.set_mode = set_mode  # type: ignore[method-assign]
    c = MissionClient(link, plan(5.0))
    for step in (c.connect, c.arm, c.takeoff, c.transition):
        step()
    integrated: list[float] = []
    real_integrate = c.integrate_tau

    def integrate(fld, x0, vel, tau, h):  # type: ignore[no-untyped-def]
        integrated.append(h)
        return real_integrate(fld, x0, vel, tau, h)

    c.integrate_tau = integrate  # type: ignore[method-assign]
    t0 = link.time_s
    sent: list[float] = []
    real_sp = link.set_attitude_target
    link.set_attitude_target = lambda i, q, th: (sent.append(link.time_s), real_sp(i, q, th))[1]  # type: ignore[method-assign]
    c.start_offboard()
    elapsed = link.time_s - t0
    assert elapsed >= c.plan.offboard_lead_s + 2 * c.plan.retry_s - 1e-9  # two refusals, 1 s apart
    assert sum(integrated) == pytest.approx(elapsed, abs=1e-9)
    # new setpoints at the guidance rate all along (not the last one repeated): 2 vehicles × 5 Hz
    assert len(sent) >= 2 * round(elapsed * c.plan.guidance_hz)
    c.guide()
    assert c.result(True).dropped == ()
