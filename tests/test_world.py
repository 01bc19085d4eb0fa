"""The lockstep world: determinism, independence of vehicles and of worlds, minimum distance, wind
and turbulence, configuration errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from autopilot.modes import Mode
from sim.aircraft import InitialConditions
from sim.errors import MalformedAircraftError, UnknownAircraftError, UnknownVehicleError, WorldConfigError
from sim.vehicle import VehicleState
from sim.world import MAX_WIND_M_S, Placement, Turbulence, World, WorldConfig

SIDE_BY_SIDE = WorldConfig(n_vehicles=8, spacing_m=10.0)


def _flight(w: World, alts: list[float], seconds: float = 12.0) -> list[tuple[VehicleState, ...]]:
    """Arm all, take off to ``alts``, then MC offboard velocity setpoints from 6 s; log at 5 Hz."""
    for i in range(len(w)):
        assert w.arm(i).accepted
        assert w.takeoff(i, alts[i]).accepted
    log = []
    for k in range(round(seconds / 0.2)):
        if k >= 30:
            for i in range(len(w)):
                w.set_position_target(i, velocity_ned=(1.0, 0.0, 0.0))
        if k == 35:
            assert all(w.set_mode(i, Mode.OFFBOARD).accepted for i in range(len(w)))
        w.run_for(0.2)
        log.append(w.states())
    return log


def test_eight_side_by_side_deterministic_and_independent() -> None:
    alts = [10.0 + i for i in range(8)]
    a = _flight(World(SIDE_BY_SIDE), alts)
    b = _flight(World(SIDE_BY_SIDE), alts)
    assert a == b  # bit-identical frozen states
    last = a[-1]
    assert all(s.mode is Mode.OFFBOARD for s in last)
    # no interaction: each vehicle flies its own commands from its own home, as one alone would
    alone = _flight(World(WorldConfig(placements=(Placement(east_m=30.0),))), [13.0])
    dev = max(math.dist(x[3].position_ned_m, y[0].position_ned_m) for x, y in zip(a, alone, strict=True))
    print(f"vehicle 3 of 8 vs the same vehicle alone: largest position difference {dev:.2e} m")
    assert dev < 1e-3
    home_e = [s.position_ned_m[1] for s in last]
    assert home_e == pytest.approx([10.0 * i for i in range(8)], abs=0.3)
    up = [-s.position_ned_m[2] for s in last]
    assert np.diff(up) == pytest.approx([1.0] * 7, abs=0.2)
    assert World(SIDE_BY_SIDE).min_distance.distance_m == pytest.approx(10.0, abs=1e-3)


def test_two_worlds_in_one_process_are_independent() -> None:
    cfg = WorldConfig(placements=(Placement(alt_agl_m=80.0, airspeed_m_s=15.0, pitch_deg=3.4),),
                      turbulence=Turbulence(wind_at_6m_m_s=5.0, severity=3), seed=7)
    ref = World(cfg)
    ref.run_until(5.0)
    w1, w2 = World(cfg), World(WorldConfig(n_vehicles=2))
    w2.arm(0)
    w2.takeoff(0, 5.0)
    for _ in range(round(5.0 / w1.dt)):  # interleaved step by step
        w1.step()
        w2.step()
    assert w1.states() == ref.states()


def test_seed_drives_turbulence_only() -> None:
    def run(seed: int, turb: bool) -> VehicleState:
        w = World(WorldConfig(placements=(Placement(alt_agl_m=80.0, airspeed_m_s=15.0, pitch_deg=3.4),),
                              turbulence=Turbulence(wind_at_6m_m_s=8.0, severity=4) if turb else None,
                              seed=seed))
        w.run_until(10.0)
        return w.state(0)

    assert run(1, True) == run(1, True)
    assert run(1, True) != run(2, True)
    assert run(1, False) == run(2, False)
    rng_world = World(WorldConfig(turbulence=Turbulence(severity=3)), rng=np.random.default_rng(1))
    assert len(rng_world) == 1


def test_min_distance_is_tracked() -> None:
    w = World(WorldConfig(placements=(Placement(), Placement(east_m=6.0), Placement(east_m=20.0))))
    assert w.min_distance.distance_m == pytest.approx(6.0, abs=1e-3)
    assert w.min_distance.pair == (0, 1)
    for i in range(3):
        w.arm(i)
        w.takeoff(i, 10.0)
    w.run_for(1.0)
    for k in range(40):  # fly 1 toward 0 in MC offboard
        for i in range(3):
            w.set_position_target(i, position_ned=(0.0, 3.0 if i == 1 else (0.0 if i == 0 else 20.0), -10.0))
        w.run_for(0.25)
        if k == 4:
            assert all(w.set_mode(i, Mode.OFFBOARD).accepted for i in range(3))
    m = w.min_distance
    print(f"min distance {m.distance_m:.2f} m at {m.time_s:.2f} s between {m.pair}")
    assert m.pair == (0, 1) and m.distance_m < 3.5
    assert w.summary()["min_distance_m"] == m.distance_m


def test_steady_wind() -> None:
    w = World(WorldConfig(placements=(Placement(alt_agl_m=100.0, airspeed_m_s=15.0, pitch_deg=3.4),),
                          wind_ned_m_s=(0.0, 5.0, 0.0)))
    w.run_for(30.0)  # loitering: over a circle the ground speed swings by twice the wind
    speeds, air = [], []
    for _ in range(100):
        w.run_for(0.3)
        s = w.state(0)
        speeds.append(math.hypot(*s.velocity_ned_m_s[:2]))
        air.append(s.airspeed_m_s)
    assert max(speeds) - min(speeds) > 7.0
    assert np.abs(np.array(air) - 15.0).max() < 1.5
    assert w.vehicle(0).aircraft.wind_ned() == pytest.approx((0.0, 5.0, 0.0))


def test_run_until_and_clock() -> None:
    w = World(WorldConfig(n_vehicles=2))
    w.run_until(0.1)
    assert w.steps == 25 and w.time_s == pytest.approx(0.1)
    w.run_until(0.05)  # never backwards
    assert w.steps == 25
    assert all(v.time_s == pytest.approx(0.1) for v in w.vehicles)
    assert w.vehicle(1).aircraft.time_s == pytest.approx(0.1)


@pytest.mark.parametrize(("kw", "msg"), [
    ({"physics_dt": 1 / 100}, "physics_dt"),
    ({"attitude_hz": 120.0}, "divide"),
    ({"position_hz": 0.0}, "position_hz"),
    ({"n_vehicles": 0}, "n_vehicles"),
    ({"wind_ned_m_s": (0.0, math.nan, 0.0)}, "wind"),
    ({"seed": -1}, "seed"),
    ({"placements": [Placement()]}, "tuple"),
])
def test_bad_world_config(kw: dict[str, object], msg: str) -> None:
    with pytest.raises(WorldConfigError, match=msg):
        WorldConfig(**kw)  # type: ignore[arg-type]


@pytest.mark.parametrize(("wind", "msg"), [
    ((100.5, 0.0, 0.0), r"wind_ned_m_s\[0\] must be within ±100 m/s .*got 100\.5"),
    ((0.0, -1e4, 0.0), r"wind_ned_m_s\[1\] must be within ±100 m/s"),
    ((0.0, 0.0, 250), r"wind_ned_m_s\[2\] must be within ±100 m/s .*got 250"),
    ((0.0, math.inf, 0.0), r"wind_ned_m_s\[1\] must be a finite number"),
    ((0.0, 0.0, "3"), r"wind_ned_m_s\[2\] must be a finite number"),
])
def test_steady_wind_is_checked_by_the_world_config(wind: tuple[object, ...], msg: str) -> None:
    with pytest.raises(WorldConfigError, match=msg):
        WorldConfig(wind_ned_m_s=wind)  # type: ignore[arg-type]
    assert MAX_WIND_M_S == 100.0
    assert WorldConfig(wind_ned_m_s=(100.0, -100, 0.0)).wind_ned_m_s == (100.0, -100, 0.0)  # the bound holds


def test_bad_turbulence_placement_and_index() -> None:
    with pytest.raises(WorldConfigError, match="severity"):
        Turbulence(severity=9)
    with pytest.raises(WorldConfigError, match="north_m"):
        Placement(north_m=math.inf)
    w = World(WorldConfig())
    with pytest.raises(UnknownVehicleError, match="no vehicle 3"):
        w.arm(3)
    with pytest.raises(IndexError):
        w.state(-1)


def test_unknown_and_malformed_aircraft(tmp_path: Path) -> None:
    with pytest.raises(UnknownAircraftError, match="nosuchplane"):
        World(WorldConfig(aircraft="nosuchplane"))
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "broken.xml").write_text("<fdm_config name='broken'><metrics>")
    with pytest.raises(MalformedAircraftError):
        World(WorldConfig(aircraft="broken", models_dir=str(tmp_path)))


CRUISE_80 = (Placement(alt_agl_m=80.0, airspeed_m_s=15.0, pitch_deg=3.4),)


@pytest.mark.parametrize("model", ["milspec", "tustin"])
def test_turbulence_is_felt_and_deterministic_per_seed(model: str) -> None:
    def airspeeds(seed: int, turb: Turbulence | None) -> np.ndarray:
        w = World(WorldConfig(placements=CRUISE_80, turbulence=turb, seed=seed))
        w.run_for(3.0)
        out = []
        for _ in range(250):  # 5 s at 50 Hz, loitering in HOLD
            w.run_for(0.02)
            out.append(w.state(0).airspeed_m_s)
        return np.array(out)

    turb = Turbulence(model=model, wind_at_6m_m_s=8.0, severity=4)
    a, b, c = airspeeds(1, turb), airspeeds(1, turb), airspeeds(2, turb)
    calm = airspeeds(1, None)
    print(f"{model}: airspeed std {np.std(a):.2f} m/s in turbulence, {np.std(calm):.3f} m/s calm")
    assert np.all(np.isfinite(a))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.std(a) > 0.3 and np.std(calm) < 0.1  # measured 0.70 (milspec), 0.66 (tustin), 0.048 calm


def test_two_turbulent_worlds_interleaved_are_independent() -> None:
    def cfg(seed: int) -> WorldConfig:
        return WorldConfig(placements=CRUISE_80, turbulence=Turbulence(wind_at_6m_m_s=5.0, severity=3),
                           seed=seed)

    ref = World(cfg(7))
    ref.run_until(3.0)
    w1, w2 = World(cfg(7)), World(cfg(9))  # each JSBSim instance has its own random generator
    for _ in range(round(3.0 / w1.dt)):
        w1.step()
        w2.step()
    assert w1.states() == ref.states() and w2.states() != ref.states()


@pytest.mark.parametrize(("kw", "msg"), [
    ({"wind_ned_m_s": 5.0}, "wind_ned_m_s must hold 3 values"),
    ({"wind_ned_m_s": "abc"}, "wind_ned_m_s must hold 3 values"),
    ({"models_dir": 5}, "models_dir must be a path"),
    ({"aircraft": None}, "aircraft must be a model folder name"),
])
def test_bad_world_config_types(kw: dict[str, object], msg: str) -> None:
    with pytest.raises(WorldConfigError, match=msg):
        WorldConfig(**kw)  # type: ignore[arg-type]


def test_bad_run_times_are_refused_and_the_world_runs_on() -> None:
    w = World(WorldConfig())
    for bad in ("5", math.nan, math.inf, None):
        with pytest.raises(WorldConfigError, match="must be a finite number"):
            w.run_until(bad)  # type: ignore[arg-type]
        with pytest.raises(WorldConfigError, match="must be a finite number"):
            w.run_for(bad)  # type: ignore[arg-type]
    w.run_for(0.1)
    assert w.steps == 25


def test_world_is_silent_and_writes_no_files(capfd: pytest.CaptureFixture[str], tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    w = World(WorldConfig(n_vehicles=2, wind_ned_m_s=(1.0, 2.0, 0.0),
                          turbulence=Turbulence(model="tustin", wind_at_6m_m_s=3.0, severity=2)))
    assert w.arm(0).accepted and w.takeoff(0, 5.0).accepted
    w.run_for(1.0)
    w.vehicle(1).aircraft.reset(InitialConditions())
    assert capfd.readouterr() == ("", "")
    assert list(tmp_path.iterdir()) == []


def _mixed_world() -> World:
    """Five vehicles doing different things in turbulence: two loitering, three taking off."""
    pls = (Placement(east_m=0.0, alt_agl_m=100.0, airspeed_m_s=15.0, pitch_deg=3.4),
           Placement(east_m=30.0, alt_agl_m=100.0, airspeed_m_s=15.0, pitch_deg=3.4, heading_deg=180.0),
           Placement(north_m=5.0), Placement(north_m=5.0, east_m=12.0), Placement(north_m=5.0, east_m=24.0))
    w = World(WorldConfig(placements=pls, turbulence=Turbulence("milspec", 7.7, 2), seed=3,
                          wind_ned_m_s=(2.0, -1.0, 0.0)))
    for i in (2, 3, 4):
        assert w.arm(i).accepted and w.takeoff(i, 20.0 + 5 * i).accepted
    return w


def test_run_until_vehicle_by_vehicle_is_the_round_robin_step_bit_for_bit() -> None:
    # run_until advances each vehicle over the whole span before the next; step() goes round the
    # team once per physics step: the vehicles never read each other, so every state must be equal
    # exactly, and the minimum distance (taken at each outer-loop boundary) too
    a, b = _mixed_world(), _mixed_world()
    for span in (0.004, 0.05, 0.013, 1.0, 0.3, 2.0):  # 1, 12.5 → 13, 3.25 → 4 … steps
        a.run_for(span)
        while b.steps < a.steps:
            b.step()
        assert a.time_s == b.time_s
        for va, vb in zip(a.vehicles, b.vehicles, strict=True):
            assert va.state() == vb.state()
            assert va.position_ned == vb.position_ned
        assert a.min_distance == b.min_distance
    assert math.isfinite(a.min_distance.distance_m) and a.min_distance.distance_m < 30.0
