"""Fault injection (issue 15): the [faults] table and ``--fault`` flags, every bad input refused naming
file or flag, key and reason; the shared fault model measured against what it was configured with
(Gilbert–Elliott loss rate and burst length, delay, reordering, outages); both links applying it; whole
runs with faults, seeded."""

from __future__ import annotations

import csv
import itertools
import json
import math
import socket
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import MINIMAL_FLIGHT, write_file

from autopilot.modes import Mode
from missions.cli import main
from missions.config.faults import (
    Dropout,
    FaultPlan,
    Gust,
    Outage,
    SensorNoise,
    TurbulenceLevel,
)
from missions.config.flight import FlightConfigError, load_flight, parse_flight, resolve_mission
from missions.link import InProcessLink, MavlinkLink
from missions.link.faults import (
    TELEMETRY_HZ,
    Channel,
    FaultKind,
    FaultySocket,
    GilbertElliott,
    LinkFaults,
    fault_rng,
)
from missions.logs import SUMMARY_KEYS, RunStatus
from missions.logs.csv import team_surface_error
from missions.runner import RunnerError, fly, make_link
from sim.errors import WorldConfigError
from sim.world import Placement, World, WorldConfig

MISSION = resolve_mission("sitl_8vtol")
PHYSICS_DT = 1 / 250  # the world's step: instants are rounded up to it


def flight(faults: str = "", extra: str = "") -> str:
    return MINIMAL_FLIGHT + extra + ("\n[faults]\n" + faults if faults else "")


# -- the [faults] table and the flags --------------------------------------------------------------


def test_every_key_of_the_file_and_its_round_trip(tmp_path: Path) -> None:
    text = flight('''loss = 0.2
loss_burst = 3
latency_ms = 200
jitter_ms = 50.5
duplicate = 0.01
outage = ["1@30-40", "all@100-102.5"]
dropout = "2@200"
gust = "120:0,5,-1:10"
turbulence = "moderate"
sensor_noise = [0.5, 0.1]
''')
    m = load_flight(write_file(tmp_path, text))
    f = m.faults
    assert f == FaultPlan(loss=0.2, loss_burst=3.0, latency_ms=200.0, jitter_ms=50.5, duplicate=0.01,
                          outages=(Outage(1, 30.0, 40.0), Outage(None, 100.0, 102.5)),
                          dropouts=(Dropout(2, 200.0),), gusts=(Gust(120.0, (0.0, 5.0, -1.0), 10.0),),
                          turbulence=TurbulenceLevel.MODERATE, sensor_noise=SensorNoise(0.5, 0.1))
    assert f.keys == ("loss", "loss_burst", "latency_ms", "jitter_ms", "duplicate", "outage", "dropout",
                      "gust", "turbulence", "sensor_noise")
    assert f.in_process_only == ("gust", "turbulence") and f.on_link
    # the resolved mission (summary.json's mission_config) reads back to the same faults
    again = parse_flight(tomllib.loads(_toml(m.to_dict())), "again.toml")
    assert again.faults == f
    assert FaultPlan().keys == () and not FaultPlan().any and load_flight(MISSION).faults == FaultPlan()


def _toml(tables: dict[str, object]) -> str:
    """A TOML text of ``tables`` (tables of scalars, lists and lists of tables), for the round trip."""
    def value(v: object) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    out = []
    for name, t in tables.items():
        if isinstance(t, list):
            for item in t:
                out.append(f"[[{name}]]")
                out += [f"{k} = {value(v)}" for k, v in item.items()]
        else:
            assert isinstance(t, dict)
            out.append(f"[{name}]")
            out += [f"{k} = {value(v)}" for k, v in t.items()]
    return "\n".join(out) + "\n"


def test_flags_override_the_file_key_by_key(tmp_path: Path) -> None:
    text = flight('loss = 0.1\nlatency_ms = 50\noutage = ["0@1-2", "1@3-4"]\n')
    m = load_flight(write_file(tmp_path, text))
    o = m.with_overrides(faults=["latency_ms=120", "outage=2@5-6", "outage=all@7-8", "sensor_noise=1,0.2"])
    assert o.faults.loss == 0.1  # the file's, untouched
    assert o.faults.latency_ms == 120.0
    assert o.faults.outages == (Outage(2, 5.0, 6.0), Outage(None, 7.0, 8.0))  # the flags' list replaces
    assert o.faults.sensor_noise == SensorNoise(1.0, 0.2)
    assert m.with_overrides(faults=[]).faults == m.faults
    dngvf = load_flight(MISSION).with_overrides(vehicles=3, faults=["turbulence=light", "dropout=2@10"])
    assert dngvf.faults.turbulence is TurbulenceLevel.LIGHT and dngvf.faults.dropouts == (Dropout(2, 10.0),)


