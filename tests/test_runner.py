"""A shortened flight mission end to end, in-process: 3 vehicles, 60 s of formation after the
transition; the logs it leaves (tlog through pymavlink, CSV columns, summary keys and metrics)."""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import time
from pathlib import Path

import pytest
from helpers import replace_once
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from autopilot import AirframeParams, LateralParams
from missions.client import VEHICLE_PARAMS, Stage
from missions.config.faults import TurbulenceLevel
from missions.config.flight import FlightConfigError, TurbulenceKind, load_flight, resolve_mission
from missions.config.kinds import FieldKind
from missions.link import InProcessLink
from missions.link.mavlink import CLIENT_STREAM_RATES
from missions.logs import CSV_COLUMNS, SUMMARY_KEYS, RunStatus
from missions.runner import Progress, Runner, RunnerError, fly, make_link, make_plan, parse_endpoint

N, DURATION = 3, 60.0
# The flight is deterministic on one install (the seed drives turbulence only, and there is none);
# another install moves it by round-off in the closed loop, a far smaller disturbance than a steady
# 1 m/s wind or light turbulence. Measured over those (the calm run; 1 m/s from N, E, S, W;
# MIL-F-8785C at 3 m/s, severity 1, seeds 1-3; this mission, numpy 2.4.6, scipy 1.17.1, JSBSim 1.3.3):
#   avg_es 3.40-7.45 m, avg_ec1 1.99-3.55, max bank 26.8-31.4°, min airspeed 12.3-12.9 m/s,
#   min separation 13.6-15.0 m, formation start 34.2-34.7 s.
# The calm run is well conditioned (a steady 1e-9, 1e-6 or 1e-3 m/s wind moves avg_es by < 1e-3 m),
# and is held to docs/missions.md's figures (DNGVF 3.41 m / 2.09) within half those ranges (GVF's
# 27.4 / 27.5 are far outside).
AVG_ES_M, AVG_ES_TOL = 3.41, 2.0
AVG_EC1, AVG_EC1_TOL = 2.09, 0.8


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Progress]]:
    m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(vehicles=N, duration_s=DURATION)
    out = tmp_path_factory.mktemp("flight") / "dngvf"
    seen: list[Progress] = []
    res = fly(m, out, progress=seen.append)
    assert res.status is RunStatus.COMPLETE
    return out, seen


def test_files_and_progress(run_dir: tuple[Path, list[Progress]]) -> None:
    out, seen = run_dir
    names = sorted(p.name for p in out.iterdir())
    assert names == ["events.log", "log.csv", "summary.json", *(f"vehicle{i}.tlog" for i in range(N))]
    stages = [p.stage for p in seen]
    assert stages[0] is Stage.TAKEOFF and stages[-1] is Stage.DONE and Stage.GUIDANCE in stages
    fr = [p.formation_fraction for p in seen if p.stage is Stage.GUIDANCE]
    assert fr == sorted(fr) and fr[-1] == pytest.approx(1.0)
    assert "offboard" in (out / "events.log").read_text()


def test_tlog_parses_with_pymavlink(run_dir: tuple[Path, list[Progress]]) -> None:
    out, _ = run_dir
    summary = json.loads((out / "summary.json").read_text())
    rows: dict[str, list[str]] = {}
    with (out / "log.csv").open(newline="") as fh:
        for r in csv.DictReader(fh):
            rows.setdefault(r["vehicle"], []).append(r["time_s"])
    for i in range(N):
        mlog = mavutil.mavlink_connection(str(out / f"vehicle{i}.tlog"))
        kinds: dict[str, int] = {}
        stamps = []
        names = set()
        while (msg := mlog.recv_match()) is not None:
            if msg.get_type() == "BAD_DATA":
                pytest.fail(f"bad data in vehicle{i}.tlog")
            kinds[msg.get_type()] = kinds.get(msg.get_type(), 0) + 1
            assert msg.get_srcSystem() == i + 1
            stamps.append(msg._timestamp)
            if msg.get_type() == "NAMED_VALUE_FLOAT":
                names.add(msg.name)
        for k in ("HEARTBEAT", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE", "VFR_HUD",
                  "EXTENDED_SYS_STATE", "ATTITUDE_TARGET", "NAMED_VALUE_FLOAT"):
            assert kinds.get(k, 0) > 0, k
        assert names == {"es", "ec1", "ec2", "tau1", "tau2"}
        assert all(b >= a for a, b in itertools.pairwise(stamps))
        # the tlog's clock is the run's: link time 0 (the first sample) to the end, µs stamps
        span = stamps[-1] - stamps[0]
        assert span == pytest.approx(summary["sim_time_s"], abs=1e-3)
        # one GLOBAL_POSITION_INT per log row, rows at 5 Hz of sim time from 0, plus the end's own
        # when the run ends between two (floor(span · 5) + 1 instants, + 1)
        assert kinds["GLOBAL_POSITION_INT"] == len(rows[str(i)])
        grid = math.floor(span * 5 + 1e-6) + 1
        between = abs(span * 5 - round(span * 5)) > 1e-6
        assert len(set(rows[str(i)])) == grid + between


