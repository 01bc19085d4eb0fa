"""TECS (38) on a point-mass energy plant at 50 Hz, trim 15 m/s (issue 4, "What must hold")."""

import math
from dataclasses import dataclass

import numpy as np
import pytest

from autopilot import AirframeParams, G, NonFiniteError, Tecs, TecsMode, TecsParams, TimeStepError

DT = 0.02  # 50 Hz
P = TecsParams()


@dataclass
class EnergyPlant:
    """Point mass: flight path follows (pitch − AoA) with a lag, thrust follows throttle with a lag.

    Our quadplane in cruise: 4.5 kg, L/D ≈ 7 at 15 m/s (drag 6.3 N), 17 N of pusher thrust: level
    at throttle 0.37, 3.6 m/s climb at full throttle, 2.1 m/s sink at idle; 2° angle of attack. The
    controller's FW_THR_TRIM (0.4) and FW_T_CLMB_MAX (3.5) are deliberately a little off.
    """

    v: float = 15.0
    h: float = 100.0
    mass: float = 4.5
    thrust_max: float = 17.0
    drag_k: float = 6.3 / 225.0  # [N/(m/s)²]
    aoa: float = math.radians(2.0)
    tau_gamma: float = 0.5
    tau_thrust: float = 0.15

    def __post_init__(self) -> None:
        self.thrust = self.drag_k * self.v**2
        self.gamma = 0.0
        self.hdot = 0.0

    def step(self, dt: float, pitch_sp: float, throttle: float) -> None:
        self.gamma += (pitch_sp - self.aoa - self.gamma) / self.tau_gamma * dt
        self.thrust += (throttle * self.thrust_max - self.thrust) / self.tau_thrust * dt
        self.v += ((self.thrust - self.drag_k * self.v**2) / self.mass - G * math.sin(self.gamma)) * dt
        self.hdot = self.v * math.sin(self.gamma)
        self.h += self.hdot * dt


def fly(tecs, plant, seconds, airspeed_sp, altitude_sp, **kw):
    """Return rows (t, h, v, hdot, pitch_sp, throttle_sp, mode) for ``seconds`` of flight."""
    rows = []
    for i in range(round(seconds / DT)):
        out = tecs.step(DT, altitude=plant.h, height_rate=plant.hdot, airspeed=plant.v,
                        airspeed_sp=airspeed_sp, altitude_sp=altitude_sp, **kw)
        plant.step(DT, out.pitch_sp, out.throttle_sp)
        rows.append((i * DT, plant.h, plant.v, plant.hdot, out.pitch_sp, out.throttle_sp, out.mode.value))
    return np.array(rows)


def trimmed(**plant_kw):
    tecs, plant = Tecs(), EnergyPlant(**plant_kw)
    fly(tecs, plant, 40.0, 15.0, 100.0)  # let the integrators find the trim
    return tecs, plant


def assert_outputs_in_limits(rows):
    assert np.all(rows[:, 4] >= math.radians(P.fw_p_lim_min) - 1e-12)
    assert np.all(rows[:, 4] <= math.radians(P.fw_p_lim_max) + 1e-12)
    assert np.all(rows[:, 5] >= P.fw_thr_min) and np.all(rows[:, 5] <= P.fw_thr_max)
    assert np.all(np.isfinite(rows))


def settling_time(t, x, target, tol):
    outside = np.nonzero(np.abs(x - target) > tol)[0]
    return 0.0 if outside.size == 0 else float(t[outside[-1]] + DT)


def test_steady_cruise_stays_put():
    tecs, plant = trimmed()
    rows = fly(tecs, plant, 60.0, 15.0, 100.0)
    assert np.max(np.abs(rows[:, 1] - 100.0)) < 0.05
    assert np.max(np.abs(rows[:, 2] - 15.0)) < 0.1
    assert np.ptp(rows[:, 5]) < 0.01  # throttle does not hunt
    assert_outputs_in_limits(rows)