# (file text, key named, what the reason says); each also given as the flag "--fault K=V" below
BAD_FILE = [
    ("loss = 1.0", "faults.loss", "within [0, 1)"),
    ("loss = -0.1", "faults.loss", "within [0, 1)"),
    ('loss = "0.2"', "faults.loss", "expected a probability, got string"),
    ("loss = true", "faults.loss", "expected a probability, got boolean"),
    ("loss = nan", "faults.loss", "must be finite"),
    ("loss_burst = 0.5", "faults.loss_burst", ">= 1 packet"),
    ("loss = 0.8\nloss_burst = 2", "faults.loss_burst", "at least loss / (1 − loss) = 4"),
    ("latency_ms = -1", "faults.latency_ms", "within [0, 10000]"),
    ("jitter_ms = 20000", "faults.jitter_ms", "within [0, 10000]"),
    ("duplicate = 1.5", "faults.duplicate", "within [0, 1]"),
    ('outage = "1@40-30"', "faults.outage", "must end after it begins"),
    ('outage = "x@1-2"', "faults.outage", "'x' is not a vehicle index >= 0 or 'all'"),
    ('outage = "1@5"', "faults.outage", "expected V@T0-T1"),
    ('outage = ["1@1-2", 7]', "faults.outage[1]", "expected a string"),
    ('outage = "3@1-2"', "faults.outage", "vehicle 3 is not in the team of 3"),
    ("outage = []", "faults.outage", "one or more strings"),
    ('dropout = "all@5"', "faults.dropout", "'all' is not a vehicle index >= 0"),
    ('dropout = "1@soon"', "faults.dropout", "T 'soon' is not a number"),
    ('dropout = ["1@5", "1@9"]', "faults.dropout", "vehicle 1 is dropped twice"),
    ('gust = "1:0,5:2"', "faults.gust", "3 numbers of at most 100 m/s"),
    ('gust = "1:0,500,0:2"', "faults.gust", "3 numbers of at most 100 m/s"),
    ('gust = "1:0,5,0:0"', "faults.gust", "must last S > 0"),
    ('gust = "1-0,5,0-3"', "faults.gust", "expected T:N,E,D:S"),
    ('turbulence = "heavy"', "faults.turbulence", "expected one of 'light', 'moderate', 'severe'"),
    ('sensor_noise = "0.5"', "faults.sensor_noise", "expected 2 values"),
    ('sensor_noise = "-1,0"', "faults.sensor_noise", "within [0, 1000]"),
    ("sensor_noise = [1, 2, 3]", "faults.sensor_noise", "expected 2 values"),
    ("lossy = 0.1", "faults.lossy", "unknown key (allowed here: "),
]


@pytest.mark.parametrize(("text", "key", "reason"), BAD_FILE)
def test_a_bad_file_key_is_refused_naming_file_key_and_reason(tmp_path: Path, text: str, key: str,
                                                             reason: str) -> None:
    p = write_file(tmp_path, flight(text + "\n"))
    with pytest.raises(FlightConfigError) as err:
        load_flight(p)
    assert err.value.key == key and err.value.path == str(p)
    assert reason in err.value.reason, err.value
    assert str(err.value).startswith(f"{p}: {key}: ")


BAD_FLAGS = [
    (["loss=1"], "--fault loss", "within [0, 1)"),
    (["loss=0.2x"], "--fault loss", "expected a probability, got '0.2x'"),
    (["loss=nan"], "--fault loss", "must be finite"),
    (["loss=0.8", "loss_burst=2"], "--fault loss_burst", "at least loss / (1 − loss) = 4"),
    (["latency_ms=-5"], "--fault latency_ms", "within [0, 10000]"),
    (["duplicate=2"], "--fault duplicate", "within [0, 1]"),
    (["outage=1@4-4"], "--fault outage", "must end after it begins"),
    (["outage=9@1-2"], "--fault outage", "vehicle 9 is not in the team of 8"),
    (["dropout=-1@3"], "--fault dropout", "'-1' is not a vehicle index"),
    (["gust=1:0,5,0"], "--fault gust", "expected T:N,E,D:S"),
    (["turbulence=none"], "--fault turbulence", "unknown value 'none'"),
    (["sensor_noise=a,b"], "--fault sensor_noise", "expected a standard deviation, got 'a'"),
    (["loss=0.1", "loss=0.2"], "--fault loss", "given twice ('0.1' and '0.2')"),
    (["lossy=0.1"], "--fault lossy", "unknown key (allowed: loss, loss_burst"),
    (["loss"], "--fault", "expected KEY=VALUE"),
    (["=0.1"], "--fault", "expected KEY=VALUE"),
]