def test_csv_columns_and_rows(run_dir: tuple[Path, list[Progress]]) -> None:
    out, _ = run_dir
    with (out / "log.csv").open(newline="") as fh:
        rd = csv.DictReader(fh)
        assert tuple(rd.fieldnames or ()) == CSV_COLUMNS
        rows = list(rd)
    assert {r["vehicle"] for r in rows} == {"0", "1", "2"}
    form = [r for r in rows if r["t_formation_s"] != ""]  # the guidance ticks
    assert len(form) == N * round(DURATION * 5)
    for r in form:
        assert r["stage"] == "guidance" and r["mode"] == "OFFBOARD" and r["vtol_state"] == "FW"
        for k in ("tau1", "tau2", "es_m", "ec1", "ec2", "vx_cmd_m_s", "roll_sp_deg", "thrust_sp", "x_m"):
            assert math.isfinite(float(r[k])), k
        assert float(r["x_m"]) == pytest.approx(float(r["east_m"]), abs=1e-3)  # field frame = ENU
    t_form = [float(r["t_formation_s"]) for r in form]
    assert min(t_form) == pytest.approx(0.2) and max(t_form) == pytest.approx(DURATION)
    assert rows[0]["stage"] == "takeoff" and rows[0]["t_formation_s"] == ""


