"""Multicopter control for the four lift rotors (the vehicle side, as PX4's mc_pos_control,
mc_att_control, mc_rate_control and the quad-X mixer). All vectors in NED.

* :class:`McPositionControl`: position error × MPC_XY_P / MPC_Z_P (+ velocity feed-forward) →
  velocity setpoint limited to MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP (MPC_TKO_SPEED in a takeoff) and
  MPC_Z_VEL_MAX_DN; velocity PID (MPC_*_VEL_*_ACC) → acceleration; acceleration → normalised
  thrust vector as PX4 with horizontal and vertical decoupled: the tilt from the horizontal
  acceleration against g (within MPC_TILTMAX_AIR), the collective ``(g − a_z)·MPC_THR_HOVER/g``
  along it (at least MPC_THR_MIN), then vertical first within MPC_THR_MAX less the horizontal
  margin MPC_THR_XY_MARG, the horizontal part using what is left; thrust vector + yaw → roll, pitch
  and collective thrust. The integrators stop in the direction of a saturated output (anti-windup).
* :class:`McAttitudeControl`: quaternion attitude error → body-rate setpoint (MC_ROLL_P …,
  limited to MC_*RATE_MAX), rate PID with integrator limits → normalised torques → :func:`mix_quad_x`.
* :func:`mix_quad_x`: PX4 quad-X motor order (1 front-right CCW, 2 rear-left CCW, 3 front-left CW,
  4 rear-right CW); roll/pitch are kept by shifting the collective, yaw gets what headroom is left.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .errors import AutopilotTypeError
from .frames import euler_to_quat, quat_conjugate, quat_multiply
from .lateral import G
from .params import McAttitudeParams, McPositionParams
from .validation import check_dt, checked_params, finite, finite3

Vec3 = tuple[float, float, float]

# (roll, pitch, yaw) mixing coefficient of each motor, PX4 quad-X order
QUAD_X_MIX: tuple[Vec3, ...] = (
    (-1.0, 1.0, 1.0),  # 1 front right, CCW
    (1.0, -1.0, 1.0),  # 2 rear left, CCW
    (1.0, 1.0, -1.0),  # 3 front left, CW
    (-1.0, -1.0, -1.0),  # 4 rear right, CW
)


class McAttitudeSetpoint(NamedTuple):
    roll: float  # [rad]
    pitch: float  # [rad]
    yaw: float  # [rad]
    thrust: float  # [0-1] collective
    velocity_sp: Vec3  # [m/s] NED, after limits
    thrust_vector: Vec3  # [-] normalised, NED (points up: z < 0)


def thrust_to_attitude(thrust_ned: Vec3, yaw: float) -> tuple[float, float, float]:
    """Normalised NED thrust vector + yaw → ``(roll, pitch, collective)``; level if the vector is ~0.

    Non-finite arguments raise :class:`~autopilot.errors.NonFiniteError`."""
    return _thrust_to_attitude(finite3("thrust_ned", thrust_ned), finite("yaw", yaw))


def _thrust_to_attitude(thrust_ned: Vec3, yaw: float) -> tuple[float, float, float]:
    tx, ty, tz = thrust_ned
    mag = math.sqrt(tx * tx + ty * ty + tz * tz)
    if mag < 1e-9:
        return 0.0, 0.0, 0.0
    cy, sy = math.cos(yaw), math.sin(yaw)
    fx, fy = cy * tx + sy * ty, -sy * tx + cy * ty  # in the yaw-rotated frame
    roll = math.asin(max(-1.0, min(1.0, fy / mag)))
    pitch = math.atan2(-fx, -tz)
    return roll, pitch, mag


class McPositionControl:
    """Position and velocity loops; ``step`` returns an :class:`McAttitudeSetpoint`."""

    DT_MAX = 0.5  # [s] longer steps clear the integrators and the derivative memory

    def __init__(self, params: McPositionParams | None = None) -> None:
        self.params = p = checked_params(params, McPositionParams)
        self._tan_tilt = math.tan(math.radians(p.mpc_tiltmax_air))
        self._hover_per_g = p.mpc_thr_hover / G
        self.reset()

    def reset(self) -> None:
        self._integ = [0.0, 0.0, 0.0]  # [m/s²]
        self._prev_vel: Vec3 | None = None
        self._sat_z = 0  # +1: vertical thrust at its max (climb), -1: at its min

    def step(self, dt: float, *, position: Vec3, velocity: Vec3, position_sp: Vec3, yaw_sp: float,
             velocity_ff: Vec3 = (0.0, 0.0, 0.0), takeoff: bool = False) -> McAttitudeSetpoint:
        dt = check_dt(dt)
        px, py, pz = finite3("position", position)
        vx, vy, vz = finite3("velocity", velocity)
        sx, sy, sz = finite3("position_sp", position_sp)
        fx, fy, fz = finite3("velocity_ff", velocity_ff)
        yaw = finite("yaw_sp", yaw_sp)
        if not isinstance(takeoff, bool):
            raise AutopilotTypeError(f"takeoff must be a bool, got {type(takeoff).__name__}")
        p = self.params
        if dt > self.DT_MAX:
            self.reset()

        # position → velocity setpoint
        wx = fx + p.mpc_xy_p * (sx - px)
        wy = fy + p.mpc_xy_p * (sy - py)
        wz = fz + p.mpc_z_p * (sz - pz)
        vh = math.hypot(wx, wy)
        if vh > p.mpc_xy_vel_max:
            k = p.mpc_xy_vel_max / vh
            wx, wy = wx * k, wy * k
        up = p.mpc_tko_speed if takeoff else p.mpc_z_vel_max_up
        wz = max(-up, min(p.mpc_z_vel_max_dn, wz))

        # velocity → acceleration (PID, derivative on the measurement)
        ex, ey, ez = wx - vx, wy - vy, wz - vz
        if self._prev_vel is None:
            dvx = dvy = dvz = 0.0
        else:
            dvx, dvy, dvz = ((vx - self._prev_vel[0]) / dt, (vy - self._prev_vel[1]) / dt,
                             (vz - self._prev_vel[2]) / dt)
        self._prev_vel = (vx, vy, vz)
        # vertical anti-windup: NED ez > 0 asks less thrust
        if not ((self._sat_z > 0 and ez < 0.0) or (self._sat_z < 0 and ez > 0.0)):
            self._integ[2] += p.mpc_z_vel_i_acc * ez * dt
        self._integ[2] = max(-G, min(G, self._integ[2]))
        ax = p.mpc_xy_vel_p_acc * ex + self._integ[0] - p.mpc_xy_vel_d_acc * dvx
        ay = p.mpc_xy_vel_p_acc * ey + self._integ[1] - p.mpc_xy_vel_d_acc * dvy
        az = p.mpc_z_vel_p_acc * ez + self._integ[2] - p.mpc_z_vel_d_acc * dvz

        # acceleration → attitude as PX4 with MPC_ACC_DECOUPLE: the tilt comes from the horizontal
        # acceleration against g alone (a wing carrying part of the weight lowers the collective, and
        # must not steepen the tilt), limited to MPC_TILTMAX_AIR; the collective gives the vertical
        # acceleration along that tilt, at least MPC_THR_MIN
        bx, by = -ax, -ay
        bh = math.hypot(bx, by)
        if bh > G * self._tan_tilt:
            bx, by = bx * G * self._tan_tilt / bh, by * G * self._tan_tilt / bh
        bn = math.sqrt(bx * bx + by * by + G * G)
        bx, by, bz = bx / bn, by / bn, G / bn  # body z axis (down), NED
        collective = max(p.mpc_thr_min, (p.mpc_thr_hover - az * self._hover_per_g) / bz)
        tx, ty, tz = -bx * collective, -by * collective, -bz * collective
        # saturation, vertical first but for MPC_THR_XY_MARG of horizontal thrust (a climb into a
        # downdraft must not take all the thrust that holds the position)
        th = math.hypot(tx, ty)
        xy_kept = min(th, p.mpc_thr_xy_marg)
        tz_max = math.sqrt(max(0.0, p.mpc_thr_max**2 - xy_kept * xy_kept))
        self._sat_z = 1 if -tz >= tz_max else (-1 if collective <= p.mpc_thr_min else 0)
        tz = max(tz, -tz_max)
        th_max = math.sqrt(max(0.0, p.mpc_thr_max**2 - tz * tz))
        if th > th_max:
            k = th_max / th
            tx, ty = tx * k, ty * k
        # horizontal integrators after the saturations, with PX4's tracking anti-windup: the part of
        # the demanded acceleration the thrust cannot produce (a wing-borne vehicle at MPC_THR_MIN,
        # the tilt limit) is taken off the error, so the integrators do not wind up on it
        px_, py_ = tx / self._hover_per_g, ty / self._hover_per_g  # the acceleration produced
        if ax * ax + ay * ay > px_ * px_ + py_ * py_:
            arw = 2.0 / p.mpc_xy_vel_p_acc
            ex, ey = ex - arw * (ax - px_), ey - arw * (ay - py_)
        self._integ[0] += p.mpc_xy_vel_i_acc * ex * dt
        self._integ[1] += p.mpc_xy_vel_i_acc * ey * dt
        i_xy_max = self._tan_tilt * G  # an integrator beyond the tilt limit is wind-up
        ih = math.hypot(self._integ[0], self._integ[1])
        if ih > i_xy_max:
            self._integ[0] *= i_xy_max / ih
            self._integ[1] *= i_xy_max / ih
        roll, pitch, thrust = _thrust_to_attitude((tx, ty, tz), yaw)
        return McAttitudeSetpoint(roll, pitch, yaw, thrust, (wx, wy, wz), (tx, ty, tz))


def mix_quad_x(thrust: float, roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Collective thrust [0-1] + normalised torques → four motor commands in ``[0, 1]``.

    Non-finite arguments raise :class:`~autopilot.errors.NonFiniteError` (a NaN would otherwise
    clip to a motor command that looks valid)."""
    return _mix_quad_x(finite("thrust", thrust), finite("roll", roll), finite("pitch", pitch),
                       finite("yaw", yaw))


