"""VTOL transition state machine: every transition, timeout and abort path, scripted airspeed."""

import math

import pytest

from autopilot import (
    AutopilotTypeError,
    NonFiniteError,
    ParameterError,
    VtolEvent,
    VtolParams,
    VtolTransition,
)
from autopilot.modes import VtolState

DT = 0.02
P = VtolParams()


def run(vt, seconds, airspeed, fw):
    """Step for ``seconds`` with airspeed(t) (or None); return all outputs."""
    outs = []
    for i in range(round(seconds / DT)):
        v = airspeed(i * DT) if callable(airspeed) else airspeed
        outs.append(vt.step(DT, v, fw))
    return outs


def events(outs):
    return [o.event for o in outs if o.event is not VtolEvent.NONE]


def test_state_values_mirror_mav_vtol_state():
    assert [s.value for s in VtolState] == [0, 1, 2, 3, 4]
    assert VtolState.MC.value == 3 and VtolState.FW.value == 4


def test_front_transition_blends_and_completes():
    vt = VtolTransition()
    outs = run(vt, 20.0, lambda t: 1.5 * t, True)  # 1.5 m/s² acceleration
    assert events(outs) == [VtolEvent.FRONT_TRANSITION_STARTED, VtolEvent.FW_REACHED]
    done = next(i for i, o in enumerate(outs) if o.event is VtolEvent.FW_REACHED)
    assert done * DT == pytest.approx(P.vt_arsp_trans / 1.5, abs=2 * DT)
    for i, o in enumerate(outs[:done]):
        v = 1.5 * i * DT
        assert o.state is VtolState.TRANSITION_TO_FW
        if v <= P.vt_arsp_blend:
            assert o.mc_weight == 1.0  # lift rotors fully on below VT_ARSP_BLEND
        assert 0.0 <= o.mc_weight <= 1.0
        assert o.pusher_throttle <= P.vt_f_trans_thr
    mid = (P.vt_arsp_blend + P.vt_arsp_trans) / 2
    i_mid = round(mid / 1.5 / DT)
    assert outs[i_mid].mc_weight == pytest.approx(0.5, abs=0.05)
    # pusher ramps at VT_PSHER_SLEW
    assert outs[10].pusher_throttle == pytest.approx(min(1.0, 11 * DT * P.vt_psher_slew))
    assert outs[-1].state is VtolState.FW and outs[-1].mc_weight == 0.0 and outs[-1].pusher_throttle is None
    assert vt.state is VtolState.FW


def test_front_transition_waits_for_minimum_time():
    outs = run(VtolTransition(), 5.0, 20.0, True)  # already fast
    done = next(i for i, o in enumerate(outs) if o.event is VtolEvent.FW_REACHED)
    assert done * DT == pytest.approx(P.vt_trans_min_tm, abs=2 * DT)


def test_front_transition_times_out_to_mc():
    vt = VtolTransition()
    outs = run(vt, 20.0, 8.0, True)  # never reaches VT_ARSP_TRANS
    assert events(outs)[:2] == [VtolEvent.FRONT_TRANSITION_STARTED, VtolEvent.TIMED_OUT]
    k = next(i for i, o in enumerate(outs) if o.event is VtolEvent.TIMED_OUT)
    assert k * DT == pytest.approx(P.vt_trans_timeout, abs=2 * DT)
    assert outs[k].state is VtolState.MC and outs[k].mc_weight == 1.0 and outs[k].pusher_throttle == 0.0
    # the request is still on: a new transition starts on the next step (a retry)
    assert outs[k + 1].event is VtolEvent.FRONT_TRANSITION_STARTED


def test_front_transition_aborted_by_mc_request():
    vt = VtolTransition()
    run(vt, 2.0, 5.0, True)
    out = vt.step(DT, 6.0, False)
    assert out.event is VtolEvent.ABORTED and out.state is VtolState.MC
    assert out.mc_weight == 1.0 and out.pusher_throttle == 0.0


def test_front_transition_open_loop_without_airspeed():
    outs = run(VtolTransition(), 10.0, None, True)
    done = next(i for i, o in enumerate(outs) if o.event is VtolEvent.FW_REACHED)
    assert done * DT == pytest.approx(P.vt_f_tr_ol_tm, abs=2 * DT)
    half = int(P.vt_f_tr_ol_tm / 2 / DT) - 5
    assert outs[half].mc_weight == 1.0 and outs[done - 1].mc_weight < 0.02


def test_back_transition_by_time_and_by_airspeed():
    vt = VtolTransition(state=VtolState.FW)
    outs = run(vt, 6.0, 15.0, False)  # airspeed stays high: ends on VT_B_TRANS_DUR
    assert events(outs) == [VtolEvent.BACK_TRANSITION_STARTED, VtolEvent.MC_REACHED]
    k = next(i for i, o in enumerate(outs) if o.event is VtolEvent.MC_REACHED)
    assert k * DT == pytest.approx(P.vt_b_trans_dur, abs=2 * DT)
    ramp = [o.mc_weight for o in outs[:k]]
    assert ramp == sorted(ramp) and ramp[int(1.5 / DT)] == pytest.approx(1.5 / P.vt_b_trans_ramp, abs=0.02)
    assert all(o.pusher_throttle == P.vt_b_trans_thr for o in outs[:k])
    vt = VtolTransition(state=VtolState.FW)
    outs = run(vt, 3.0, lambda t: 15.0 - 6.0 * t, False)  # decelerates below b_trans_done_arsp
    k = next(i for i, o in enumerate(outs) if o.event is VtolEvent.MC_REACHED)
    assert 15.0 - 6.0 * k * DT < P.b_trans_done_arsp
    assert k * DT < P.vt_b_trans_dur


def test_fw_request_during_back_transition_is_refused():
    vt = VtolTransition(state=VtolState.FW)
    vt.step(DT, 15.0, False)
    out = vt.step(DT, 14.0, True)
    assert out.event is VtolEvent.REFUSED and out.state is VtolState.TRANSITION_TO_MC
    outs = run(vt, 5.0, 14.0, True)
    assert VtolEvent.MC_REACHED in events(outs)
    assert events(outs)[-1] is VtolEvent.FRONT_TRANSITION_STARTED  # the repeated request, once in MC


def test_steady_states_hold():
    assert events(run(VtolTransition(), 2.0, 0.0, False)) == []
    assert events(run(VtolTransition(state=VtolState.FW), 2.0, 15.0, True)) == []


def test_vtol_bad_input():
    vt = VtolTransition()
    with pytest.raises(NonFiniteError, match=r"^airspeed must be finite"):
        vt.step(DT, math.nan, True)
    with pytest.raises(AutopilotTypeError, match=r"fw_requested must be a bool"):
        vt.step(DT, 5.0, 1)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=r"vt_arsp_blend .* must be < vt_arsp_trans"):
        VtolParams(vt_arsp_blend=13.0, vt_arsp_trans=12.0)
    with pytest.raises(ParameterError, match=r"vt_trans_min_tm .* must be < vt_trans_timeout"):
        VtolParams(vt_trans_min_tm=20.0)
    with pytest.raises(ParameterError, match=r"state must be VtolState.MC or VtolState.FW"):
        VtolTransition(state=VtolState.TRANSITION_TO_FW)
    with pytest.raises(ParameterError, match=r"VtolParams.vt_f_trans_thr must be <= 1"):
        VtolParams(vt_f_trans_thr=1.5)