@pytest.mark.parametrize("dh", [50.0, -50.0])
def test_altitude_step_settles_inside_climb_sink_limits(dh):
    tecs, plant = trimmed()
    rows = fly(tecs, plant, 70.0, 15.0, 100.0 + dh)
    t, h, v, hdot = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]
    ts = settling_time(t, h, 100.0 + dh, 0.5)
    assert ts < 45.0  # measured: 30.7 s up, 37.8 s down (3 m/s climb, 2 m/s sink targets)
    assert np.max(np.abs(h[t > ts] - (100.0 + dh))) < 0.5
    assert np.max(hdot) <= P.fw_t_clmb_max + 0.05
    assert np.min(hdot) >= -P.fw_t_sink_max - 0.05
    assert np.max(np.abs(v - 15.0)) < 1.0  # measured: 0.75 m/s up, 0.34 m/s down
    assert_outputs_in_limits(rows)


@pytest.mark.parametrize("dv", [2.0, -2.0])
def test_airspeed_step_held_at_constant_altitude(dv):
    tecs, plant = trimmed()
    rows = fly(tecs, plant, 40.0, 15.0 + dv, 100.0)
    t, h, v = rows[:, 0], rows[:, 1], rows[:, 2]
    assert np.max(np.abs(v[t > 30.0] - (15.0 + dv))) < 0.2  # steady state (measured < 0.05)
    assert np.max(np.abs(h - 100.0)) < 1.0  # measured 0.7 m
    assert abs(h[-1] - 100.0) < 0.1
    assert_outputs_in_limits(rows)


def test_height_rate_setpoint_from_the_field():
    tecs, plant = trimmed()
    rows = fly(tecs, plant, 30.0, 15.0, None, height_rate_sp=1.5)
    assert np.mean(rows[-500:, 3]) == pytest.approx(1.5, abs=0.05)
    assert np.max(np.abs(rows[-500:, 2] - 15.0)) < 0.3
    # a demand beyond the limits is clipped to FW_T_CLMB_MAX / FW_T_SINK_MAX
    out = tecs.step(DT, altitude=plant.h, height_rate=plant.hdot, airspeed=plant.v, airspeed_sp=15.0,
                    height_rate_sp=50.0)
    assert out.height_rate_sp <= P.fw_t_clmb_max


def test_turn_compensation_adds_throttle():
    a, b = Tecs(), Tecs()
    kw = dict(altitude=100.0, height_rate=0.0, airspeed=15.0, airspeed_sp=15.0, altitude_sp=100.0)
    level = a.step(DT, **kw).throttle_sp
    banked = b.step(DT, roll=math.radians(40.0), **kw).throttle_sp
    assert banked > level + 0.05


def test_underspeed_protection_trades_altitude_for_airspeed():
    # thrust collapses to 2 N (below the drag at any speed above 8.5 m/s): throttle saturates
    tecs, plant = trimmed()
    plant.thrust_max = 2.0
    rows = fly(tecs, plant, 40.0, 15.0, 100.0)
    v, h = rows[:, 2], rows[:, 1]
    assert np.all(rows[-1000:, 5] == P.fw_thr_max)
    assert np.all(rows[-1000:, 6] == TecsMode.UNDERSPEED.value)
    assert np.min(v) > P.airspeed.fw_airspd_stall + 0.5  # measured min 11.8 m/s
    assert h[-1] < 100.0 - 15.0  # altitude given up instead
    assert_outputs_in_limits(rows)


def test_underspeed_overrides_height_only_weighting():
    tecs, plant = trimmed()
    plant.thrust_max = 2.0
    v_prot = fly(tecs, plant, 40.0, 15.0, 100.0)[:, 2].min()
    # with FW_T_SPDWEIGHT = 0 the pitch loop holds height only; underspeed overrides that weighting,
    # so the speed floor holds as well
    tecs0, plant0 = Tecs(TecsParams(fw_t_spdweight=0.0)), EnergyPlant()
    fly(tecs0, plant0, 40.0, 15.0, 100.0)
    plant0.thrust_max = 2.0
    v0 = fly(tecs0, plant0, 40.0, 15.0, 100.0)[:, 2].min()
    assert v_prot > P.airspeed.fw_airspd_stall and v0 > P.airspeed.fw_airspd_stall