def _mix_quad_x(thrust: float, roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    # QUAD_X_MIX written out (it runs in every attitude step): roll/pitch part of each motor
    m1 = thrust - roll + pitch
    m2 = thrust + roll - pitch
    m3 = thrust + roll + pitch
    m4 = thrust - roll - pitch
    lo, hi = min(m1, m2, m3, m4), max(m1, m2, m3, m4)
    if hi - lo > 1.0:  # roll/pitch alone exceed the range: scale them down
        k = 1.0 / (hi - lo)
        m1, m2 = thrust + k * (m1 - thrust), thrust + k * (m2 - thrust)
        m3, m4 = thrust + k * (m3 - thrust), thrust + k * (m4 - thrust)
        lo, hi = min(m1, m2, m3, m4), max(m1, m2, m3, m4)
    shift = (1.0 - hi) if hi > 1.0 else ((-lo) if lo < 0.0 else 0.0)
    m1, m2, m3, m4 = m1 + shift, m2 + shift, m3 + shift, m4 + shift
    # yaw within the headroom every motor has left: motors 1, 2 (CCW) take +yaw, 3, 4 (CW) −yaw
    y_hi = min(1.0 - m1, 1.0 - m2, m3, m4)
    y_lo = max(-m1, -m2, m3 - 1.0, m4 - 1.0)
    y = max(y_lo, min(y_hi, yaw)) if y_lo <= y_hi else 0.0
    return (min(1.0, max(0.0, m1 + y)), min(1.0, max(0.0, m2 + y)), min(1.0, max(0.0, m3 - y)),
            min(1.0, max(0.0, m4 - y)))


class McActuators(NamedTuple):
    motors: tuple[float, float, float, float]  # [0-1] PX4 quad-X order
    torque: Vec3  # [-1, 1] normalised roll, pitch, yaw torque
    rate_sp: Vec3  # [rad/s] body-rate setpoint


class McAttitudeControl:
    """Attitude + rate loops and the quad-X mixer."""

    DT_MAX = 0.5  # [s] longer steps clear the integrators and the derivative memory

    def __init__(self, params: McAttitudeParams | None = None) -> None:
        self.params = p = checked_params(params, McAttitudeParams)
        self._k = (p.mc_roll_p, p.mc_pitch_p, p.mc_yaw_p)
        self._rmax = (math.radians(p.mc_rollrate_max), math.radians(p.mc_pitchrate_max),
                      math.radians(p.mc_yawrate_max))
        self._pid = ((p.mc_rollrate_p, p.mc_rollrate_i, p.mc_rollrate_d, p.mc_rr_int_lim),
                     (p.mc_pitchrate_p, p.mc_pitchrate_i, p.mc_pitchrate_d, p.mc_pr_int_lim),
                     (p.mc_yawrate_p, p.mc_yawrate_i, p.mc_yawrate_d, p.mc_yr_int_lim))
        self.reset()

    def reset(self) -> None:
        self._integ = [0.0, 0.0, 0.0]
        self._prev_rates: Vec3 | None = None

    def step(self, dt: float, *, roll_sp: float, pitch_sp: float, yaw_sp: float, thrust: float,
             roll: float, pitch: float, yaw: float, rates: Vec3) -> McActuators:
        dt = check_dt(dt)
        q_sp = euler_to_quat(finite("roll_sp", roll_sp), finite("pitch_sp", pitch_sp),
                             finite("yaw_sp", yaw_sp))
        q = euler_to_quat(finite("roll", roll), finite("pitch", pitch), finite("yaw", yaw))
        thrust = max(0.0, min(1.0, finite("thrust", thrust)))
        meas = finite3("rates", rates)
        if dt > self.DT_MAX:
            self.reset()
        # body-frame error rotation q⁻¹ ⊗ q_sp, taken the short way (w ≥ 0)
        ew, ex, ey, ez = quat_multiply(quat_conjugate(q), q_sp)
        sgn = 2.0 if ew >= 0.0 else -2.0
        err = (sgn * ex, sgn * ey, sgn * ez)
        rmax, k = self._rmax, self._k
        sp = (max(-rmax[0], min(rmax[0], k[0] * err[0])), max(-rmax[1], min(rmax[1], k[1] * err[1])),
              max(-rmax[2], min(rmax[2], k[2] * err[2])))
        prev = self._prev_rates
        self._prev_rates = meas
        if prev is None:
            t0, t1, t2 = self._rate(0, sp[0], meas[0], 0.0, dt), self._rate(1, sp[1], meas[1], 0.0, dt), \
                self._rate(2, sp[2], meas[2], 0.0, dt)
        else:
            t0 = self._rate(0, sp[0], meas[0], (meas[0] - prev[0]) / dt, dt)
            t1 = self._rate(1, sp[1], meas[1], (meas[1] - prev[1]) / dt, dt)
            t2 = self._rate(2, sp[2], meas[2], (meas[2] - prev[2]) / dt, dt)
        return McActuators(_mix_quad_x(thrust, t0, t1, t2), (t0, t1, t2), sp)

    def _rate(self, i: int, sp: float, meas: float, d: float, dt: float) -> float:
        """Rate loop ``i`` (P, I, D on the measurement ``d``): its torque, clipped to [-1, 1]."""
        kp, ki, kd, ilim = self._pid[i]
        e = sp - meas
        u = kp * e + self._integ[i] - kd * d
        if -1.0 < u < 1.0:  # integrate only while the torque is not saturated
            self._integ[i] = max(-ilim, min(ilim, self._integ[i] + ki * e * dt))
        return max(-1.0, min(1.0, u))
