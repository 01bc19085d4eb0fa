"""Standard-VTOL (quadplane) transition state machine, as PX4's vtol_att_control for a standard VTOL.

States mirror MAVLink ``MAV_VTOL_STATE``. Front transition (MC → FW): the pusher ramps to
VT_F_TRANS_THR at VT_PSHER_SLEW; the lift rotors stay fully on below VT_ARSP_BLEND and blend out
linearly up to VT_ARSP_TRANS (fixed-wing surfaces blend in alike); FW is reached once airspeed ≥
VT_ARSP_TRANS and at least VT_TRANS_MIN_TM has passed. Without an airspeed (``airspeed=None``) it is
open loop: the blend follows time and FW is reached after VT_F_TR_OL_TM. If FW is not reached within
VT_TRANS_TIMEOUT the transition is aborted to MC (PX4's quad-chute). An MC request during a front
transition aborts it to MC at once. Back transition (FW → MC): pusher to VT_B_TRANS_THR, lift rotors
ramp in over VT_B_TRANS_RAMP; MC is reached after VT_B_TRANS_DUR or once airspeed falls below
``b_trans_done_arsp``. A back transition is not interrupted: an FW request during it is refused
(``Event.REFUSED``) and may be repeated once in MC.
"""

from __future__ import annotations

from enum import Enum
from typing import NamedTuple

from .errors import AutopilotTypeError, ParameterError
from .modes import VtolState
from .params import VtolParams
from .validation import check_dt, checked_params, finite


class VtolEvent(Enum):
    """What one step did."""

    NONE = 0
    FRONT_TRANSITION_STARTED = 1
    FW_REACHED = 2
    BACK_TRANSITION_STARTED = 3
    MC_REACHED = 4
    TIMED_OUT = 5  # front transition exceeded VT_TRANS_TIMEOUT, back in MC
    ABORTED = 6  # MC requested during a front transition, back in MC
    REFUSED = 7  # FW requested during a back transition


class VtolOutput(NamedTuple):
    state: VtolState
    event: VtolEvent
    mc_weight: float  # [0-1] share of the multicopter controller / lift rotors
    pusher_throttle: float | None  # [0-1] during transitions; None = the FW controller's throttle
    elapsed: float  # [s] time in the current transition (0 outside transitions)


class VtolTransition:
    """Stepper: ``step(dt, airspeed, fw_requested)``; starts in MC (on the ground)."""

    def __init__(self, params: VtolParams | None = None, state: VtolState = VtolState.MC) -> None:
        self.params = checked_params(params, VtolParams)
        if state not in (VtolState.MC, VtolState.FW):
            raise ParameterError(f"state must be VtolState.MC or VtolState.FW, got {state!r}")
        self._initial: VtolState = state
        self.reset()

    def reset(self) -> None:
        self.state = self._initial
        self._t = 0.0
        self._pusher = 0.0

    def step(self, dt: float, airspeed: float | None, fw_requested: bool) -> VtolOutput:
        dt = check_dt(dt)
        v = None if airspeed is None else finite("airspeed", airspeed)
        if not isinstance(fw_requested, bool):
            raise AutopilotTypeError(f"fw_requested must be a bool, got {type(fw_requested).__name__}")
        p = self.params
        s = self.state
        event = VtolEvent.NONE
        if s is VtolState.MC and fw_requested:
            s, event = VtolState.TRANSITION_TO_FW, VtolEvent.FRONT_TRANSITION_STARTED
            self._t = self._pusher = 0.0
        elif s is VtolState.FW and not fw_requested:
            s, self._t, event = VtolState.TRANSITION_TO_MC, 0.0, VtolEvent.BACK_TRANSITION_STARTED
        elif s is VtolState.TRANSITION_TO_FW and not fw_requested:
            s, event = VtolState.MC, VtolEvent.ABORTED
        elif s is VtolState.TRANSITION_TO_MC and fw_requested:
            event = VtolEvent.REFUSED

        if s is VtolState.TRANSITION_TO_FW:
            self._t += dt
            slew = p.vt_psher_slew
            top = p.vt_f_trans_thr
            self._pusher = top if slew <= 0.0 else min(top, self._pusher + slew * dt)
            if v is None:  # open loop: blend over the second half of VT_F_TR_OL_TM
                frac = 2.0 * self._t / p.vt_f_tr_ol_tm - 1.0
                done = self._t >= p.vt_f_tr_ol_tm
            else:
                frac = (v - p.vt_arsp_blend) / (p.vt_arsp_trans - p.vt_arsp_blend)
                done = v >= p.vt_arsp_trans and self._t >= p.vt_trans_min_tm
            mc_w = 1.0 - min(1.0, max(0.0, frac))
            if done:
                s, event = VtolState.FW, VtolEvent.FW_REACHED
            elif self._t > p.vt_trans_timeout:
                s, event = VtolState.MC, VtolEvent.TIMED_OUT
            else:
                self.state = s
                return VtolOutput(s, event, mc_w, self._pusher, self._t)
        elif s is VtolState.TRANSITION_TO_MC:
            self._t += dt
            mc_w = 1.0 if p.vt_b_trans_ramp <= 0.0 else min(1.0, self._t / p.vt_b_trans_ramp)
            if self._t >= p.vt_b_trans_dur or (v is not None and v < p.b_trans_done_arsp):
                s, event = VtolState.MC, VtolEvent.MC_REACHED
            else:
                self.state = s
                return VtolOutput(s, event, mc_w, p.vt_b_trans_thr, self._t)

        self.state = s
        self._t = 0.0
        if s is VtolState.FW:
            return VtolOutput(s, event, 0.0, None, 0.0)
        self._pusher = 0.0
        return VtolOutput(s, event, 1.0, 0.0, 0.0)
