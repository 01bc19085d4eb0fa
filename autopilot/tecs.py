"""Total energy control system, the paper's (38), with PX4's structure and parameter names.

Inputs per step: altitude h, height rate ḣ, airspeed V (all measured), an airspeed setpoint, a
height-rate setpoint ḣ_d (the field's vertical component χ̂[3]) and/or an altitude setpoint, and
the roll angle (turn compensation). Outputs a pitch setpoint (flight-path angle, rad) and a
normalised throttle. Per step:

1. Airspeed filter: a critically damped complementary filter (bandwidth FW_T_SPD_OMEGA) gives V̂
   and V̂̇ (sub-stepped for long dt so it stays stable).
2. Underspeed ratio ``r`` ramps 0 → 1 as V̂ falls from FW_AIRSPD_MIN to halfway between it and
   FW_AIRSPD_STALL. It moves
   the speed setpoint to FW_AIRSPD_MIN, the pitch weighting to speed only, the throttle to
   FW_THR_MAX, and freezes the throttle integrator: altitude is traded for airspeed.
3. Setpoints: ``V̇_sp = (V_sp − V̂)/FW_T_TAS_TC`` (bounded by half the climb/sink energy rates);
   ``ḣ_sp = ḣ_d + clip((h_sp − h)/FW_T_ALT_TC, −FW_T_SINK_R_SP, FW_T_CLMB_R_SP)`` clipped to
   ``[−FW_T_SINK_MAX, FW_T_CLMB_MAX]``, then changed by at most ``FW_T_VERT_ACC · dt`` per step
   (the acceleration limit of PX4's altitude reference model; it keeps throttle from leading pitch
   at the start of a climb).
4. Specific energy rates: potential ``g ḣ``, kinetic ``V̂ V̇``; total (STE) = sum, balance (SEB) =
   ``w_h · SPE − w_v · SKE`` with weights from FW_T_SPDWEIGHT.
5. Throttle: trim feed-forward from the STE rate setpoint (FW_THR_TRIM at zero, FW_THR_MAX at
   ``g·FW_T_CLMB_MAX``, FW_THR_MIN at ``−g·FW_T_SINK_MIN``) + FW_T_THR_DAMP · error + integrator
   FW_T_I_GAIN_THR (no wind-up into a saturated limit); FW_T_RLL2THR · (1/cos φ − 1) added to the
   setpoint in turns; slew FW_THR_SLEW_MAX; limits.
6. Pitch: ``(FW_T_SEB_R_FF · SEB_sp + FW_T_PTCH_DAMP · error)/(V̂ g)`` + integrator
   FW_T_I_GAIN_PIT (no wind-up into a limit); limits FW_P_LIM_*; change per step bounded by
   ``FW_T_VERT_ACC · dt / V̂``.

Time-step guards (as PX4): ``dt`` not finite or ≤ 0 raises :class:`TimeStepError`; ``dt`` below
:attr:`Tecs.DT_MIN` returns the previous output unchanged; above :attr:`Tecs.DT_MAX` the controller
re-initialises from the measurements (integrators cleared) before computing its output. NaN or
infinite inputs raise :class:`NonFiniteError`; the outputs are always finite and inside their limits.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import NamedTuple

from .lateral import G
from .params import TecsParams
from .validation import check_dt, checked_params, finite

_FILTER_SUBSTEP = 0.05  # [s] longest airspeed-filter step (stable while 2·ω·dt < 1)
_MIN_TAS = 3.0  # [m/s] floor for divisions by airspeed (V̂ is ~0 on the ground)
_MIN_COS_ROLL = math.cos(math.radians(80.0))


class TecsMode(Enum):
    """Mirrors PX4's tecs_status mode numbers for the two modes this TECS has."""

    NORMAL = 0
    UNDERSPEED = 1


class TecsOutput(NamedTuple):
    pitch_sp: float  # [rad] pitch (flight-path) setpoint, inside FW_P_LIM_*
    throttle_sp: float  # [0-1] inside FW_THR_MIN..FW_THR_MAX
    mode: TecsMode
    airspeed_filtered: float  # [m/s] V̂
    airspeed_sp: float  # [m/s] speed setpoint after limits and underspeed handling
    height_rate_sp: float  # [m/s] ḣ setpoint after limits
    underspeed_ratio: float  # [0-1]


