"""Parameter sets: defaults valid, inverted limits and bad values raise clear errors; error classes."""

import math

import pytest

import autopilot as ap
from autopilot import (
    AutopilotError,
    AutopilotTypeError,
    FwAirspeedParams,
    ParameterError,
    TecsParams,
)


@pytest.mark.parametrize("cls", [ap.FwAirspeedParams, ap.LateralParams, ap.TecsParams, ap.FwAttitudeParams,
                                 ap.McPositionParams, ap.McAttitudeParams, ap.VtolParams])
def test_defaults_construct_and_are_frozen(cls):
    p = cls()
    name = next(iter(vars(p)))
    with pytest.raises(AttributeError):
        setattr(p, name, 1.0)


@pytest.mark.parametrize(("kw", "message"), [
    (dict(fw_thr_min=0.8, fw_thr_max=0.5, fw_thr_trim=0.6), r"fw_thr_min .* must be <= fw_thr_trim"),
    (dict(fw_thr_trim=0.9, fw_thr_max=0.8), r"fw_thr_trim .* must be <= fw_thr_max"),
    (dict(fw_p_lim_min=20.0, fw_p_lim_max=10.0), r"fw_p_lim_min .* must be < fw_p_lim_max .* inverted"),
    (dict(fw_t_clmb_r_sp=5.0), r"fw_t_clmb_r_sp .* must be <= fw_t_clmb_max"),
    (dict(fw_t_sink_min=5.0), r"fw_t_sink_min .* must be <= fw_t_sink_max"),
    (dict(fw_t_alt_tc=0.0), r"TecsParams.fw_t_alt_tc must be > 0"),
    (dict(fw_t_thr_damp=-1.0), r"TecsParams.fw_t_thr_damp must be >= 0"),
    (dict(fw_t_spdweight=2.5), r"TecsParams.fw_t_spdweight must be <= 2"),
    (dict(fw_t_i_gain_thr=math.nan), r"TecsParams.fw_t_i_gain_thr must be finite"),
    (dict(fw_thr_max=1.5), r"TecsParams.fw_thr_max must be <= 1"),
])
def test_tecs_params_rejected(kw, message):
    with pytest.raises(ParameterError, match=message):
        TecsParams(**kw)


def test_airspeed_envelope_rejected():
    with pytest.raises(ParameterError, match=r"fw_airspd_stall .* must be <= fw_airspd_min"):
        FwAirspeedParams(fw_airspd_stall=13.0)
    # PX4 allows them equal (its check: STALL <= MIN; the SIH standard VTOL ships both at 7 m/s)
    assert FwAirspeedParams(fw_airspd_stall=7.0, fw_airspd_min=7.0, fw_airspd_trim=10.0,
                            fw_airspd_max=12.0).fw_airspd_min == 7.0
    with pytest.raises(ParameterError, match=r"fw_airspd_trim .* must be <= fw_airspd_max"):
        FwAirspeedParams(fw_airspd_max=14.0)
    with pytest.raises(ParameterError, match=r"FwAirspeedParams.fw_airspd_min must be finite"):
        FwAirspeedParams(fw_airspd_min=math.inf)
    with pytest.raises(AutopilotTypeError, match=r"TecsParams.airspeed must be FwAirspeedParams"):
        TecsParams(airspeed=15.0)  # type: ignore[arg-type]
    with pytest.raises(AutopilotTypeError, match=r"TecsParams.fw_t_alt_tc must be a number"):
        TecsParams(fw_t_alt_tc="5")  # type: ignore[arg-type]


def test_errors_subclass_builtins():
    assert issubclass(ap.ParameterError, ValueError) and issubclass(ap.NonFiniteError, ValueError)
    assert issubclass(ap.TimeStepError, ValueError) and issubclass(ap.ShapeError, ValueError)
    assert issubclass(ap.AutopilotTypeError, TypeError)
    for cls in (ap.ParameterError, ap.NonFiniteError, ap.TimeStepError, ap.ShapeError, ap.AutopilotTypeError):
        assert issubclass(cls, AutopilotError)
    with pytest.raises(AutopilotTypeError, match=r"dt must be a number"):
        ap.Tecs().step("0.02", altitude=0, height_rate=0, airspeed=15, airspeed_sp=15)  # type: ignore[arg-type]