def test_dt_guards():
    tecs = Tecs()
    kw = dict(altitude=100.0, height_rate=0.0, airspeed=15.0, airspeed_sp=17.0, altitude_sp=120.0)
    first = tecs.step(DT, **kw)
    assert tecs.step(1e-5, **kw) is first  # too short: previous output, no update
    for bad in (0.0, -0.02, math.nan, math.inf):
        with pytest.raises(TimeStepError, match=r"dt must be finite and > 0"):
            tecs.step(bad, **kw)
    for _ in range(200):
        tecs.step(DT, **kw)
    assert tecs.integrators != (0.0, 0.0)
    out = tecs.step(5.0, **kw)  # too long: re-initialised, integrators cleared
    assert tecs.integrators == (0.0, 0.0)
    assert all(math.isfinite(x) for x in out[:2])


@pytest.mark.parametrize("name", ["altitude", "height_rate", "airspeed", "airspeed_sp", "altitude_sp",
                                  "height_rate_sp", "roll"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_raise(name, bad):
    kw = dict(altitude=100.0, height_rate=0.0, airspeed=15.0, airspeed_sp=15.0, altitude_sp=100.0,
              height_rate_sp=0.0, roll=0.0)
    kw[name] = bad
    with pytest.raises(NonFiniteError, match=f"^{name} must be finite"):
        Tecs().step(DT, **kw)


def test_extreme_but_finite_inputs_give_limited_outputs():
    tecs = Tecs()
    for v, h_sp in ((0.0, 1e6), (200.0, -1e6), (15.0, 100.0), (1e-9, 0.0)):
        out = tecs.step(DT, altitude=100.0, height_rate=30.0, airspeed=v, airspeed_sp=1e4, altitude_sp=h_sp,
                        roll=3.0)
        assert math.radians(P.fw_p_lim_min) <= out.pitch_sp <= math.radians(P.fw_p_lim_max)
        assert P.fw_thr_min <= out.throttle_sp <= P.fw_thr_max


@pytest.mark.parametrize(("tas", "ratio"), [(6.0, 1.0), (7.5, 0.0)])
def test_stall_equal_to_min_makes_underspeed_a_step(tas: float, ratio: float) -> None:
    # PX4's SIH standard VTOL: FW_AIRSPD_STALL = FW_AIRSPD_MIN = 7 m/s (no ramp between them)
    from autopilot import FwAirspeedParams, TecsParams

    p = TecsParams(airspeed=FwAirspeedParams(fw_airspd_stall=7.0, fw_airspd_min=7.0, fw_airspd_trim=10.0,
                                             fw_airspd_max=12.0), fw_thr_trim=0.6)
    out = Tecs(p).step(0.2, altitude=80.0, height_rate=0.0, airspeed=tas, airspeed_sp=10.0, altitude_sp=80.0)
    assert out.underspeed_ratio == ratio
    assert out.airspeed_sp == (7.0 if ratio == 1.0 else 10.0)


def test_a_tick_measured_on_a_clock_is_not_an_extra_filter_sub_step() -> None:
    # a 0.2-s guidance tick measured as a clock difference is 0.20000000000000018 s: the airspeed
    # filter must take the same 4 sub-steps (a 5th changed the setpoints by 0.005° of pitch, and the
    # 8-VTOL GVF flight's averages by 5 %)
    def run(dt: float) -> list[float]:
        t = Tecs(AirframeParams().tecs)
        out = []
        for k in range(20):
            o = t.step(dt, altitude=80.0 + 0.1 * k, height_rate=0.3, airspeed=14.0 + 0.05 * k,
                       airspeed_sp=15.0, altitude_sp=80.0)
            out += [o.pitch_sp, o.throttle_sp, o.airspeed_filtered]
        return out

    assert run(1.6000000000000014 - 1.4000000000000012) == pytest.approx(run(0.2), rel=1e-12, abs=1e-12)