@pytest.mark.parametrize(("flags", "key", "reason"), BAD_FLAGS)
def test_a_bad_flag_is_refused_naming_the_flag_key_and_reason(flags: list[str], key: str,
                                                               reason: str) -> None:
    m = load_flight(MISSION)
    with pytest.raises(FlightConfigError) as err:
        m.with_overrides(faults=flags)
    assert err.value.key == key and reason in err.value.reason, err.value


def test_faults_that_clash_with_the_rest_of_the_mission(tmp_path: Path) -> None:
    p = write_file(tmp_path, flight('turbulence = "light"\n', '\n[sim]\nturbulence = "milspec"\n'))
    with pytest.raises(FlightConfigError, match=r"faults\.turbulence: sets the turbulence by level "
                       r"\(light\), but sim\.turbulence = 'milspec' sets it too"):
        load_flight(p)
    m = load_flight(write_file(tmp_path, flight("", '\n[sim]\nturbulence = "tustin"\n'), "t.toml"))
    with pytest.raises(FlightConfigError, match="--fault turbulence: sets the turbulence by level"):
        m.with_overrides(faults=["turbulence=severe"])
    m = load_flight(write_file(tmp_path, flight('outage = "2@1-2"\n'), "o.toml"))
    with pytest.raises(FlightConfigError, match=r"--vehicles: faults\.outage names vehicle 2, not among the "
                       r"first 2"):
        m.with_overrides(vehicles=2)
    with pytest.raises(FlightConfigError, match="--fault dropout: vehicle 2 is not in the team of 2"):
        load_flight(MISSION).with_overrides(vehicles=2, faults=["dropout=2@5"])


def test_the_command_line_refuses_a_bad_fault_in_one_line_before_flying(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["run", "sitl_8vtol", "--out", str(out), "--quiet", "--fault", "loss=2"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"dngvf run: error: {MISSION}: --fault loss: a probability must be within [0, 1), got 2"]
    assert not out.exists()
    # the air is the endpoint's: a gust or turbulence over MAVLink is refused, naming where it came from
    assert main(["run", "sitl_8vtol", "--out", str(out), "--quiet", "--endpoint", "udp://127.0.0.1:14540",
                 "--fault", "gust=1:0,3,0:2"]) == 1
    assert capsys.readouterr().err.strip() == ("dngvf run: error: --fault gust applies to in-process "
                                               "flights only (the endpoint owns its air)")
    p = write_file(tmp_path, MINIMAL_FLIGHT + '\n[faults]\nturbulence = "light"\n')
    assert main(["run", str(p), "--out", str(out), "--quiet", "--endpoint", "udp://127.0.0.1:14540"]) == 1
    assert capsys.readouterr().err.strip().startswith(
        f"dngvf run: error: {p}: faults.turbulence: applies to in-process flights only")
    assert not out.exists()
    with pytest.raises(RunnerError, match="faults gust apply to in-process flights only"):
        make_link(load_flight(MISSION).with_overrides(faults=["gust=1:0,3,0:2"]), "udp://127.0.0.1:14540")


# -- the fault model ---------------------------------------------------------------------------------


def _runs(lost: np.ndarray) -> np.ndarray:
    """Lengths of the runs of True in ``lost``."""
    edges = np.diff(np.concatenate([[0], lost.astype(np.int8), [0]]))
    return np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)


@pytest.mark.parametrize(("loss", "burst"), [(0.2, 4.0), (0.05, 2.0), (0.4, 10.0)])
def test_gilbert_elliott_loses_at_the_rate_in_bursts_of_the_mean_length(loss: float, burst: float) -> None:
    """100 000 packets. The loss rate's spread is the two-state chain's: Var(mean) = π(1 − π)/N ·
    (1 + λ)/(1 − λ), λ = 1 − p − r; a burst is geometric with mean 1/r and variance (1 − r)/r², over
    N · π · r bursts; the share of one-packet bursts is r (binomial). Each within 4 σ."""
    n = 100_000
    ge = GilbertElliott(loss, burst, np.random.default_rng(20240515))
    lost = np.array([ge.lost() for _ in range(n)])
    r = 1.0 / burst
    p = loss * r / (1.0 - loss)
    lam = 1.0 - p - r
    sd_rate = math.sqrt(loss * (1 - loss) / n * (1 + lam) / (1 - lam))
    assert abs(lost.mean() - loss) < 4 * sd_rate, (lost.mean(), sd_rate)
    runs = _runs(lost)
    n_bursts = n * loss * r
    assert abs(len(runs) - n_bursts) < 0.1 * n_bursts
    sd_mean = math.sqrt((1 - r) / r**2 / len(runs))
    assert abs(runs.mean() - burst) < 4 * sd_mean, (runs.mean(), sd_mean)
    share1 = float(np.mean(runs == 1))
    assert abs(share1 - r) < 4 * math.sqrt(r * (1 - r) / len(runs))