def test_autopilot_imports_no_other_layer():
    import subprocess
    import sys

    code = ("import sys, autopilot; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('guidance', 'sim', 'missions')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_bool_is_not_a_parameter_value():
    with pytest.raises(AutopilotTypeError, match=r"TecsParams.fw_t_alt_tc must be a number, got bool"):
        TecsParams(fw_t_alt_tc=True)  # type: ignore[arg-type]


@pytest.mark.parametrize("dt", [1e3, 1e300])
def test_every_stepper_gives_finite_limited_output_for_an_absurd_dt(dt):
    # documented guards: TECS re-initialises above DT_MAX, the attitude/position loops clear their
    # integrators, the roll slew and the transition timer simply see the long time pass
    t = ap.Tecs().step(dt, altitude=100.0, height_rate=0.0, airspeed=15.0, airspeed_sp=18.0,
                       altitude_sp=150.0)
    p = TecsParams()
    assert math.radians(p.fw_p_lim_min) <= t.pitch_sp <= math.radians(p.fw_p_lim_max)
    assert p.fw_thr_min <= t.throttle_sp <= p.fw_thr_max
    roll = ap.CoordinatedTurn().step(dt, 15.0, 1.0, 0.0)
    assert abs(roll) <= math.radians(ap.LateralParams().fw_r_lim)
    f = ap.FwAttitudeControl().step(dt, roll_sp=0.5, pitch_sp=0.1, roll=0.0, pitch=0.0, rates=(0.1, 0.0, 0.0),
                                    airspeed=15.0)
    assert all(math.isfinite(x) and abs(x) <= 1.0 for x in f[:3])
    m = ap.McPositionControl().step(dt, position=(0.0, 0.0, 0.0), velocity=(1.0, 0.0, 0.0),
                                    position_sp=(5.0, 0.0, -10.0), yaw_sp=0.0)
    assert all(math.isfinite(x) for x in (m.roll, m.pitch, m.thrust)) and 0.0 <= m.thrust <= 1.0
    a = ap.McAttitudeControl().step(dt, roll_sp=0.2, pitch_sp=0.0, yaw_sp=0.0, thrust=0.5, roll=0.0,
                                    pitch=0.0, yaw=0.0, rates=(0.0, 0.0, 0.0))
    assert all(0.0 <= x <= 1.0 for x in a.motors)
    v = ap.VtolTransition().step(dt, 5.0, True)  # the whole VT_TRANS_TIMEOUT passes in one step
    assert v.state is ap.VtolState.MC and v.event is ap.VtolEvent.TIMED_OUT


def test_airframe_params_are_our_quadplanes_trims():
    """One airframe set for the client's TECS and the simulated firmware (whose defaults it is)."""
    a = ap.AirframeParams()
    assert a.tecs.fw_thr_trim == 0.62 and a.tecs.fw_t_clmb_max == 4.0
    assert a.tecs.airspeed == ap.FwAirspeedParams(fw_airspd_stall=10.5, fw_airspd_min=12.5,
                                                  fw_airspd_trim=15.0, fw_airspd_max=22.0)
    assert a.fw_attitude.fw_psp_off == 3.4 and a.fw_attitude.airspeed == a.tecs.airspeed
    assert a.mc_position.mpc_thr_hover == 0.68
    with pytest.raises(AutopilotTypeError, match=r"AirframeParams.tecs must be TecsParams"):
        ap.AirframeParams(tecs=ap.LateralParams())  # type: ignore[arg-type]


def test_px4_names_map_to_every_nested_field_and_back() -> None:
    import dataclasses

    from autopilot import AirframeParams, px4_values, with_px4_values

    tecs = AirframeParams().tecs
    # against the fields themselves (an independent walk of the dataclasses)
    expect = {f.name.upper(): float(getattr(tecs, f.name)) for f in dataclasses.fields(tecs)
              if f.name != "airspeed"}
    speeds = tecs.airspeed
    expect |= {f.name.upper(): float(getattr(speeds, f.name)) for f in dataclasses.fields(speeds)}
    assert px4_values(tecs, [*expect, "FW_NOPE"]) == expect
    new = with_px4_values(tecs, {"FW_AIRSPD_TRIM": 16.0, "FW_THR_TRIM": 0.5, "FW_NOPE": 1.0})
    assert new.airspeed.fw_airspd_trim == 16.0 and new.fw_thr_trim == 0.5
    assert dataclasses.replace(new, airspeed=tecs.airspeed, fw_thr_trim=tecs.fw_thr_trim) == tecs
    assert with_px4_values(tecs, {}) is tecs
    with pytest.raises(ParameterError, match="fw_airspd_min"):
        with_px4_values(tecs, {"FW_AIRSPD_MIN": 30.0})
