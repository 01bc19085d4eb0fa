"""Fixed-wing attitude control (the vehicle side, as PX4's fw_att_control / fw_rate_control).

Angle loops (first order, FW_R_TC / FW_P_TC) give Euler-angle rates; turn coordination adds the
yaw rate of a coordinated turn, ``ψ̇ = g tan φ / V``; the Euler rates become body rates and are
limited to FW_R_RMAX, FW_P_RMAX_POS/NEG, FW_Y_RMAX. Rate loops (P, I, FF) drive aileron, elevator
and rudder in ``[-1, 1]`` with airspeed scaling ``s = FW_AIRSPD_TRIM / max(V, FW_AIRSPD_STALL)``:
``u = FF · ω_sp · s + P · e · s² + ∫ I · e · s² dt`` (integrators bounded by FW_*R_IMAX), since
surface effectiveness grows with dynamic pressure.

Sign conventions (PX4): positive aileron rolls right, positive elevator pitches nose up, positive
rudder yaws nose right. ``airspeed=None`` means no airspeed sensor: the trim airspeed is used
(a documented safe output). ``dt`` above :attr:`FwAttitudeControl.DT_MAX` clears the integrators.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .frames import euler_rates_to_body_rates, wrap_pi
from .lateral import G
from .params import FwAttitudeParams
from .validation import check_dt, checked_params, finite, finite3


class FwActuators(NamedTuple):
    aileron: float  # [-1, 1] positive rolls right
    elevator: float  # [-1, 1] positive pitches nose up
    rudder: float  # [-1, 1] positive yaws nose right
    rate_sp: tuple[float, float, float]  # [rad/s] body-rate setpoint (p, q, r)


def _clip1(x: float) -> float:
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


class FwAttitudeControl:
    """Attitude setpoint (roll, pitch) + measured attitude and body rates → control surfaces."""

    DT_MAX = 0.5  # [s] longer steps clear the integrators

    def __init__(self, params: FwAttitudeParams | None = None) -> None:
        self.params = p = checked_params(params, FwAttitudeParams)
        self._trim = p.airspeed.fw_airspd_trim
        self._stall = p.airspeed.fw_airspd_stall
        self._r_max = math.radians(p.fw_r_rmax)
        self._q_max, self._q_min = math.radians(p.fw_p_rmax_pos), -math.radians(p.fw_p_rmax_neg)
        self._y_max = math.radians(p.fw_y_rmax)
        self._pitch_offset = math.radians(p.fw_psp_off)
        # (P, I, FF, IMAX) per axis
        self._gains = ((p.fw_rr_p, p.fw_rr_i, p.fw_rr_ff, p.fw_rr_imax),
                       (p.fw_pr_p, p.fw_pr_i, p.fw_pr_ff, p.fw_pr_imax),
                       (p.fw_yr_p, p.fw_yr_i, p.fw_yr_ff, p.fw_yr_imax))
        self.reset()

    def reset(self) -> None:
        self._integ = [0.0, 0.0, 0.0]

    @property
    def integrators(self) -> tuple[float, float, float]:
        return self._integ[0], self._integ[1], self._integ[2]

    def step(self, dt: float, *, roll_sp: float, pitch_sp: float, roll: float, pitch: float,
             rates: tuple[float, float, float], airspeed: float | None,
             yaw_rate_sp: float | None = None) -> FwActuators:
        """One step; angles in rad, ``rates`` = measured body rates (p, q, r) in rad/s.

        ``yaw_rate_sp`` (Euler yaw rate, rad/s) replaces the turn-coordination yaw rate if given.
        """
        dt = check_dt(dt)
        roll_sp, pitch_sp = finite("roll_sp", roll_sp), finite("pitch_sp", pitch_sp)
        roll, pitch = finite("roll", roll), finite("pitch", pitch)
        meas = finite3("rates", rates)
        v = self._trim if airspeed is None else finite("airspeed", airspeed)
        if dt > self.DT_MAX:
            self.reset()
        p = self.params
        v_ctl = max(v, self._stall)  # below stall the surfaces are scaled as at stall
        roll_dot = wrap_pi(roll_sp - roll) / p.fw_r_tc
        pitch_dot = (pitch_sp + self._pitch_offset - pitch) / p.fw_p_tc
        if yaw_rate_sp is None:
            # coordinated turn; tan bounded so an inverted attitude gives no huge yaw rate
            yaw_dot = G * math.tan(max(-1.4, min(1.4, roll))) / v_ctl
        else:
            yaw_dot = finite("yaw_rate_sp", yaw_rate_sp)
        ps, qs, rs = euler_rates_to_body_rates(roll, pitch, roll_dot, pitch_dot, yaw_dot)
        sp = (max(-self._r_max, min(self._r_max, ps)), max(self._q_min, min(self._q_max, qs)),
              max(-self._y_max, min(self._y_max, rs)))
        s = self._trim / v_ctl
        s2 = s * s
        return FwActuators(self._axis(0, sp[0], meas[0], s, s2, dt), self._axis(1, sp[1], meas[1], s, s2, dt),
                           self._axis(2, sp[2], meas[2], s, s2, dt), sp)

    def _axis(self, i: int, sp: float, meas: float, s: float, s2: float, dt: float) -> float:
        """Rate loop ``i``: P + I (bounded) + FF with the airspeed scaling, clipped to [-1, 1]."""
        kp, ki, kff, imax = self._gains[i]
        e = sp - meas
        integ = self._integ[i] + ki * e * s2 * dt
        self._integ[i] = integ = max(-imax, min(imax, integ))
        return _clip1(kff * sp * s + kp * e * s2 + integ)
