"""The JSBSim quadplane and its wrapper: silence, ground rest, hover margin, level flight, stall,
determinism, bad input. Flight checks use tiny PD loops written here (no ``autopilot/``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from helpers import replace_once

from sim.aircraft import MODELS_DIR, Aircraft, AircraftState, InitialConditions, available_models
from sim.errors import (
    AircraftError,
    AtmosphereError,
    ControlError,
    InitialConditionError,
    MalformedAircraftError,
    PhysicsStepError,
    UnknownAircraftError,
)

G = 9.80665


def test_loads_silently_and_writes_no_files(capfd: pytest.CaptureFixture[str], tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    ac = Aircraft("quadplane")
    ac.run(250)
    ac.state()
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert list(tmp_path.iterdir()) == []


def test_models_come_from_the_project() -> None:
    assert "quadplane" in available_models()
    assert Aircraft().folder == MODELS_DIR / "quadplane"


def test_rests_on_the_ground() -> None:
    ac = Aircraft(ic=InitialConditions(lat_deg=47.4, lon_deg=8.5, ground_alt_m=420.0, heading_deg=90.0))
    ac.run(round(5 / ac.dt))
    s = ac.state()
    assert s.on_ground
    assert math.hypot(*s.vel_ned_m_s) < 1e-3
    assert abs(s.euler_rad[0]) < 1e-3 and abs(s.euler_rad[1]) < 1e-3
    assert s.euler_rad[2] == pytest.approx(math.pi / 2, abs=1e-3)
    assert 0.1 < s.alt_agl_m < 0.3 and s.alt_msl_m == pytest.approx(420.0 + s.alt_agl_m, abs=0.01)
    assert (s.lat_deg, s.lon_deg) == pytest.approx((47.4, 8.5), abs=1e-7)
    assert s.accel_body_m_s2[2] == pytest.approx(-G, abs=0.05)  # the IMU feels the ground push


def _hover_step(ac: Aircraft, alt: float, base: float = 0.68) -> None:
    s = ac.state()
    phi, theta, _ = s.euler_rad
    p, q, r = s.rates_body_rad_s
    coll = base + 0.06 * (0.5 * (alt - s.alt_agl_m) + s.vel_ned_m_s[2])
    roll, pitch, yaw = -0.4 * phi - 0.08 * p, -0.4 * theta - 0.08 * q, -0.2 * r
    mix = (coll - roll + pitch + yaw, coll + roll - pitch + yaw, coll + roll + pitch - yaw,
           coll - roll - pitch - yaw)
    ac.set_controls(0, 0, 0, [min(max(m, 0.0), 1.0) for m in mix], 0)
    ac.step()


def test_hover_thrust_to_weight_at_least_1_5() -> None:
    ac = Aircraft(ic=InitialConditions(alt_agl_m=30.0))
    weight = ac.get_property("inertia/weight-lbs")
    assert 3.0 <= weight * 0.45359237 <= 6.0
    for _ in range(round(4 / ac.dt)):
        _hover_step(ac, 30.0)
    assert abs(ac.state().alt_agl_m - 30.0) < 1.0  # the PD hovers: throttle ~0.68 holds it
    peak = 0.0
    for _ in range(round(0.3 / ac.dt)):
        ac.set_controls(0, 0, 0, [1.0] * 4, 0)
        ac.step()
        peak = max(peak, sum(ac.get_property(f"propulsion/engine[{i}]/thrust-lbs") for i in range(4)))
    assert peak / weight >= 1.5


def test_lift_rotor_pairs_yaw_the_nose_right() -> None:
    ac = Aircraft(ic=InitialConditions(alt_agl_m=30.0))
    ac.set_controls(0, 0, 0, [0.75, 0.75, 0.6, 0.6], 0)  # rotors 0 and 1 (CCW from above) faster
    ac.run(round(0.5 / ac.dt))
    assert ac.state().rates_body_rad_s[2] > 0.05


def _level_hold(ac: Aircraft, v_ref: float, alt: float, integ: list[float]) -> None:
    s = ac.state()
    phi, theta, _ = s.euler_rad
    p, q, r = s.rates_body_rad_s
    err = (0.5 * (alt - s.alt_agl_m) + s.vel_ned_m_s[2]) / s.airspeed_m_s
    integ[0] += 0.3 * err * ac.dt
    integ[1] = min(max(integ[1] + 0.05 * (v_ref - s.airspeed_m_s) * ac.dt, 0.0), 1.0)
    elev = 2.5 * (integ[0] + err - theta) - 0.4 * q
    thr = integ[1] + 0.1 * (v_ref - s.airspeed_m_s)
    ac.set_controls(min(max(-1.5 * phi - 0.2 * p, -1), 1), min(max(elev, -1), 1), min(max(-r, -1), 1),
                    [0.0] * 4, min(max(thr, 0.0), 1.0))
    ac.step()


def test_level_flight_at_15_m_s_trim() -> None:
    """Trim from the README (elevator ~0.01, pusher ~0.62 at alpha ~3.4 deg) holds level flight."""
    ac = Aircraft(ic=InitialConditions(alt_agl_m=100.0, airspeed_m_s=15.0, pitch_deg=3.4))
    integ = [math.radians(3.4), 0.6]
    alts, speeds, thr = [], [], []
    for k in range(round(30 / ac.dt)):
        _level_hold(ac, 15.0, 100.0, integ)
        if k * ac.dt > 10:
            s = ac.state()
            alts.append(s.alt_agl_m)
            speeds.append(s.airspeed_m_s)
            thr.append(ac.controls()[-1])
    assert np.ptp(alts) < 0.5 and abs(np.mean(alts) - 100.0) < 0.5
    assert abs(np.mean(speeds) - 15.0) < 0.2
    assert 0.5 < np.mean(thr) < 0.75
    assert abs(ac.controls()[1]) < 0.1  # trim elevator near neutral


def test_stall_speed_from_clmax_at_most_11_m_s() -> None:
    ac = Aircraft()
    cl_max = max(ac_cl(ac, math.radians(a)) for a in np.arange(0, 20, 0.25))
    weight_n = ac.get_property("inertia/weight-lbs") * 4.4482216
    wing = ac.get_property("metrics/Sw-sqft") * 0.3048**2
    v_stall = math.sqrt(2 * weight_n / (1.225 * wing * cl_max))
    assert 1.1 < cl_max < 1.4
    assert v_stall <= 11.0


def ac_cl(ac: Aircraft, alpha: float) -> float:
    """The lift table at ``alpha``, evaluated by JSBSim itself in a fresh air start."""
    probe = Aircraft(ic=InitialConditions(alt_agl_m=500.0, airspeed_m_s=15.0, pitch_deg=math.degrees(alpha)))
    probe.step()
    return probe.get_property("aero/function/CL-wing")


@pytest.mark.slow
def test_level_flight_holds_at_10_8_m_s() -> None:
    ac = Aircraft(ic=InitialConditions(alt_agl_m=100.0, airspeed_m_s=13.0, pitch_deg=5.5))
    integ = [math.radians(5.5), 0.55]
    for k in range(round(50 / ac.dt)):
        _level_hold(ac, 13.0 - 2.2 * min(1.0, k * ac.dt / 20), 100.0, integ)
    s = ac.state()
    assert abs(s.alt_agl_m - 100.0) < 1.0 and s.airspeed_m_s == pytest.approx(10.8, abs=0.2)


def _fly(ac: Aircraft, n: int) -> AircraftState:
    for k in range(n):
        ac.set_controls(0.1 * math.sin(0.01 * k), 0.05, -0.02, [0.7, 0.7, 0.69, 0.71], 0.3)
        ac.step()
    return ac.state()


def test_two_instances_are_deterministic_and_independent() -> None:
    a, b = Aircraft(ic=InitialConditions(alt_agl_m=50.0)), Aircraft(ic=InitialConditions(alt_agl_m=50.0))
    b.set_wind_ned(3.0, 0.0)  # b's wind must not leak into c
    c = Aircraft(ic=InitialConditions(alt_agl_m=50.0))
    sa, sc = _fly(a, 500), _fly(c, 500)
    assert sa == sc
    assert a.wind_ned() == (0.0, 0.0, 0.0) and b.wind_ned()[0] == pytest.approx(3.0)
    a.reset(InitialConditions(alt_agl_m=50.0))  # a reset instance replays the same flight
    assert _fly(a, 500) == sa


def test_turbulence_is_reproducible_per_seed() -> None:
    runs = []
    for seed in (7, 7, 8):
        ac = Aircraft(ic=InitialConditions(alt_agl_m=100.0, airspeed_m_s=15.0, pitch_deg=3.4))
        ac.set_turbulence("milspec", wind_at_6m_m_s=5.0, severity=3, seed=seed)
        runs.append(_fly(ac, 300))
    assert runs[0] == runs[1] and runs[0] != runs[2]


def test_state_record_is_frozen_and_quaternion_matches_euler() -> None:
    ac = Aircraft(ic=InitialConditions(alt_agl_m=50.0, heading_deg=30.0))
    s = _fly(ac, 200)
    with pytest.raises(AttributeError):
        s.time_s = 0.0  # type: ignore[misc]
    w, x, y, z = s.quat_wxyz
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(2 * (w * y - z * x))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)) % (2 * math.pi)
    assert (roll, pitch, yaw) == pytest.approx(s.euler_rad, abs=1e-9)
    assert s.time_s == pytest.approx(200 * ac.dt)


def test_unknown_aircraft_name() -> None:
    with pytest.raises(UnknownAircraftError, match=r"available: .*quadplane"):
        Aircraft("no_such_plane")
    with pytest.raises(UnknownAircraftError):
        Aircraft("../quadplane")
    with pytest.raises(ValueError):  # the built-in base catches it too
        Aircraft("c172x")  # a JSBSim bundled model is not a project model


def test_malformed_aircraft_folder(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(MalformedAircraftError, match=r"no empty\.xml"):
        Aircraft("empty", models_dir=tmp_path)
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "broken.xml").write_text("<fdm_config name='broken'><metrics>")
    with pytest.raises(MalformedAircraftError, match="could not load"):
        Aircraft("broken", models_dir=tmp_path)
    (tmp_path / "glider").mkdir()
    (tmp_path / "glider" / "glider.xml").write_text(
        (MODELS_DIR / "quadplane" / "quadplane.xml").read_text().split("<propulsion>")[0]
        + (MODELS_DIR / "quadplane" / "quadplane.xml").read_text().split("</propulsion>")[1])
    with pytest.raises(MalformedAircraftError, match="5 engines"):
        Aircraft("glider", models_dir=tmp_path)
    assert capfd.readouterr() == ("", "")
    assert issubclass(MalformedAircraftError, AircraftError) and issubclass(AircraftError, ValueError)


@pytest.mark.parametrize("controls", [
    (math.nan, 0, 0, [0, 0, 0, 0], 0),
    (0, 0, math.inf, [0, 0, 0, 0], 0),
    (0, 0, 0, [0, math.nan, 0, 0], 0),
    (0, 1.5, 0, [0, 0, 0, 0], 0),
    (0, 0, 0, [0, 0, 0, 1.01], 0),
    (0, 0, 0, [0, 0, 0, 0], -0.1),
    (0, 0, 0, [0, 0, 0], 0),
])
def test_bad_controls_are_refused_and_nothing_is_written(controls: tuple) -> None:
    ac = Aircraft()
    ac.set_controls(0.1, 0.2, 0.3, [0.4, 0.5, 0.6, 0.7], 0.8)
    with pytest.raises(ControlError):
        ac.set_controls(*controls)
    assert ac.controls() == pytest.approx((0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8))
    ac.step()  # the simulation keeps running


def test_bad_initial_conditions_dt_and_atmosphere() -> None:
    with pytest.raises(InitialConditionError):
        InitialConditions(lat_deg=math.nan)
    with pytest.raises(InitialConditionError):
        InitialConditions(alt_agl_m=-1.0)
    with pytest.raises(InitialConditionError):
        InitialConditions(airspeed_m_s=10.0)  # on the ground
    ac = Aircraft()
    with pytest.raises(ValueError):
        ac.dt = 1 / 100  # below the 200 Hz physics floor
    with pytest.raises(ValueError):
        ac.set_wind_ned(math.nan, 0)
    with pytest.raises(ValueError):
        ac.set_turbulence("gusty")
    with pytest.raises(AircraftError):
        ac.get_property("no/such/property")
    ac.dt = 1 / 400
    assert ac.dt == 1 / 400


def test_wind_moves_the_air_not_the_parked_aircraft_and_shows_in_airspeed() -> None:
    ac = Aircraft()
    ac.set_wind_ned(0.0, 5.0)
    ac.run(round(2 / ac.dt))
    s = ac.state()
    assert s.on_ground and math.hypot(*s.vel_ned_m_s) < 0.05
    assert s.airspeed_m_s == pytest.approx(5.0, abs=0.05)


@pytest.mark.parametrize(("call", "error", "msg"), [
    (lambda ac: ac.set_controls("0.1", 0, 0, [0, 0, 0, 0], 0), ControlError, "aileron must be a finite"),
    (lambda ac: ac.set_controls(0, None, 0, [0, 0, 0, 0], 0), ControlError, "elevator"),
    (lambda ac: ac.set_controls(0, 0, 0, 0.5, 0), ControlError, "lift_throttles must be a sequence"),
    (lambda ac: ac.set_controls(0, 0, 0, [0, 0, 0, 0], True), ControlError, "pusher_throttle"),
    (lambda ac: ac.set_wind_ned("3", 0.0), AtmosphereError, "north_m_s must be a finite number"),
    (lambda ac: ac.set_wind_ned(0.0, math.inf), AtmosphereError, "east_m_s"),
    (lambda ac: ac.set_turbulence(wind_at_6m_m_s="5"), AtmosphereError, "wind_at_6m_m_s"),
    (lambda ac: ac.set_turbulence(seed=True), AtmosphereError, "seed"),
    (lambda ac: ac.set_turbulence(severity=2.0), AtmosphereError, "severity"),
    (lambda ac: setattr(ac, "dt", "0.004"), PhysicsStepError, "dt must be a number"),
    (lambda ac: setattr(ac, "dt", 0.0), PhysicsStepError, r"\(0, 1/200\]"),
])
def test_bad_types_give_named_errors_and_change_nothing(call, error, msg) -> None:
    ac = Aircraft(ic=InitialConditions(alt_agl_m=50.0))
    ac.set_controls(0.1, 0.2, 0.3, [0.4, 0.5, 0.6, 0.7], 0.8)
    with pytest.raises(error, match=msg):
        call(ac)
    assert ac.controls() == pytest.approx((0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8))
    assert ac.wind_ned() == (0.0, 0.0, 0.0) and ac.dt == 1 / 250
    ac.step()
    assert math.isfinite(ac.state().alt_msl_m)


def test_numpy_numbers_are_accepted_as_controls() -> None:
    ac = Aircraft()
    ac.set_controls(np.float32(0.1), np.float64(0.0), 0, np.array([0.1, 0.1, 0.1, 0.1]), np.float32(0.0))
    assert ac.controls()[0] == pytest.approx(0.1)


def test_bad_initial_condition_and_folder_types() -> None:
    with pytest.raises(InitialConditionError, match="lat_deg must be a finite number"):
        InitialConditions(lat_deg="47")  # type: ignore[arg-type]
    with pytest.raises(InitialConditionError, match="alt_agl_m"):
        InitialConditions(alt_agl_m="50")  # type: ignore[arg-type]
    with pytest.raises(AircraftError, match="models_dir must be a path"):
        Aircraft(models_dir=5)  # type: ignore[arg-type]


def _copy_model(tmp_path: Path) -> Path:
    import shutil

    shutil.copytree(MODELS_DIR / "quadplane", tmp_path / "quadplane")
    return tmp_path / "quadplane"


def test_malformed_engines_and_metrics(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    import shutil

    folder = _copy_model(tmp_path / "a")
    shutil.rmtree(folder / "Engines")
    with pytest.raises(MalformedAircraftError, match="lift_motor"):  # JSBSim's reason is kept
        Aircraft(models_dir=tmp_path / "a")
    folder = _copy_model(tmp_path / "b")
    (folder / "Engines" / "lift_prop.xml").write_text("<propeller><broken")
    with pytest.raises(MalformedAircraftError, match="lift_prop"):
        Aircraft(models_dir=tmp_path / "b")
    folder = _copy_model(tmp_path / "c")
    xml = folder / "quadplane.xml"
    xml.write_text(replace_once(xml.read_text(), '<wingarea unit="M2"> 0.50 </wingarea>', ""))
    # JSBSim itself loads this (wing area 0, so no aerodynamic force at all): the wrapper refuses it
    with pytest.raises(MalformedAircraftError, match="no positive wing area"):
        Aircraft(models_dir=tmp_path / "c")
    assert capfd.readouterr() == ("", "")


@pytest.mark.parametrize("model", ["milspec", "tustin"])
def test_turbulence_survives_reset_finite_and_reproducible(model: str) -> None:
    # the turbulence setting is re-applied on reset; the Tustin filter went NaN when it was applied
    # before JSBSim's run_ic()
    ic = InitialConditions(alt_agl_m=100.0, airspeed_m_s=15.0, pitch_deg=3.4)
    runs = []
    for _ in range(2):
        ac = Aircraft(ic=ic)
        ac.set_turbulence(model, wind_at_6m_m_s=8.0, severity=4, seed=3)
        ac.reset(ic)
        runs.append(_fly(ac, 500))
    assert runs[0] == runs[1]
    s = runs[0]
    assert all(math.isfinite(x) for x in (*s.vel_ned_m_s, *s.euler_rad, *s.rates_body_rad_s, s.airspeed_m_s))
    assert ac.get_property("atmosphere/turb-type") == {"milspec": 3, "tustin": 4}[model]