def test_without_loss_burst_losses_are_independent() -> None:
    """Bernoulli(0.3): mean burst 1/(1 − 0.3) and no correlation between successive packets (the
    sample lag-1 correlation of N independent draws has a spread of 1/√N)."""
    plan = FaultPlan(loss=0.3)
    assert plan.mean_burst == pytest.approx(1 / 0.7)
    n = 100_000
    ge = GilbertElliott(plan.loss, plan.mean_burst, np.random.default_rng(7))
    lost = np.array([ge.lost() for _ in range(n)], dtype=float)
    assert abs(lost.mean() - 0.3) < 4 * math.sqrt(0.3 * 0.7 / n)
    rho = np.corrcoef(lost[:-1], lost[1:])[0, 1]
    assert abs(rho) < 4 / math.sqrt(n)
    runs = _runs(lost.astype(bool))
    assert abs(runs.mean() - 1 / 0.7) < 4 * math.sqrt(0.3 / 0.7**2 / len(runs))
    # a mean burst of 1 packet (possible up to loss 0.5): never two losses in a row
    ge1 = GilbertElliott(0.3, 1.0, np.random.default_rng(8))
    assert _runs(np.array([ge1.lost() for _ in range(20_000)])).max() == 1


def test_delays_are_latency_plus_uniform_jitter_and_duplicates_at_their_rate() -> None:
    """10 000 packets sent at t = 5: each copy arrives after 0.2 + U[0, 0.05) s (mean 0.225 s, spread
    0.05/√12 per packet); about 10 % duplicated (binomial), each copy with its own delay."""
    ch = Channel(FaultPlan(latency_ms=200, jitter_ms=50, duplicate=0.1), np.random.default_rng(3),
                 lambda t: False)
    n = 10_000
    arrivals = [ch.offer(5.0) for _ in range(n)]
    delays = np.array([a - 5.0 for arr in arrivals for a in arr])
    assert delays.min() >= 0.2 and delays.max() < 0.25
    assert abs(delays.mean() - 0.225) < 4 * 0.05 / math.sqrt(12 * len(delays))
    dup = sum(len(a) == 2 for a in arrivals)
    assert abs(dup - 0.1 * n) < 4 * math.sqrt(n * 0.1 * 0.9)
    s = ch.stats
    assert (s.sent, s.lost, s.cut, s.duplicated, s.delivered) == (n, 0, 0, dup, n + dup)


def test_an_outage_cuts_everything_in_its_window_and_nothing_outside() -> None:
    """Vehicle 1 down from 10 to 20 s of formation time (formation from link time 100): of packets sent
    every ms, with a 50-ms delay, exactly those sent in [9.95, 20) are cut (sent or arriving while
    down); vehicle 0 loses none; 'all' takes both."""
    f = LinkFaults(FaultPlan(latency_ms=50, outages=(Outage(1, 10.0, 20.0),)), 2, np.random.default_rng(1))
    t = 100.0 + np.arange(0, 30_000) / 1000.0  # 0..30 s of formation in 1-ms steps
    before = [f.downlink(1).offer(float(x)) for x in t[:10]]
    f.start_formation(100.0)
    assert all(len(a) == 1 for a in before)  # no outage before the formation phase: its time is unknown
    got1 = np.array([len(f.downlink(1).offer(float(x))) for x in t])
    got0 = np.array([len(f.uplink(0).offer(float(x))) for x in t])
    ft = t - 100.0
    cut = (ft >= 9.95 - 1e-9) & (ft < 20.0 - 1e-9)
    assert np.array_equal(got1 == 0, cut)
    assert got0.all()
    assert f.downlink(1).stats.cut == int(cut.sum())
    g = LinkFaults(FaultPlan(outages=(Outage(None, 1.0, 2.0),), dropouts=(Dropout(0, 5.0),)), 2,
                   np.random.default_rng(1))
    g.start_formation(0.0)
    assert [g.link_down(i, x) for i in (0, 1) for x in (0.99, 1.0, 1.99, 2.0, 4.99, 5.0, 500.0)] == [
        False, True, True, False, False, True, True, False, True, True, False, False, False, False]