class Tecs:
    """TECS stepper; see the module docstring. Parameters: :class:`~autopilot.params.TecsParams`."""

    DT_MIN = 1e-3  # [s] shorter steps return the previous output
    DT_MAX = 1.0  # [s] longer steps re-initialise the controller

    def __init__(self, params: TecsParams | None = None) -> None:
        self.params = p = checked_params(params, TecsParams)
        a = p.airspeed
        self._v_stall, self._v_min, self._v_max = a.fw_airspd_stall, a.fw_airspd_min, a.fw_airspd_max
        # underspeed ramp width [m/s]; with STALL = MIN (PX4 allows it) the ramp is a step at MIN
        self._us_span = 0.5 * (self._v_min - self._v_stall)
        self._ste_max = p.fw_t_clmb_max * G  # [m²/s³] total energy rate at FW_THR_MAX
        self._ste_min = -p.fw_t_sink_min * G  # [m²/s³] total energy rate at FW_THR_MIN
        self._ste_to_thr = 1.0 / (self._ste_max - self._ste_min)
        self._p_min, self._p_max = math.radians(p.fw_p_lim_min), math.radians(p.fw_p_lim_max)
        self._omega = p.fw_t_spd_omega
        self.reset()

    def reset(self) -> None:
        """Forget all state; the next step initialises from its measurements."""
        self._initialised = False
        self._tas = self._tas_rate = 0.0
        self._ste_rate = 0.0
        self._pitch_integ = self._thr_integ = 0.0
        self._pitch_sp = self._thr_sp = self._hdot_sp = 0.0
        self._last: TecsOutput | None = None

    @property
    def integrators(self) -> tuple[float, float]:
        """``(pitch [rad], throttle [-])`` integrator states."""
        return self._pitch_integ, self._thr_integ

    def _initialise(self, airspeed: float, height_rate: float) -> None:
        self._tas, self._tas_rate = airspeed, 0.0
        self._ste_rate = height_rate * G
        self._pitch_integ = self._thr_integ = 0.0
        self._initialised = True

    def step(self, dt: float, *, altitude: float, height_rate: float, airspeed: float,
             airspeed_sp: float, altitude_sp: float | None = None, height_rate_sp: float = 0.0,
             roll: float = 0.0) -> TecsOutput:
        """One control step. Heights are up-positive (m, m/s); ``altitude_sp=None`` = rate only."""
        dt = check_dt(dt)
        h = finite("altitude", altitude)
        hdot = finite("height_rate", height_rate)
        v_meas = finite("airspeed", airspeed)
        v_sp = finite("airspeed_sp", airspeed_sp)
        hdot_d = finite("height_rate_sp", height_rate_sp)
        h_sp = None if altitude_sp is None else finite("altitude_sp", altitude_sp)
        roll = finite("roll", roll)
        if self._initialised and dt < self.DT_MIN and self._last is not None:
            return self._last
        first = not self._initialised or dt > self.DT_MAX
        if first:
            self._initialise(max(v_meas, 0.0), hdot)
        p = self.params

        # 1. airspeed filter (critically damped, sub-stepped)
        if not first:
            # a tick of 0.2 s measured on a clock (0.20000000000000018) is 4 sub-steps, not 5
            n = max(1, math.ceil(dt / _FILTER_SUBSTEP - 1e-9))
            h_dt = dt / n
            w = self._omega
            for _ in range(n):
                e = v_meas - self._tas
                self._tas_rate += w * w * e * h_dt
                self._tas += (self._tas_rate + 2.0 * w * e) * h_dt
            if self._tas < 0.0:
                self._tas, self._tas_rate = 0.0, max(self._tas_rate, 0.0)
        tas = self._tas
        tas_div = max(tas, _MIN_TAS)

        # 2. underspeed
        if self._us_span > 0:
            r_us = min(1.0, max(0.0, (self._v_min - tas) / self._us_span))
        else:
            r_us = 1.0 if tas < self._v_min else 0.0
        v_sp = min(self._v_max, max(self._v_min, v_sp))
        v_sp = r_us * self._v_min + (1.0 - r_us) * v_sp

        # 3. rate setpoints
        tas_rate_sp = min(0.5 * self._ste_max / tas_div,
                          max(0.5 * self._ste_min / tas_div, (v_sp - tas) / p.fw_t_tas_tc))
        hdot_sp = hdot_d
        if h_sp is not None:
            hdot_sp += min(p.fw_t_clmb_r_sp, max(-p.fw_t_sink_r_sp, (h_sp - h) / p.fw_t_alt_tc))
        hdot_sp = min(p.fw_t_clmb_max, max(-p.fw_t_sink_max, hdot_sp))
        if first:  # the reference starts from the measured rate, so it never jumps
            self._hdot_sp = min(p.fw_t_clmb_max, max(-p.fw_t_sink_max, hdot))
        d = p.fw_t_vert_acc * dt  # reference acceleration limit, as PX4's altitude reference model
        self._hdot_sp = hdot_sp = min(self._hdot_sp + d, max(self._hdot_sp - d, hdot_sp))

        # 4. specific energy rates [m²/s³]
        spe_sp, spe = G * hdot_sp, G * hdot
        ske_sp, ske = tas * tas_rate_sp, tas * self._tas_rate
        speed_w = p.fw_t_spdweight
        if r_us > 0.0:
            speed_w = 2.0 * r_us + (1.0 - r_us) * speed_w
        w_h = min(1.0, max(0.0, 2.0 - speed_w))
        w_v = min(1.0, max(0.0, speed_w))

        # 5. throttle from the total energy rate
        alpha = dt / (p.fw_t_ste_r_tc + dt)
        self._ste_rate = spe + ske if first else self._ste_rate + alpha * (spe + ske - self._ste_rate)
        load_factor = 1.0 / max(math.cos(roll), _MIN_COS_ROLL)
        ste_sp = spe_sp + ske_sp + p.fw_t_rll2thr * (load_factor - 1.0)
        ste_sp = min(self._ste_max, max(self._ste_min, ste_sp))
        ste_err = ste_sp - self._ste_rate
        if not first and p.fw_t_i_gain_thr > 0.0:
            d_int = ste_err * p.fw_t_i_gain_thr * dt * self._ste_to_thr * (1.0 - r_us)
            if self._thr_sp >= p.fw_thr_max:
                d_int = min(d_int, 0.0)
            elif self._thr_sp <= p.fw_thr_min:
                d_int = max(d_int, 0.0)
            span = p.fw_thr_max - p.fw_thr_min
            self._thr_integ = min(span, max(-span, self._thr_integ + d_int))
        if ste_sp >= 0.0:
            thr_ff = p.fw_thr_trim + ste_sp / self._ste_max * (p.fw_thr_max - p.fw_thr_trim)
        else:
            thr_ff = p.fw_thr_trim + ste_sp / self._ste_min * (p.fw_thr_min - p.fw_thr_trim)
        thr = thr_ff + ste_err * p.fw_t_thr_damp * self._ste_to_thr + self._thr_integ
        thr = r_us * p.fw_thr_max + (1.0 - r_us) * thr
        if not first and p.fw_thr_slew_max > 0.0:
            d = dt * (p.fw_thr_max - p.fw_thr_min) * p.fw_thr_slew_max
            thr = min(self._thr_sp + d, max(self._thr_sp - d, thr))
        self._thr_sp = thr = min(p.fw_thr_max, max(p.fw_thr_min, thr))

        # 6. pitch from the energy balance rate
        seb_sp = spe_sp * w_h - ske_sp * w_v
        seb_err = seb_sp - (spe * w_h - ske * w_v)
        climb_angle_to_seb = tas_div * G
        if not first and p.fw_t_i_gain_pit > 0.0:
            d_int = seb_err * p.fw_t_i_gain_pit / climb_angle_to_seb * dt
            if self._pitch_sp >= self._p_max:
                d_int = min(d_int, 0.0)
            elif self._pitch_sp <= self._p_min:
                d_int = max(d_int, 0.0)
            self._pitch_integ = min(self._p_max - self._p_min,
                                    max(self._p_min - self._p_max, self._pitch_integ + d_int))
        pitch = ((seb_err * p.fw_t_ptch_damp + p.fw_t_seb_r_ff * seb_sp) / climb_angle_to_seb
                 + self._pitch_integ)
        pitch = min(self._p_max, max(self._p_min, pitch))
        if not first:
            d = dt * p.fw_t_vert_acc / tas_div
            pitch = min(self._pitch_sp + d, max(self._pitch_sp - d, pitch))
        self._pitch_sp = pitch

        mode = TecsMode.UNDERSPEED if r_us > 0.0 else TecsMode.NORMAL
        self._last = out = TecsOutput(pitch, thr, mode, tas, v_sp, hdot_sp, r_us)
        return out