def test_no_instant_is_logged_twice(run_dir: tuple[Path, list[Progress]]) -> None:
    """One row per (time, vehicle): the formation phase's first tick is not also a recorder sample."""
    out, _ = run_dir
    with (out / "log.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    keys = [(r["time_s"], r["vehicle"]) for r in rows]
    assert len(keys) == len(set(keys))
    first = min(float(r["time_s"]) for r in rows if r["t_formation_s"] != "")
    at_first = [r for r in rows if float(r["time_s"]) == first]
    assert len(at_first) == N and all(r["t_formation_s"] != "" for r in at_first)  # the tick's rows


def test_summary_keys_and_metrics(run_dir: tuple[Path, list[Progress]]) -> None:
    out, _ = run_dir
    s = json.loads((out / "summary.json").read_text())
    assert set(SUMMARY_KEYS) <= set(s)
    assert s["complete"] is True and s["status"] == "complete" and s["error"] is None
    assert s["field"] == "dngvf" and s["vehicles"] == N and s["seed"] == 0 and s["link"] == "in-process"
    assert {"numpy", "jsbsim", "pymavlink", "python"} <= set(s["packages"])
    assert s["sim_time_s"] == pytest.approx(s["formation_start_s"] + DURATION)
    # a take-off climbs no faster than MPC_TKO_SPEED = 3 m/s (80 m), then the transition and 1.5 s of
    # setpoints before OFFBOARD; the transition takes ≈ 5 s (measured 34.2-34.7 s in all, above)
    assert 80.0 / 3.0 + 1.5 < s["formation_start_s"] < 40.0
    assert s["tau_substep_limit_hits"] == 0  # the consensus bound never asks more than the 400 allowed
    assert s["wall_time_s"] > 0 and s["real_time_factor"] == pytest.approx(s["sim_time_s"] / s["wall_time_s"],
                                                                            rel=0.05)
    m = s["metrics"]
    assert m["window_s"] == pytest.approx([50.0, 60.0])
    for k in ("avg_es", "avg_ec1", "avg_ec2", "max_bank_deg", "min_airspeed_m_s", "min_separation_m"):
        assert isinstance(m[k], float) and math.isfinite(m[k]), k
    assert m["avg_es"] == pytest.approx(AVG_ES_M, abs=AVG_ES_TOL)
    assert m["avg_ec1"] == pytest.approx(AVG_EC1, abs=AVG_EC1_TOL)
    # e_c2 decays to the round-off of τ2 (≈ 1e3 · 2e-16 per difference; 0 or 7.6e-14 measured)
    assert 0 <= m["avg_ec2"] < 1e-9
    lat, tecs = LateralParams(), AirframeParams().tecs  # the firmware's and the client's trims
    # the roll setpoint is clipped at FW_R_LIM = 40°, the roll loop (0.4 s) overshoots it by < 5°;
    # joining the formation from the ground grid needs turns (measured 26.8-31.4°)
    assert 20.0 < m["max_bank_deg"] <= lat.fw_r_lim + 5.0
    # above the stall speed, at or below cruise (TECS trims to 15 m/s; measured 12.3-12.9 m/s)
    assert tecs.airspeed.fw_airspd_stall < m["min_airspeed_m_s"] < tecs.airspeed.fw_airspd_trim
    # on the ground they stand 15 m apart, the least distance can only be smaller (measured 13.6-15.0)
    assert 12.0 < m["min_separation_m"] <= 15.0
    assert s["mission_config"]["team"]["vehicles"] == N
    # every vehicle's parameters as flown: the firmware answered each with its own set's value
    assert len(s["vehicle_params"]) == N
    for vp in s["vehicle_params"]:
        assert set(vp) == set(VEHICLE_PARAMS) and {p["source"] for p in vp.values()} == {"vehicle"}
        assert vp["FW_AIRSPD_TRIM"]["value"] == tecs.airspeed.fw_airspd_trim
        assert vp["FW_R_LIM"]["value"] == lat.fw_r_lim
    assert s["tlog"].startswith("encoded")  # in-process: no wire to record


def test_csv_reproduces_the_summary_averages(run_dir: tuple[Path, list[Progress]]) -> None:
    out, _ = run_dir
    m = json.loads((out / "summary.json").read_text())["metrics"]
    with (out / "log.csv").open(newline="") as fh:
        form = [r for r in csv.DictReader(fh) if r["t_formation_s"] != ""]
    lo, hi = m["window_s"]
    ticks: dict[float, list[dict[str, str]]] = {}
    for r in form:
        if lo - 1e-6 <= float(r["t_formation_s"]) <= hi + 1e-6:
            ticks.setdefault(float(r["t_formation_s"]), []).append(r)
    t = sorted(ticks)
    assert len(t) == round((hi - lo) * 5) + 1 and all(len(ticks[k]) == N for k in t)

    def avg(col: str) -> float:
        y = [sum(abs(float(r[col])) for r in ticks[k]) / N for k in t]
        return sum(0.5 * (t[i + 1] - t[i]) * (y[i + 1] + y[i]) for i in range(len(t) - 1)) / (t[-1] - t[0])

    # the CSV keeps e_c's significant digits: under DNGVF e_c2 decays to round-off (≈ 1e-13, or 0)
    assert 0 <= m["avg_ec2"] < 1e-9
    assert avg("ec2") == pytest.approx(m["avg_ec2"], rel=1e-6, abs=0.0)
    assert avg("ec1") == pytest.approx(m["avg_ec1"], rel=1e-6, abs=0.0)
    assert avg("es_m") == pytest.approx(m["avg_es"], rel=1e-4)  # es_m: 0.1 mm


def test_a_run_that_lost_a_vehicle_is_partial_not_complete(tmp_path: Path) -> None:
    """Vehicle 1's radio is cut 2 s into the formation phase: the run flies to its end with vehicle 0
    and says so: status "partial" (exit 4), not complete, the error naming who was dropped."""
    from missions.cli.run import PARTIAL, exit_status

    m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(vehicles=2, duration_s=8.0)
    link = make_link(m)
    assert isinstance(link, InProcessLink)

    def on_sample(t: float, stage: Stage) -> None:
        if stage is Stage.GUIDANCE and r._t_formation0 is not None and t > r._t_formation0 + 2.0:
            link.cut(1)

    r = Runner(m, link, tmp_path / "run", on_sample=on_sample)
    res = r.run()
    s = res.summary
    assert res.status is RunStatus.PARTIAL and s["status"] == "partial" and s["complete"] is False
    assert [d[0] for d in s["dropped"]] == [1]
    assert "flown to the end by vehicles [0]" in s["error"] and "dropped: 1 at" in s["error"]
    # the formation phase ran its whole length with the one left
    assert s["formation_time_s"] == pytest.approx(8.0, abs=0.2 + 1e-9)
    assert exit_status(RunStatus.PARTIAL) == PARTIAL == 4 and exit_status(RunStatus.COMPLETE) == 0
    assert exit_status(RunStatus.FAILED) == 3


def test_runner_refuses_a_link_of_the_wrong_size(tmp_path: Path) -> None:
    m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(vehicles=2, field=FieldKind.GVF)
    link = make_link(m.with_overrides(vehicles=1))
    with pytest.raises(RunnerError, match="2 vehicles, the link has 1"):
        Runner(m, link, tmp_path / "x")
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("url", ["tcp://127.0.0.1:14540", "udp://127.0.0.1", "14540", "udp://:14540"])
def test_bad_endpoints(url: str) -> None:
    with pytest.raises(RunnerError, match=r"udp://127\.0\.0\.1:14540"):
        parse_endpoint(url)
    assert parse_endpoint("udp://127.0.0.1:14550") == ("127.0.0.1", 14550)


@pytest.mark.slow
def test_same_command_over_mavlink_to_dngvf_sim(tmp_path: Path) -> None:

    from mavlink_helpers import dngvf_sim, free_port_block

    from missions.cli import main

    # 2 vehicles at 4x real time, well within what the server alone keeps up (bench_mavlink): on a
    # CI machine whose other core runs another test it keeps the schedule (at 8x it fell behind)
    # COM_OF_LOSS_T: PX4's 1 s of wall-clock silence at 4x is 4 s simulated (see test_client.py)
    base, speed = free_port_block(4), 4.0
    out = tmp_path / "udp"
    with dngvf_sim(2, base, speed, params={"COM_OF_LOSS_T": speed * 1.0}):
        assert main(["run", "sitl_8vtol", "--out", str(out), "--vehicles", "2", "--duration", "20", "--quiet",
                     "--endpoint", f"udp://127.0.0.1:{base}"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] and s["link"] == f"udp://127.0.0.1:{base}" and s["vehicles"] == 2
    assert s["metrics"]["window_s"] is not None and math.isfinite(s["metrics"]["avg_es"])
    assert s["dropped"] == []  # neither vehicle left OFFBOARD: the setpoint stream kept them in it
    # What holds whatever the load (how many ticks fit into the 20 s depends on how fast this
    # machine computes them at 4× real time, which is bench/'s business), on the link's clock (log
    # time_s, ms; events.log stamps, 10 ms): every tick has both vehicles in OFFBOARD fixed-wing
    # flight; ticks are at least a guidance period (0.2 s) apart, never faster, the first a period
    # after the formation phase began (the OFFBOARD event), the last at its end, 20 s later.
    with (out / "log.csv").open(newline="") as fh:
        form = [r for r in csv.DictReader(fh) if r["t_formation_s"]]
    by_t: dict[float, list[dict[str, str]]] = {}
    for r in form:
        by_t.setdefault(float(r["time_s"]), []).append(r)
    t = sorted(by_t)
    assert all(sorted(r["vehicle"] for r in by_t[k]) == ["0", "1"] for k in t)
    assert all(r["mode"] == "OFFBOARD" and r["vtol_state"] == "FW" for r in form)
    began = [float(line[1:line.index("]")]) for line in (out / "events.log").read_text().splitlines()
             if "] offboard:" in line]
    assert len(began) == 1
    assert all(b - a >= 0.2 - 1e-3 for a, b in itertools.pairwise(t)) and len(t) <= 20 * 5
    assert t[0] >= began[0] + 0.2 - 0.006 and t[-1] >= began[0] + 20.0 - 0.006
    # the tlog is the wire: vehicle 1's own frames at their own rate (GLOBAL_POSITION_INT at the 20 Hz
    # of its time the link asked for at connect, counted on its own stamps) and the setpoints sent
    assert s["tlog"].startswith("raw")
    mlog = mavutil.mavlink_connection(str(out / "vehicle1.tlog"))
    stamps, setpoints = [], 0
    while (msg := mlog.recv_match()) is not None:
        if msg.get_type() == "GLOBAL_POSITION_INT" and msg.get_srcSystem() == 2:
            stamps.append(msg.time_boot_ms / 1000.0)
        elif msg.get_type() == "SET_ATTITUDE_TARGET" and msg.get_srcSystem() == 245:
            setpoints += 1
    asked = CLIENT_STREAM_RATES[mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT]
    later = [t for t in stamps if t >= stamps[0] + 5.0]  # the endpoint's own 50 Hz until connect
    rate = (len(later) - 1) / (later[-1] - later[0])
    assert rate == pytest.approx(asked, rel=0.02)  # whole-ms stamps and the endpoint's 1-ms step
    # the 20-Hz stream through the 20-s formation phase: 400 sends; one due while the client was busy
    # is not made up in a burst, so a loaded machine loses a few (10 % is 4 x PX4's 2-Hz minimum margin)
    assert setpoints >= 0.9 * 20 * 20


def test_no_server_on_the_endpoint_names_it_and_the_wait(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    from mavlink_helpers import free_port_block

    from missions.cli import main

    base, out = free_port_block(3), tmp_path / "udp"  # free and unserved
    t0 = time.monotonic()
    assert main(["run", "sitl_8vtol", "--out", str(out), "--vehicles", "3", "--duration", "20", "--quiet",
                 "--endpoint", f"udp://127.0.0.1:{base}", "--connect-timeout", "1.5"]) == 3
    assert time.monotonic() - t0 < 30.0  # the short timeout: a wait of the default 30 s lasts 30 s at least
    why = (f"mission ended at stage connect: no HEARTBEAT from any vehicle on "
           f"udp://127.0.0.1:{base}-{base + 2} within 1.5 s")
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["complete"] is False and s["error"] == why
    assert why in capsys.readouterr().out


@pytest.mark.parametrize("bad", ["0", "-1", "nan", "inf"])
def test_bad_connect_timeout_is_refused_before_flying(tmp_path: Path, bad: str,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    from missions.cli import main

    out = tmp_path / "x"
    assert main(["run", "sitl_8vtol", "--out", str(out), "--quiet", "--connect-timeout", bad]) == 1
    assert "--connect-timeout must be > 0" in capsys.readouterr().err and not out.exists()


def test_endpoint_ports_are_port_plus_i_for_any_team_size(tmp_path: Path) -> None:
    from mavlink_helpers import free_port_block

    from missions.link import MavlinkLink
    from missions.runner import endpoint_ports
    from sim.server import ServerConfig, SimServer
    from sim.world import WorldConfig

    assert endpoint_ports(14540, 12) == tuple(range(14540, 14552))  # not PX4's 14549 for i > 9
    with pytest.raises(RunnerError, match=r"port 65530 leaves no room for 12 vehicles"):
        endpoint_ports(65530, 12)
    # twelve vehicles: --endpoint and `dngvf sim --vehicles 12 --port BASE --local-port BASE+12` agree
    text = replace_once(resolve_mission("sitl_8vtol").read_text(), "vehicles = 8", "vehicles = 12")
    (tmp_path / "m12.toml").write_text(text)
    m = load_flight(tmp_path / "m12.toml")
    base = free_port_block(24)
    link = make_link(m, f"udp://127.0.0.1:{base}")
    try:
        assert isinstance(link, MavlinkLink) and link.ports == tuple(range(base, base + 12))
        cfg = ServerConfig(world=WorldConfig(n_vehicles=12), port=base, local_port=base + 12, gcs=False)
        with SimServer(cfg) as srv:
            for k in range(500):  # 2 s simulated, every endpoint served at every step
                srv.world.step()
                for ep in srv.endpoints:
                    ep.poll()
                    ep.tick()
                if k % 5 == 0:
                    link.pump()
            link.pump()
        assert [i for i in range(12) if not link.heard(i)] == []  # vehicle i (system i + 1) on BASE + i
        east = [link.telemetry(i).position_ned_m[1] for i in range(12)]  # type: ignore[union-attr]
        assert east == pytest.approx([10.0 * i for i in range(12)], abs=0.5)  # each its own vehicle
    finally:
        link.close()


@pytest.mark.slow
def test_a_simulator_slower_than_asked_is_flown_on_its_own_clock(tmp_path: Path) -> None:
    """`dngvf sim` asked for 100x reaches ~13x here (8 vehicles; less on a loaded machine): the link
    keeps the vehicles' time, so the flight is the one flown at a speed it does reach (4x), and its
    surface error is the in-process one. On wall time x 100, τ would run 7x ahead of the aircraft.

    Measured (8 vehicles, 70 s of formation, window 50-70 s): in-process avg‖e_s‖ 4.39 m, avg|e_c1|
    1.79; over MAVLink at 4x 4.50 / 2.20, at 100x asked (13x reached) 4.43 / 2.13. Tolerances: 10 %
    between the two MAVLink runs (both errors) and for e_s against in-process; e_c1 is not held to
    in-process: it differs by ~20 % over MAVLink at every speed (the transport's latency in the
    loop, not the clock), as much as a 1 m/s breeze moves it in-process (1.99-3.55, above)."""
    from mavlink_helpers import dngvf_sim, free_port_block

    m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(duration_s=70.0)
    inproc = fly(m, tmp_path / "inproc").summary
    runs = {}
    for speed in (4.0, 100.0):
        base = free_port_block(16)
        # COM_OF_LOSS_T: the firmware's offboard timeout runs on its time, so at 4-13x a loaded
        # machine's 0.2 s stall would be 1-3 s of it; 5 s keeps a hiccup from failing the flight
        with dngvf_sim(8, base, speed, params={"COM_OF_LOSS_T": 5.0}):
            runs[speed] = fly(m, tmp_path / f"udp{speed:g}", endpoint=f"udp://127.0.0.1:{base}").summary
    for s in runs.values():
        assert s["status"] == "complete" and s["dropped"] == []
    fast, slow = runs[100.0], runs[4.0]
    assert fast["real_time_factor"] < 50.0  # it really could not keep 100x
    for key in ("avg_es", "avg_ec1"):
        assert fast["metrics"][key] == pytest.approx(slow["metrics"][key], rel=0.10), key
    assert fast["metrics"]["avg_es"] == pytest.approx(inproc["metrics"]["avg_es"], rel=0.10)
    # the formation phase is 70 s of the vehicles' time in each, whatever the wall took
    assert fast["formation_time_s"] == pytest.approx(70.0, abs=0.5)


@pytest.mark.slow
def test_in_a_5_m_s_breeze_the_surface_error_stays_within_twice_the_calm_one(tmp_path: Path) -> None:
    """Issue 14's cell (5 m/s, DNGVF): with the air-relative velocity flown on each vehicle's wind
    estimate, avg‖e_s‖ in a steady 5 m/s wind from the east (NED (0, -5, 0)) stays within 2× the
    calm figure; flown as the paper's law (ground velocity as heading and airspeed) it was 8× (23.9 m
    against 2.97, bench/bench_wind.py). Every vehicle flies to the end."""
    runs = {}
    for name, wind in (("calm", (0.0, 0.0, 0.0)), ("breeze", (0.0, -5.0, 0.0))):
        m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(duration_s=100.0, wind_ned_m_s=wind)
        runs[name] = fly(m, tmp_path / name).summary
    for s in runs.values():
        assert s["status"] == "complete" and s["dropped"] == []
    calm, breeze = runs["calm"]["metrics"], runs["breeze"]["metrics"]
    assert breeze["avg_es"] <= 2.0 * calm["avg_es"], (breeze["avg_es"], calm["avg_es"])  # measured 1.13×


@pytest.mark.slow
def test_in_5_m_s_of_wind_with_light_turbulence_dngvf_beats_gvf_on_all_three_averages(tmp_path: Path) -> None:
    """Issue 14's comparison in one cell of bench/bench_wind.py: the 8-VTOL mission in a 5 m/s wind
    from the north with light turbulence (W20 = 15 kt at the faults' index for it, docs/missions.md),
    100 s of formation. Both fields fly to the end with every vehicle, and DNGVF is below GVF on
    avg‖e_s‖, avg|e_c1| and avg|e_c2| (the bench's 200-s cell: 19.4 against 31.8 m, 10.1 against
    21.7, 0 against 0.32; DNGVF's avg|e_c2| is 0 by construction, GVF's is not)."""
    runs = {}
    for field in (FieldKind.GVF, FieldKind.DNGVF):
        m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(
            duration_s=100.0, wind_ned_m_s=(-5.0, 0.0, 0.0), field=field)
        m = dataclasses.replace(m, turbulence=TurbulenceKind.MILSPEC,
                                turbulence_wind_m_s=TurbulenceLevel.LIGHT.w20_m_s,
                                turbulence_severity=TurbulenceLevel.LIGHT.severity)
        runs[field] = fly(m, tmp_path / field.value).summary
    for s in runs.values():
        assert s["status"] == "complete" and s["dropped"] == []
    g, d = runs[FieldKind.GVF]["metrics"], runs[FieldKind.DNGVF]["metrics"]
    for key in ("avg_es", "avg_ec1", "avg_ec2"):
        assert d[key] < g[key], (key, d[key], g[key])


def test_the_safety_table_sets_the_separation_term(tmp_path: Path) -> None:
    base = resolve_mission("sitl_8vtol").read_text()
    m = load_flight(resolve_mission("sitl_8vtol"))
    assert m.min_separation_m == 8.0 and m.to_dict()["safety"] == {"min_separation_m": 8.0}
    sep = make_plan(m).separation
    assert sep is not None and (sep.min_separation_m, sep.vertical_gap_m, sep.near_m) == (8.0, 12.0, 16.0)
    off = tmp_path / "off.toml"
    off.write_text(base + "\n[safety]\nmin_separation_m = 0\n")
    assert make_plan(load_flight(off)).separation is None
    bad = tmp_path / "bad.toml"
    bad.write_text(base + "\n[safety]\nmin_separation_m = 1.5\n")
    with pytest.raises(FlightConfigError, match=r"safety\.min_separation_m: must be 0 \(off\) or at least"):
        load_flight(bad)
    bad.write_text(base + "\n[safety]\nmin_separation = 8\n")
    with pytest.raises(FlightConfigError, match=r"safety\.min_separation: unknown key"):
        load_flight(bad)


@pytest.mark.slow
def test_under_dngvf_the_team_leaves_the_grid_and_joins_up_8_m_apart_or_more(tmp_path: Path) -> None:
    """Issue 15: the 8-VTOL mission's closest pair came to 2.4 m while leaving the take-off grid
    (DNGVF, no separation). With the layered take-off and the vertical separation term it keeps
    min_separation_m = 8 m through the join-up (measured 10.6 m at 46 s; the paper's 400-s flight
    has the same minimum, docs/missions.md), and the averages stay within 10 % of the figures without
    it (measured 3.04 against 2.97 m, 0.96 against 0.98)."""
    runs = {}
    for name, min_sep in (("on", 8.0), ("off", 0.0)):
        m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(duration_s=100.0)
        runs[name] = fly(dataclasses.replace(m, min_separation_m=min_sep), tmp_path / name).summary
    on, off = runs["on"]["metrics"], runs["off"]["metrics"]
    assert runs["on"]["status"] == "complete" and runs["on"]["dropped"] == []
    assert on["min_separation_m"] >= 8.0, on["min_separation_m"]
    assert off["min_separation_m"] < 8.0  # the case it is for (measured 2.5 m)
    for key in ("avg_es", "avg_ec1"):
        assert on[key] <= 1.1 * off[key], (key, on[key], off[key])