def test_the_same_seed_draws_the_same_faults_and_each_channel_its_own() -> None:
    plan = FaultPlan(loss=0.3, loss_burst=3, jitter_ms=40, duplicate=0.2, sensor_noise=SensorNoise(1, 1))

    def draws(seed: int, order: str) -> list[object]:
        f = LinkFaults(plan, 2, fault_rng(seed))
        out: dict[str, list[object]] = {"u": [], "d": []}
        for k in range(500):
            for c in order:  # the channels used in another order: each its own stream
                out[c].append(f.uplink(1).offer(k * 0.05) if c == "u" else f.downlink(1).offer(k * 0.05))
        return [out["u"], out["d"], f.noise(0)]

    assert draws(4, "ud") == draws(4, "du")
    assert draws(4, "ud") != draws(5, "ud")


# -- the links -------------------------------------------------------------------------------------


def airborne(n: int = 1) -> World:
    """``n`` vehicles loitering at 80 m, 300 m apart."""
    return World(WorldConfig(placements=tuple(Placement(east_m=300.0 * i, alt_agl_m=80.0, airspeed_m_s=15.0)
                                              for i in range(n))))


def test_latency_is_the_age_of_what_the_client_hears_on_the_link_clock() -> None:
    """In-process, telemetry packets at 20 Hz delayed 200 ms: what the client holds is 0.2 s old at
    least (its stamp is the state's) and 0.2 + 1/20 + a physics step at most; a command is answered
    after the two one-way delays (up, and the ACK back)."""
    for latency in (0.0, 0.2):
        link = InProcessLink(airborne(), faults=LinkFaults(FaultPlan(latency_ms=1000 * latency,
                                                                     sensor_noise=SensorNoise(0, 0)),
                                                           1, np.random.default_rng(0)))
        ages = []
        for _ in range(500):
            link.advance(0.01)
            tel = link.telemetry(0)
            if tel is not None:
                ages.append(link.time_s - tel.time_s)
        assert len(ages) > 450
        assert min(ages) >= latency - 1e-9 and max(ages) <= latency + 1 / TELEMETRY_HZ + PHYSICS_DT + 1e-9
        assert min(ages) <= latency + PHYSICS_DT + 1e-9
        t0 = link.time_s
        ack = link.set_mode(0, Mode.HOLD)
        assert ack.accepted and 2 * latency - 1e-9 <= link.time_s - t0 <= 2 * latency + 2 * PHYSICS_DT + 1e-9


def test_jitter_reorders_what_the_client_hears() -> None:
    """Packets 50 ms apart, each delayed U[0, 200 ms): a later packet often arrives first, and the
    client (which keeps the last to arrive, as over MAVLink) then holds an older state than before."""
    link = InProcessLink(airborne(), faults=LinkFaults(FaultPlan(jitter_ms=200), 1, np.random.default_rng(2)))
    stamps: list[float] = []
    for _ in range(1000):
        link.advance(0.005)
        tel = link.telemetry(0)
        if tel is not None and (not stamps or tel.time_s != stamps[-1]):
            stamps.append(tel.time_s)
    back = sum(b < a for a, b in itertools.pairwise(stamps))
    assert back > 10 and len(stamps) > 50


def test_in_process_outage_dropout_and_gust_act_when_their_time_comes() -> None:
    plan = FaultPlan(outages=(Outage(1, 1.0, 2.0),), dropouts=(Dropout(0, 3.0),),
                     gusts=(Gust(0.5, (0.0, 4.0, 0.0), 2.0), Gust(1.5, (1.0, 0.0, 0.0), 3.0)))
    world = airborne(2)
    faults = LinkFaults(plan, 2, np.random.default_rng(0))
    link = InProcessLink(world, faults=faults)
    link.advance(1.0)
    faults.start_formation(link.time_s)  # as the runner's watch does
    t0 = link.time_s
    seen: dict[float, tuple[Any, ...]] = {}
    for _ in range(500):
        link.advance(0.01)
        ft = round(link.time_s - t0, 3)
        tels = link.telemetry_all()
        seen[ft] = (world.wind_ned_m_s, world.vehicle(0).armed, tels[0].time_s if tels[0] else None,
                    tels[1].time_s if tels[1] else None, link.time_s)

    def at(ft: float) -> tuple[Any, ...]:
        return seen[min(seen, key=lambda k: abs(k - ft))]

    assert at(0.4)[0] == (0.0, 0.0, 0.0) and at(1.0)[0] == (0.0, 4.0, 0.0)  # the first gust
    assert at(2.0)[0] == (1.0, 4.0, 0.0)  # both: gusts add up
    assert at(3.0)[0] == (1.0, 0.0, 0.0) and at(4.9)[0] == (0.0, 0.0, 0.0)  # each ends in turn
    assert at(2.9)[1] is True and at(3.1)[1] is False  # the dropout's motors stop
    # vehicle 1 heard up to the outage, not in it, again after; vehicle 0 not again after its dropout
    t_out = [v for k, v in seen.items() if 1.05 < k < 1.95]
    assert {v[3] for v in t_out} == {t_out[0][3]} and t_out[0][3] < t0 + 1.0  # frozen at its last
    assert at(2.5)[3] > t0 + 2.0
    assert at(4.9)[2] < t0 + 3.0
    assert link.is_stale(0) and not link.is_stale(1)
    assert link.arm(0).timed_out  # no answer from a vehicle that is gone


def test_world_set_wind_ned_is_checked() -> None:
    w = World(WorldConfig())
    w.set_wind_ned((1.0, -2.0, 0.5))
    assert w.wind_ned_m_s == (1.0, -2.0, 0.5)
    assert w.vehicle(0).aircraft.wind_ned() == pytest.approx((1.0, -2.0, 0.5))
    for bad in ((1.0, 2.0), (0.0, math.nan, 0.0), (0.0, 101.0, 0.0)):
        with pytest.raises(WorldConfigError, match=r"World\.set_wind_ned"):
            w.set_wind_ned(bad)  # type: ignore[arg-type]


def test_the_mavlink_shim_holds_datagrams_until_their_link_time() -> None:
    """Between a socket and the link, on a fake link clock: a datagram received at 1.0 comes out of
    ``recvfrom`` at 1.0 + 0.3, not before; one sent at 2.0 leaves at 2.3 (``flush``)."""
    now = [1.0]
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        rx.bind(("127.0.0.1", 0))
        tx.bind(("127.0.0.1", 0))
        tx.settimeout(2.0)
        shim = FaultySocket(rx, 0, LinkFaults(FaultPlan(latency_ms=300), 1, np.random.default_rng(0)),
                            lambda: now[0])
        shim.setblocking(False)
        tx.sendto(b"abc", rx.getsockname())
        _wait_readable(rx)
        with pytest.raises(BlockingIOError):
            shim.recvfrom(100)
        assert shim.due_s() == pytest.approx(1.3) and not shim.ready(1.29)
        now[0] = 1.3
        assert shim.ready(1.3) and shim.recvfrom(100) == (b"abc", tx.getsockname())
        now[0] = 2.0
        shim.sendto(b"xyz", tx.getsockname())
        shim.flush(2.29)
        tx.settimeout(0.05)
        with pytest.raises(TimeoutError):
            tx.recvfrom(100)
        shim.flush(2.3)
        tx.settimeout(2.0)
        assert tx.recvfrom(100)[0] == b"xyz"
    finally:
        rx.close()
        tx.close()


def _wait_readable(sock: socket.socket) -> None:
    import select

    assert select.select([sock], [], [], 2.0)[0]


def test_over_mavlink_the_shim_loses_what_it_was_told_to() -> None:
    """``dngvf sim`` with 2 vehicles at 4x, heard through the shim with loss 0.3 for 8 vehicle seconds:
    the link's counters show the loss (each direction's share within 4 σ of the binomial), and the
    vehicles are heard all the same."""
    from mavlink_helpers import dngvf_sim, free_port_block

    base, speed = free_port_block(4), 4.0
    faults = LinkFaults(FaultPlan(loss=0.3), 2, np.random.default_rng(11))
    with dngvf_sim(2, base, speed), MavlinkLink(2, base_port=base, time_scale=speed, faults=faults) as link:
        link.advance(8.0)
        assert all(link.heard(i) for i in range(2))
        link.configure((0, 1))  # SET_MESSAGE_INTERVAL up, retried where lost
        link.advance(2.0)
    for st in faults.stats():
        for direction in ("down", "up"):
            s = st[direction]
            assert s["sent"] > (300 if direction == "down" else 20)
            assert s["lost"] + s["delivered"] == s["sent"] and s["cut"] == 0
            share = s["lost"] / s["sent"]
            assert abs(share - 0.3) < 4 * math.sqrt(0.3 * 0.7 / s["sent"]), (direction, s)


# -- whole runs --------------------------------------------------------------------------------------


def _fly(tmp: Path, name: str, flags: list[str], vehicles: int = 2, duration: float = 8.0,
         seed: int = 0) -> tuple[Path, dict[str, Any]]:
    m = load_flight(MISSION).with_overrides(vehicles=vehicles, duration_s=duration, seed=seed, faults=flags)
    res = fly(m, tmp / name)
    return tmp / name, res.summary


def test_the_same_seed_gives_the_same_run_and_another_seed_another(tmp_path: Path) -> None:
    flags = ["loss=0.15", "loss_burst=2", "jitter_ms=80", "duplicate=0.05", "sensor_noise=0.3,0.1"]
    a, sa = _fly(tmp_path, "a", flags)
    b, sb = _fly(tmp_path, "b", flags)
    c, sc = _fly(tmp_path, "c", flags, seed=1)
    assert (a / "log.csv").read_bytes() == (b / "log.csv").read_bytes()
    assert sa["faults"] == sb["faults"] and sa["fault_packets"] == sb["fault_packets"]
    assert (a / "log.csv").read_bytes() != (c / "log.csv").read_bytes()
    assert sa["fault_packets"] != sc["fault_packets"]


def test_two_vehicles_through_20_percent_loss_and_200_ms_latency_complete(tmp_path: Path) -> None:
    out, s = _fly(tmp_path, "lossy", ["loss=0.2", "latency_ms=200"], duration=15.0)
    assert s["status"] == "complete" and s["dropped"] == [] and list(s) == list(SUMMARY_KEYS)
    assert s["metrics"]["window_s"] is not None
    assert [f["kind"] for f in s["faults"]] == ["link"]
    for per in s["fault_packets"]:
        down = per["down"]
        assert abs(down["lost"] / down["sent"] - 0.2) < 4 * math.sqrt(0.16 / down["sent"])
    # what the client heard was 0.2 s old at least: the log's rows are of the states sent then
    with (out / "log.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows and all(r["mode"] for r in rows)
    assert "fault: link, every vehicle: loss 0.2" in (out / "events.log").read_text()


def test_every_fault_at_once_completes_with_a_summary_that_says_what_happened(tmp_path: Path) -> None:
    flags = ["loss=0.1", "loss_burst=2", "latency_ms=100", "jitter_ms=50", "duplicate=0.05",
             "outage=1@2-3", "outage=all@4-4.5", "dropout=2@6", "gust=1:0,3,0:2", "turbulence=light",
             "sensor_noise=0.3,0.1"]
    out, s = _fly(tmp_path, "all", flags, vehicles=3, duration=10.0)
    assert s["status"] in ("complete", "partial") and s["formation_time_s"] == pytest.approx(10.0, abs=0.25)
    assert 2 in [d[0] for d in s["dropped"]]  # the dropout: lost for good
    faults = s["faults"]
    assert isinstance(faults, list)
    kinds = [f["kind"] for f in faults]
    assert kinds == ["link", "sensor_noise", "turbulence", "gust", "outage", "outage_end", "gust_end",
                     "outage", "outage_end", "dropout"]
    assert {k.value for k in FaultKind} == set(kinds)
    start = s["formation_start_s"]
    assert isinstance(start, float)
    for f in faults[3:]:  # each at its formation time, on the link clock
        assert f["time_s"] == pytest.approx(start + f["formation_time_s"], abs=1e-9)
    assert [(f["formation_time_s"], f["vehicle"]) for f in faults[3:]] == [
        (1.0, None), (2.0, 1), (3.0, 1), (3.0, None), (4.0, None), (4.5, None), (6.0, 2)]
    events = (out / "events.log").read_text()
    assert events.count("] fault: ") == len(faults)
    assert "fault: dropout, vehicle 2 (formation time 6.00 s): lost for good" in events
    assert "turbulence, every vehicle: light: MIL-F-8785C, W20 15 kt, severity index 2" in events
    cfg = s["mission_config"]
    assert isinstance(cfg, dict) and cfg["faults"]["outage"] == ["1@2-3", "all@4-4.5"]
    assert RunStatus(s["status"]) in (RunStatus.COMPLETE, RunStatus.PARTIAL)


def test_dngvf_run_with_a_fault_says_so(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["run", "sitl_8vtol", "--out", str(out), "--quiet", "--vehicles", "2", "--duration", "4",
                 "--fault", "outage=1@1-1.5", "--fault", "latency_ms=50"]) == 0
    text = capsys.readouterr().out
    assert "  faults: 3 injected (link, outage, outage_end; summary.json faults, events.log)" in text
    s = json.loads((out / "summary.json").read_text())
    assert s["mission_config"]["faults"] == {"latency_ms": 50.0, "outage": ["1@1-1.5"]}


@pytest.mark.slow
def test_a_mission_over_mavlink_through_the_shim_completes(tmp_path: Path) -> None:
    """``dngvf run --endpoint`` to ``dngvf sim`` (2 vehicles at 4x) through 10 % loss and 50 ms of
    latency (plus 20 ms of jitter) each way: the mission completes, the counts show the loss, and every
    vehicle flew the formation phase in OFFBOARD (as its heartbeats tell, which lag)."""
    from mavlink_helpers import dngvf_sim, free_port_block

    base, speed = free_port_block(4), 4.0
    out = tmp_path / "udp"
    with dngvf_sim(2, base, speed, params={"COM_OF_LOSS_T": speed * 1.0}):
        assert main(["run", "sitl_8vtol", "--out", str(out), "--vehicles", "2", "--duration", "15",
                     "--quiet", "--endpoint", f"udp://127.0.0.1:{base}", "--fault", "loss=0.1",
                     "--fault", "latency_ms=50", "--fault", "jitter_ms=20"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] and s["dropped"] == [] and [f["kind"] for f in s["faults"]] == ["link"]
    for per in s["fault_packets"]:
        for direction in ("up", "down"):
            c = per[direction]
            assert c["sent"] > 200 and abs(c["lost"] / c["sent"] - 0.1) < 4 * math.sqrt(0.09 / c["sent"])
    with (out / "log.csv").open(newline="") as fh:
        form = [r for r in csv.DictReader(fh) if r["t_formation_s"]]
    # the mode in a row is the last HEARTBEAT heard (1 Hz, here 10 % lost and delayed): OFFBOARD
    # shows within 3 s of the formation's start, and once shown it stays to the end
    for v in ("0", "1"):
        rows = [r for r in form if r["vehicle"] == v]
        first = next(k for k, r in enumerate(rows) if r["mode"] == "OFFBOARD")
        assert float(rows[first]["t_formation_s"]) <= 3.0
        assert all(r["mode"] == "OFFBOARD" for r in rows[first:])


@pytest.mark.parametrize(("latency_ms", "answered"), [(200.0, True), (500.0, True), (900.0, True),
                                                      (1800.0, False)])
def test_a_command_over_a_slow_link_is_answered_by_the_back_off(latency_ms: float, answered: bool) -> None:
    """The tries wait 0.5, 1 and 2 s and an ACK to any try answers the command (as a COMMAND_ACK names
    the command, not the try): a round trip under 3.5 s is answered — 500 ms each way (1 s) was not
    when every try waited 0.5 s and took only its own answer — and one of 3.6 s is not."""
    link = InProcessLink(World(WorldConfig(n_vehicles=1)),
                         faults=LinkFaults(FaultPlan(latency_ms=latency_ms), 1, np.random.default_rng(0)))
    t0 = link.time_s
    ack = link.arm(0)
    took = link.time_s - t0
    if answered:
        assert ack.accepted, ack
        assert took == pytest.approx(2 * latency_ms / 1000.0, abs=0.02)  # one round trip
    else:
        assert ack.timed_out and took == pytest.approx(0.5 + 1.0 + 2.0, abs=0.02)


def _team_es(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    t, es = team_surface_error(run_dir / "log.csv")
    return np.asarray(t), np.asarray(es)


@pytest.mark.slow
def test_the_8_vtol_mission_through_20_percent_loss_200_ms_and_a_dropout(tmp_path: Path) -> None:
    """Issue 15's two bounds, on 120 s of formation (bench/bench_faults.py flies the 300-s grid):
    through 20 % loss and 200 ms of latency every vehicle flies to the end and avg‖e_s‖, avg|e_c1|
    stay within 3× the fault-free run (measured 1.15× at 300 s); with vehicle 3 lost for good at
    40 s, the other seven's mean ‖e_s‖ 60-80 s after it is within 1.5× the fault-free team's over the
    same seconds (measured 0.99× at 300 s)."""
    runs = {}
    for name, faults in (("free", None), ("lossy", ["loss=0.2", "latency_ms=200"]),
                         ("dropout", ["dropout=3@40"])):
        m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(duration_s=120.0, faults=faults)
        runs[name] = (fly(m, tmp_path / name).summary, tmp_path / name)
    free, lossy, drop = (runs[k][0] for k in ("free", "lossy", "dropout"))
    assert free["status"] == lossy["status"] == "complete" and lossy["dropped"] == []
    for key in ("avg_es", "avg_ec1"):
        assert lossy["metrics"][key] <= 3.0 * free["metrics"][key], key
    assert [d[0] for d in drop["dropped"]] == [3]
    t_f, es_f = _team_es(runs["free"][1])
    t_d, es_d = _team_es(runs["dropout"][1])
    late_f = es_f[(t_f >= 100.0) & (t_f <= 120.0)].mean()
    late_d = es_d[(t_d >= 100.0) & (t_d <= 120.0)].mean()
    assert late_d <= 1.5 * late_f, (late_d, late_f)
