"""Simulated vehicle firmware: one :class:`Vehicle` per aircraft, doing what a PX4 standard VTOL does.

A vehicle composes an :class:`~sim.aircraft.Aircraft` (the JSBSim model) with the inner loops of
``autopilot/`` and adds what a firmware adds around them: modes, commands with acknowledgements,
offboard setpoints, failsafes, landed detection and one state record in the team's local NED frame.

Loop rates (PX4-like, all integer divisors of the physics rate): the attitude/rate loops
(:class:`~autopilot.McAttitudeControl`, :class:`~autopilot.FwAttitudeControl`) run every
``attitude_div`` physics steps; the outer loops (multicopter position, TECS, loiter navigation, the
VTOL transition state machine, mode logic and failsafes) every ``position_div`` steps. Between two
runs of a loop its outputs are held, as in a firmware.

Control laws come from ``autopilot/``. The one law it lacks, the fixed-wing loiter/return navigation,
is :func:`loiter_roll` below (a circular vector field plus the coordinated-turn roll of (37)).
"""

from __future__ import annotations

import math
import numbers
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field, fields
from enum import Enum
from typing import Literal, overload

from autopilot import (
    FwAirspeedParams,
    FwAttitudeControl,
    FwAttitudeParams,
    LateralParams,
    LocalTangentPlane,
    McAttitudeControl,
    McAttitudeParams,
    McPositionControl,
    McPositionParams,
    NonFiniteError,
    Tecs,
    TecsParams,
    VtolEvent,
    VtolParams,
    VtolTransition,
    mix_quad_x,
    quat_to_euler,
    wrap_pi,
)
from autopilot.lateral import G
from autopilot.modes import LandedState, Mode, Result, VtolState
from sim.aircraft import Aircraft, AircraftState
from sim.errors import SetpointError, SimDivergedError, VehicleParamError

__all__ = [
    "CommandAck",
    "FailsafeAction",
    "Vehicle",
    "VehicleEvent",
    "VehicleParams",
    "VehicleState",
    "VtolState",
    "loiter_roll",
]

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


class FailsafeAction(Enum):
    """What offboard setpoint loss does (PX4's COM_OBL_RC_ACT choices we have)."""

    HOLD = 0
    RTL = 1
    LAND = 2


@dataclass(frozen=True, slots=True)
class CommandAck:
    """A command's outcome, as a COMMAND_ACK: the result and why."""

    command: str
    result: Result
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.result is Result.ACCEPTED


@dataclass(frozen=True, slots=True)
class VehicleEvent:
    time_s: float
    text: str


@dataclass(frozen=True, slots=True)
class VehicleState:
    """One vehicle's state in the team's local NED frame (shared geodetic origin).

    Position is the CG's; ``down`` is ``-(alt_msl - origin_alt)``. Attitude body → NED (FRD body).
    """

    time_s: float
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    quat_wxyz: Quat
    euler_rad: Vec3  # roll, pitch, yaw; yaw in (-π, π]
    rates_body_rad_s: Vec3  # p, q, r
    airspeed_m_s: float  # true airspeed
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    alt_agl_m: float
    accel_body_m_s2: Vec3  # specific force (IMU)
    vtol_state: VtolState
    landed_state: LandedState
    mode: Mode
    armed: bool
    throttle: float  # [0-1] the pusher in FW flight, the mean lift-rotor command otherwise


def _fw_airspeed() -> FwAirspeedParams:
    # the measured envelope: stall 10.5 m/s (sim/aircraft/quadplane/README.md)
    return FwAirspeedParams(fw_airspd_stall=10.5, fw_airspd_min=12.5, fw_airspd_trim=15.0, fw_airspd_max=22.0)


def _default_tecs() -> TecsParams:
    # FW_THR_TRIM = the measured level-flight pusher at 15 m/s; climb/sink from the measured envelope
    return TecsParams(airspeed=_fw_airspeed(), fw_thr_trim=0.62, fw_t_clmb_max=4.0)


def _default_fw_attitude() -> FwAttitudeParams:
    # FW_PSP_OFF = the measured angle of attack of level flight at trim
    return FwAttitudeParams(airspeed=_fw_airspeed(), fw_psp_off=3.4)


def _default_mc_position() -> McPositionParams:
    return McPositionParams(mpc_thr_hover=0.68)  # measured hover collective


@dataclass(frozen=True)
class VehicleParams:
    """The firmware's parameter set: the autopilot laws' sets with our airframe's measured values (as a
    PX4 airframe file overrides defaults), plus the firmware's own (PX4 names in lower case)."""

    tecs: TecsParams = field(default_factory=_default_tecs)
    fw_attitude: FwAttitudeParams = field(default_factory=_default_fw_attitude)
    lateral: LateralParams = field(default_factory=LateralParams)
    mc_position: McPositionParams = field(default_factory=_default_mc_position)
    mc_attitude: McAttitudeParams = field(default_factory=McAttitudeParams)
    vtol: VtolParams = field(default_factory=VtolParams)
    com_of_loss_t: float = 1.0  # COM_OF_LOSS_T [s] offboard setpoint timeout
    com_obl_rc_act: FailsafeAction = FailsafeAction.RTL  # COM_OBL_RC_ACT: what the timeout does
    of_stream_min_t: float = 0.5  # [s] stream age needed to enter OFFBOARD (no PX4 counterpart)
    com_disarm_land: float = 2.0  # COM_DISARM_LAND [s] auto-disarm after touchdown
    mis_takeoff_alt: float = 80.0  # MIS_TAKEOFF_ALT [m] above home when takeoff() gets none
    nav_loiter_rad: float = 80.0  # NAV_LOITER_RAD [m] FW loiter radius, clockwise
    rtl_return_alt: float = 60.0  # RTL_RETURN_ALT [m] above home: RTL climbs to this at least
    mpc_land_speed: float = 0.7  # MPC_LAND_SPEED [m/s]
    loiter_k: float = 0.03  # [1/m] loiter vector-field convergence gain (no PX4 counterpart)
    trans_pitch: float = 5.0  # [deg] pitch reached as the lift rotors blend out (no PX4 counterpart)
    idle_thr: float = 0.05  # [0-1] lift-rotor idle when armed on the ground

    def __post_init__(self) -> None:
        kinds = {"tecs": TecsParams, "fw_attitude": FwAttitudeParams, "lateral": LateralParams,
                 "mc_position": McPositionParams, "mc_attitude": McAttitudeParams, "vtol": VtolParams,
                 "com_obl_rc_act": FailsafeAction}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in kinds:
                if not isinstance(v, kinds[f.name]):
                    raise VehicleParamError(f"VehicleParams.{f.name} must be {kinds[f.name].__name__}, "
                                            f"got {type(v).__name__}")
                continue
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise VehicleParamError(f"VehicleParams.{f.name} must be a finite number, got {v!r}")
            if f.name in ("trans_pitch",):
                if not -20.0 <= v <= 20.0:
                    raise VehicleParamError(f"VehicleParams.{f.name} must be within [-20, 20], got {v!r}")
            elif f.name in ("idle_thr",):
                if not 0.0 <= v <= 0.3:
                    raise VehicleParamError(f"VehicleParams.{f.name} must be within [0, 0.3], got {v!r}")
            elif v <= 0.0:
                raise VehicleParamError(f"VehicleParams.{f.name} must be > 0, got {v!r}")


def loiter_roll(north: float, east: float, v_north: float, v_east: float, center: tuple[float, float],
                radius: float, k: float, k_psi: float, roll_lim: float) -> float:
    """Roll setpoint (rad) that flies a clockwise circle (seen from above) about ``center`` (NED m).

    The desired course is the circle's tangent turned toward the circle by ``atan(k·(r − R))`` (a
    circular vector field: far away it points at the centre, so the same law flies home); the roll is
    (37) on the course error plus the circle's coordinated-turn feed-forward ``V²/R``, which fades
    out away from the circle. Courses come from the ground velocity, so wind is handled.
    """
    dn, de = north - center[0], east - center[1]
    r = math.hypot(dn, de)
    vg = math.hypot(v_north, v_east)
    if r < 1e-6 or vg < 1.0:
        return 0.0
    err = r - radius
    course_t = math.atan2(dn, -de)  # clockwise tangent (-de, dn)/r, as atan2(east, north)
    course_d = course_t + math.atan(k * err)
    fade = max(0.0, 1.0 - abs(err) / radius)
    turn_rate = vg / radius * fade + k_psi * wrap_pi(course_d - math.atan2(v_east, v_north))
    phi = math.atan(vg * turn_rate / G)
    return max(-roll_lim, min(roll_lim, phi))


# inner-loop phases (plain ints: compared every attitude step)
_OFF, _IDLE, _MC, _FW, _TRANS = 0, 1, 2, 3, 4
_ZERO4 = (0.0, 0.0, 0.0, 0.0)
_MAX_EVENTS = 10_000


def _is_real(x: object) -> bool:
    """A real number (Python or numpy), not a bool."""
    return type(x) is float or (isinstance(x, numbers.Real) and not isinstance(x, bool))


@overload
def _finite_tuple(name: str, value: Iterable[object], n: Literal[3]) -> Vec3: ...
@overload
def _finite_tuple(name: str, value: Iterable[object], n: Literal[4]) -> Quat: ...
def _finite_tuple(name: str, value: Iterable[object], n: int) -> tuple[float, ...]:
    """``value`` as ``n`` finite floats (the length is checked, so the overloads' tuples hold)."""
    if isinstance(value, str | bytes):
        raise SetpointError(f"{name} must be a sequence of {n} numbers, got {type(value).__name__}")
    try:
        items = tuple(value)
    except TypeError:
        raise SetpointError(f"{name} must be a sequence of {n} numbers, got {type(value).__name__}") from None
    if len(items) != n:
        raise SetpointError(f"{name} must hold {n} values, got {len(items)}")
    out = []
    for i, x in enumerate(items):
        # `not _is_real(x)` spelled out, so that the type checker narrows x to a real number
        if type(x) is not float and (isinstance(x, bool) or not isinstance(x, numbers.Real)):
            raise SetpointError(f"{name}[{i}] must be a number, got {type(x).__name__}")
        if not math.isfinite(x):
            raise SetpointError(f"{name}[{i}] must be finite, got {x!r}")
        out.append(float(x))
    return tuple(out)


class Vehicle:
    """One simulated VTOL: the aircraft, its inner loops and its firmware logic.

    The vehicle starts DISARMED if its aircraft rests on the ground; in the air it starts armed in
    HOLD, as a fixed-wing (loitering) if its airspeed is at least VT_ARSP_TRANS, else hovering.
    Commands return a :class:`CommandAck` and never stop the simulation; bad setpoints raise
    :class:`~sim.errors.SetpointError` and are not used.
    """

    def __init__(self, aircraft: Aircraft, ltp: LocalTangentPlane, *, params: VehicleParams | None = None,
                 attitude_div: int = 2, position_div: int = 5) -> None:
        if not isinstance(aircraft, Aircraft):
            raise TypeError(f"aircraft must be an Aircraft, got {type(aircraft).__name__}")
        if not isinstance(ltp, LocalTangentPlane):
            raise TypeError(f"ltp must be a LocalTangentPlane, got {type(ltp).__name__}")
        self.params = p = params if params is not None else VehicleParams()
        if not isinstance(p, VehicleParams):
            raise VehicleParamError(f"params must be VehicleParams, got {type(p).__name__}")
        for name, div in (("attitude_div", attitude_div), ("position_div", position_div)):
            if isinstance(div, bool) or not isinstance(div, int) or div < 1:
                raise VehicleParamError(f"{name} must be an int >= 1, got {div!r}")
        self._ac = aircraft
        self._ltp = ltp
        self._dt = aircraft.dt
        self._att_div, self._pos_div = attitude_div, position_div
        self._dt_att, self._dt_pos = attitude_div * self._dt, position_div * self._dt
        self._mcp = McPositionControl(p.mc_position)
        self._mca = McAttitudeControl(p.mc_attitude)
        self._fwa = FwAttitudeControl(p.fw_attitude)
        self._tecs = Tecs(p.tecs)
        self._psp_off = math.radians(p.fw_attitude.fw_psp_off)
        self._roll_lim = math.radians(p.lateral.fw_r_lim)
        self._trans_pitch = math.radians(p.trans_pitch)
        self._v_trim = p.tecs.airspeed.fw_airspd_trim
        self._events: deque[VehicleEvent] = deque(maxlen=_MAX_EVENTS)

        s = aircraft.state()
        self._t0 = s.time_s
        self._k = 0
        self._s = s
        self._pos = self._ned(s)
        self._home = self._pos
        self._ground_d = self._pos[2] + s.alt_agl_m  # down of the terrain under home
        self._on_ground = s.on_ground
        airborne_fw = not s.on_ground and s.airspeed_m_s >= p.vtol.vt_arsp_trans
        self._vtol = VtolTransition(p.vtol, VtolState.FW if airborne_fw else VtolState.MC)
        self._vstate = self._vtol.state
        self._want_fw = airborne_fw
        self._armed = not s.on_ground
        self._mode = Mode.HOLD if self._armed else Mode.DISARMED
        # held loop outputs
        self._phase = -1
        self._mc_sp = (0.0, 0.0, 0.0, 0.0)  # roll, pitch, yaw, collective
        self._fw_sp = (0.0, 0.0)  # roll, pitch (FW_PSP_OFF is added by the attitude loop)
        self._pusher = 0.0
        self._mc_w = 1.0
        self._tecs_on = False
        # targets
        self._hold_pos = self._pos
        self._hold_yaw = wrap_pi(s.euler_rad[2])
        self._takeoff_d = self._pos[2]
        self._loiter_c = (self._pos[0], self._pos[1])
        self._loiter_alt = -self._pos[2]
        self._trans_d = self._pos[2]
        self._trans_yaw = self._hold_yaw
        self._land_t: float | None = None
        # offboard setpoints: attitude (roll, pitch, yaw, thrust) and position/velocity
        self._sp_att: tuple[float, float, float, float] | None = None
        self._sp_pv: tuple[Vec3 | None, Vec3 | None, float | None] | None = None
        self._att_last = self._pv_last = -math.inf
        self._att_start = self._pv_start = -math.inf
        self._pv_latest = False  # the most recent setpoint was position/velocity
        if airborne_fw:
            self._start_loiter(self._pos, (s.vel_ned_m_s[0], s.vel_ned_m_s[1]), -self._pos[2])
        self._event(f"start: {self._mode.name}, {self._vstate.name}")

    # ----------------------------------------------------------------- time and stepping
    @property
    def aircraft(self) -> Aircraft:
        return self._ac

    @property
    def time_s(self) -> float:
        """Time since this vehicle's start (s), counted in physics steps."""
        return self._k * self._dt

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def vtol_state(self) -> VtolState:
        return self._vstate

    @property
    def position_ned(self) -> Vec3:
        """CG position (NED, m) as of the last outer-loop run (at most ``position_div`` steps old)."""
        return self._pos

    @property
    def home_ned(self) -> Vec3:
        return self._home

    @property
    def events(self) -> tuple[VehicleEvent, ...]:
        return tuple(self._events)

    def step(self) -> None:
        """Advance one physics step, running the loops that are due first."""
        k = self._k
        try:
            if k % self._pos_div == 0:
                self._s = s = self._ac.state()
                self._outer(s)
            if k % self._att_div == 0:
                self._inner(*self._ac.attitude_rates())
        except NonFiniteError as exc:  # setpoints are checked on receipt: this is the aircraft state
            raise SimDivergedError(f"{self._ac.name} at t = {self.time_s:.3f} s: the flight dynamics gave a "
                                   f"non-finite state ({exc}); the vehicle cannot be flown on") from exc
        self._ac.step()
        self._k = k + 1

    # ----------------------------------------------------------------- state out
    def state(self) -> VehicleState:
        s = self._ac.state()
        roll, pitch, yaw = s.euler_rad
        c = self._ac.controls()
        thr = c[7] if self._vstate is VtolState.FW else 0.25 * (c[3] + c[4] + c[5] + c[6])
        return VehicleState(
            time_s=self.time_s, position_ned_m=self._ned(s), velocity_ned_m_s=s.vel_ned_m_s,
            quat_wxyz=s.quat_wxyz, euler_rad=(roll, pitch, wrap_pi(yaw)), rates_body_rad_s=s.rates_body_rad_s,
            airspeed_m_s=s.airspeed_m_s, lat_deg=s.lat_deg, lon_deg=s.lon_deg, alt_msl_m=s.alt_msl_m,
            alt_agl_m=s.alt_agl_m, accel_body_m_s2=s.accel_body_m_s2, vtol_state=self._vstate,
            landed_state=self._landed_state(s.on_ground), mode=self._mode, armed=self._armed, throttle=thr)

    def _landed_state(self, on_ground: bool) -> LandedState:
        if self._armed and self._mode is Mode.TAKEOFF:
            return LandedState.TAKEOFF
        if self._armed and self._mode is Mode.LAND and not on_ground:
            return LandedState.LANDING
        return LandedState.ON_GROUND if on_ground else LandedState.IN_AIR

    def _ned(self, s: AircraftState) -> Vec3:
        n, e, d = self._ltp.to_ned(s.lat_deg, s.lon_deg, s.alt_msl_m)
        return (n, e, d)

    # ----------------------------------------------------------------- commands
    def arm(self) -> CommandAck:
        if self._armed:
            return self._ack("arm", Result.ACCEPTED, "already armed")
        if not self._on_ground:
            return self._ack("arm", Result.DENIED, "not on the ground")
        self._armed = True
        self._mcp.reset()
        self._mca.reset()
        self._hold_pos = self._pos
        self._hold_yaw = wrap_pi(self._s.euler_rad[2])
        self._set_mode(Mode.HOLD, "armed")
        return self._ack("arm", Result.ACCEPTED)

    def disarm(self, force: bool = False) -> CommandAck:
        """Disarm on the ground; in the air only with ``force`` (the aircraft then falls)."""
        if not isinstance(force, bool):
            return self._ack("disarm", Result.DENIED, f"force must be a bool, got {force!r}")
        if not self._armed:
            return self._ack("disarm", Result.ACCEPTED, "already disarmed")
        if not self._on_ground and not force:
            return self._ack("disarm", Result.DENIED, "in the air (use force=True to stop the motors)")
        self._disarm("disarm command" + (" (forced)" if force else ""))
        return self._ack("disarm", Result.ACCEPTED)

    def takeoff(self, altitude_m: float | None = None) -> CommandAck:
        """Multicopter climb to ``altitude_m`` above home (MIS_TAKEOFF_ALT if None), then HOLD."""
        alt = self.params.mis_takeoff_alt if altitude_m is None else altitude_m
        if not _is_real(alt) or not math.isfinite(alt) or alt <= 0:
            return self._ack("takeoff", Result.DENIED, f"altitude must be a finite number > 0, got {alt!r}")
        if not self._armed:
            return self._ack("takeoff", Result.DENIED, "disarmed: arm first")
        if self._vstate is not VtolState.MC:
            return self._ack("takeoff", Result.DENIED, f"VTOL state {self._vstate.name}: takeoff needs MC")
        if self._mode in (Mode.TRANSITION, Mode.LAND, Mode.RTL):
            return self._ack("takeoff", Result.DENIED, f"not in {self._mode.name}")
        self._takeoff_d = self._ground_d - float(alt)
        self._hold_pos = (self._home[0], self._home[1], self._takeoff_d) if self._on_ground else \
            (self._pos[0], self._pos[1], self._takeoff_d)
        self._set_mode(Mode.TAKEOFF, f"takeoff to {alt:g} m")
        return self._ack("takeoff", Result.ACCEPTED)

    def transition(self, to_fw: bool) -> CommandAck:
        """Front (``to_fw=True``) or back transition, from HOLD in the air (as DO_VTOL_TRANSITION)."""
        name = "transition_to_fw" if to_fw else "transition_to_mc"
        if not isinstance(to_fw, bool):
            return self._ack("transition", Result.DENIED, f"to_fw must be a bool, got {to_fw!r}")
        vs = self._vstate
        if not self._armed:
            return self._ack(name, Result.DENIED, "disarmed")
        if self._on_ground:
            return self._ack(name, Result.DENIED, "landed: take off first")
        if to_fw:
            if vs is VtolState.FW or vs is VtolState.TRANSITION_TO_FW:
                return self._ack(name, Result.ACCEPTED, f"already {vs.name}")
            if vs is VtolState.TRANSITION_TO_MC:
                return self._ack(name, Result.TEMPORARILY_REJECTED, "back transition in progress")
        else:
            if vs is VtolState.MC or vs is VtolState.TRANSITION_TO_MC:
                return self._ack(name, Result.ACCEPTED, f"already {vs.name}")
            if vs is VtolState.TRANSITION_TO_FW:  # abort the front transition
                self._want_fw = False
                self._event("front transition aborted by command")
                return self._ack(name, Result.ACCEPTED, "front transition aborted")
        if self._mode is Mode.TAKEOFF:
            return self._ack(name, Result.DENIED, "takeoff climb in progress")
        if self._mode is not Mode.HOLD:
            return self._ack(name, Result.DENIED, f"in {self._mode.name}: switch to HOLD first")
        self._want_fw = to_fw
        self._trans_d = self._pos[2] if vs is VtolState.MC else -self._loiter_alt
        self._trans_yaw = wrap_pi(self._s.euler_rad[2])
        self._set_mode(Mode.TRANSITION, "front transition" if to_fw else "back transition")
        return self._ack(name, Result.ACCEPTED)

    def set_mode(self, mode: Mode) -> CommandAck:
        """Switch to HOLD, OFFBOARD, RTL or LAND (TAKEOFF and TRANSITION have their own commands)."""
        if not isinstance(mode, Mode):
            return self._ack("set_mode", Result.DENIED, f"mode must be a Mode, got {mode!r}")
        cmd = f"set_mode({mode.name})"
        if mode is Mode.DISARMED:
            return self._ack(cmd, Result.DENIED, "use disarm()")
        if mode is Mode.TAKEOFF:
            return self._ack(cmd, Result.DENIED, "use takeoff()")
        if mode is Mode.TRANSITION:
            return self._ack(cmd, Result.DENIED, "use transition()")
        if not self._armed:
            return self._ack(cmd, Result.DENIED, "disarmed: arm first")
        if mode is self._mode:
            return self._ack(cmd, Result.ACCEPTED, "already in this mode")
        if self._mode is Mode.TRANSITION:
            return self._ack(cmd, Result.TEMPORARILY_REJECTED, "transition in progress")
        if mode is Mode.OFFBOARD:
            reason = self._offboard_refusal()
            if reason:
                return self._ack(cmd, Result.DENIED, reason)
            self._hold_yaw = wrap_pi(self._s.euler_rad[2])
        elif mode is Mode.RTL:
            if self._on_ground:
                return self._ack(cmd, Result.DENIED, "landed")
            self._start_rtl()
        elif mode is Mode.HOLD:
            self._start_hold()
        elif mode is Mode.LAND:
            if self._on_ground:
                return self._ack(cmd, Result.DENIED, "landed")
            self._start_land()
        self._set_mode(mode, "commanded")
        return self._ack(cmd, Result.ACCEPTED)

    def _offboard_refusal(self) -> str:
        t = self.time_s
        need = self.params.of_stream_min_t
        last, start = self._followed_stream()
        if t - last > self.params.com_of_loss_t:
            kinds = "attitude" if self._vstate is VtolState.FW else "position/velocity or attitude"
            return f"no offboard setpoint stream ({kinds} setpoints needed)"
        if t - start < need:
            return f"offboard setpoint stream younger than {need:g} s"
        return ""

    def _followed_stream(self) -> tuple[float, float]:
        """(last receipt, start of the unbroken stream) of the setpoints the current flight follows:
        attitude in fixed-wing flight (PX4 ignores velocity-only setpoints there), any in MC."""
        if self._vstate is VtolState.FW or not self._pv_latest:
            if self._vstate is VtolState.FW or self._att_last >= self._pv_last:
                return self._att_last, self._att_start
        return self._pv_last, self._pv_start

    # ----------------------------------------------------------------- setpoints
    def set_attitude_target(self, q_wxyz: Quat, thrust: float) -> None:
        """SET_ATTITUDE_TARGET: attitude (Hamilton, body → NED, w first) + normalized thrust [0, 1].

        In FW flight roll and pitch are flown (yaw follows from the coordinated turn) and thrust is
        the pusher; in MC flight the attitude is flown with thrust as the lift-rotor collective.
        """
        q = _finite_tuple("q_wxyz", q_wxyz, 4)
        norm = math.sqrt(sum(x * x for x in q))
        if abs(norm - 1.0) > 1e-3:
            raise SetpointError(f"q_wxyz must be a unit quaternion, got norm {norm:.6g}")
        if not _is_real(thrust) or not 0.0 <= thrust <= 1.0:
            raise SetpointError(f"thrust must be a finite number within [0, 1], got {thrust!r}")
        roll, pitch, yaw = quat_to_euler(q)
        t = self.time_s
        if t - self._att_last > self.params.com_of_loss_t:
            self._att_start = t
        self._att_last = t
        self._sp_att = (roll, pitch, yaw, float(thrust))
        self._pv_latest = False

    def set_position_target(self, position_ned: Vec3 | None = None, velocity_ned: Vec3 | None = None,
                            yaw: float | None = None) -> None:
        """SET_POSITION_TARGET_LOCAL_NED for MC flight: position and/or velocity (NED, m, m/s) and an
        optional yaw (rad; None keeps the yaw held on entering OFFBOARD). With velocity only the
        position is not held (pure velocity control); with both the velocity is a feed-forward."""
        if position_ned is None and velocity_ned is None:
            raise SetpointError("a position target needs position_ned and/or velocity_ned")
        pos = None if position_ned is None else _finite_tuple("position_ned", position_ned, 3)
        vel = None if velocity_ned is None else _finite_tuple("velocity_ned", velocity_ned, 3)
        if yaw is not None and (not _is_real(yaw) or not math.isfinite(yaw)):
            raise SetpointError(f"yaw must be a finite number or None, got {yaw!r}")
        t = self.time_s
        if t - self._pv_last > self.params.com_of_loss_t:
            self._pv_start = t
        self._pv_last = t
        self._sp_pv = (pos, vel, None if yaw is None else float(yaw))
        self._pv_latest = True

    # ----------------------------------------------------------------- mode helpers
    def _event(self, text: str) -> None:
        self._events.append(VehicleEvent(self.time_s, text))

    def _ack(self, command: str, result: Result, reason: str = "") -> CommandAck:
        ack = CommandAck(command, result, reason)
        if result is not Result.ACCEPTED or reason:
            self._event(f"{command}: {result.name}" + (f" ({reason})" if reason else ""))
        return ack

    def _set_mode(self, mode: Mode, why: str) -> None:
        if mode is not self._mode:
            self._event(f"mode {self._mode.name} -> {mode.name}: {why}")
            self._mode = mode

    def _disarm(self, why: str) -> None:
        self._armed = False
        self._want_fw = False
        self._vtol.reset()  # an armed-again vehicle starts as MC on the ground
        self._vstate = VtolState.MC
        self._land_t = None
        self._set_mode(Mode.DISARMED, why)

    def _start_hold(self) -> None:
        s = self._s
        if self._vstate is VtolState.FW:
            self._start_loiter(self._pos, (s.vel_ned_m_s[0], s.vel_ned_m_s[1]), -self._pos[2])
        else:
            self._hold_pos = self._pos
            self._hold_yaw = wrap_pi(s.euler_rad[2])

    def _start_loiter(self, pos: Vec3, v_ne: tuple[float, float], alt: float) -> None:
        """Loiter clockwise with the circle tangent to the current course (centre to the right)."""
        course = math.atan2(v_ne[1], v_ne[0]) if math.hypot(*v_ne) > 1.0 else self._s.euler_rad[2]
        r = self.params.nav_loiter_rad
        self._loiter_c = (pos[0] - r * math.sin(course), pos[1] + r * math.cos(course))
        self._loiter_alt = alt

    def _start_rtl(self) -> None:
        home_alt = -self._ground_d + self.params.rtl_return_alt
        alt = max(-self._pos[2], home_alt)
        if self._vstate is VtolState.FW:
            self._loiter_c = (self._home[0], self._home[1])
            self._loiter_alt = alt
        else:
            self._hold_pos = (self._pos[0], self._pos[1], -alt)
            self._hold_yaw = wrap_pi(self._s.euler_rad[2])

    def _start_land(self) -> None:
        self._want_fw = False  # FW: back transition first
        self._land_t = None
        self._hold_pos = self._pos
        self._hold_yaw = wrap_pi(self._s.euler_rad[2])
        if self._vstate is not VtolState.MC:
            self._trans_d = self._pos[2]
            self._trans_yaw = self._hold_yaw

    def _failsafe(self, why: str) -> None:
        act = self.params.com_obl_rc_act
        self._event(f"failsafe: {why} -> {act.name}")
        if act is FailsafeAction.RTL and not self._on_ground:
            self._start_rtl()
            self._set_mode(Mode.RTL, "failsafe")
        elif act is FailsafeAction.LAND and not self._on_ground:
            self._start_land()
            self._set_mode(Mode.LAND, "failsafe")
        else:
            self._start_hold()
            self._set_mode(Mode.HOLD, "failsafe")

    # ----------------------------------------------------------------- outer loop (position rate)
    def _outer(self, s: AircraftState) -> None:
        t = self._k * self._dt
        dt = self._dt_pos
        p = self.params
        self._pos = pos = self._ned(s)
        vel = s.vel_ned_m_s
        self._on_ground = on_ground = s.on_ground
        if not self._armed:
            self._set_phase(_OFF)
            return

        if self._mode is Mode.OFFBOARD:
            last, _ = self._followed_stream()
            if t - last > p.com_of_loss_t:
                self._failsafe(f"no offboard setpoint for {t - last:.2f} s")

        vs = self._vstate
        # the transition stepper is a no-op in steady MC/FW flight with no change requested
        if (vs is VtolState.MC and self._want_fw) or (vs is VtolState.FW and not self._want_fw) or (
                vs is not VtolState.MC and vs is not VtolState.FW):
            vt = self._vtol.step(dt, s.airspeed_m_s, self._want_fw)
            self._vstate = vs = vt.state
            self._mc_w, trans_pusher = vt.mc_weight, vt.pusher_throttle or 0.0
            if vt.event is not VtolEvent.NONE:
                self._vtol_event(vt.event, s)
                vs = self._vstate
        mode = self._mode

        if vs is VtolState.FW:
            self._fw_outer(s, pos, vel, dt)
            return
        if vs is not VtolState.MC:  # transitions: lift rotors hold the altitude, weighted
            self._trans_outer(pos, vel, dt, self._mc_w, trans_pusher)
            return

        self._tecs_on = False
        self._pusher = 0.0
        if on_ground and mode in (Mode.HOLD, Mode.LAND, Mode.RTL):
            self._set_phase(_IDLE)
            if mode is not Mode.HOLD or self._land_t is not None:
                self._land_t = t if self._land_t is None else self._land_t
                if t - self._land_t >= p.com_disarm_land:
                    self._disarm("landed")
            return
        self._land_t = None
        sp, ff, yaw, takeoff = self._hold_pos, (0.0, 0.0, 0.0), self._hold_yaw, False
        if mode is Mode.TAKEOFF:
            takeoff = True
            if abs(pos[2] - self._takeoff_d) < 0.5:
                self._set_mode(Mode.HOLD, "takeoff altitude reached")
        elif mode is Mode.OFFBOARD:
            if self._pv_latest and self._sp_pv is not None:
                psp, vsp, ysp = self._sp_pv
                sp = psp if psp is not None else pos
                ff = vsp if vsp is not None else ff
                yaw = ysp if ysp is not None else yaw
            elif self._sp_att is not None:
                self._mc_sp = self._sp_att
                self._set_phase(_MC)
                return
        elif mode is Mode.RTL:
            home = self._home
            if abs(pos[2] - sp[2]) < 1.0:
                self._hold_pos = sp = (home[0], home[1], sp[2])
            if math.hypot(pos[0] - home[0], pos[1] - home[1]) < 1.0:
                self._start_land()
                self._set_mode(Mode.LAND, "home reached")
        elif mode is Mode.LAND:
            sp = (sp[0], sp[1], pos[2])
            ff = (0.0, 0.0, p.mpc_land_speed)
        out = self._mcp.step(dt, position=pos, velocity=vel, position_sp=sp, yaw_sp=yaw, velocity_ff=ff,
                             takeoff=takeoff)
        self._mc_sp = (out.roll, out.pitch, out.yaw, out.thrust)
        self._set_phase(_MC)

    def _fw_outer(self, s: AircraftState, pos: Vec3, vel: Vec3, dt: float) -> None:
        if self._mode is Mode.OFFBOARD and self._sp_att is not None:
            roll, pitch, _, thrust = self._sp_att
            self._fw_sp = (roll, pitch)
            self._pusher = thrust
            self._tecs_on = False
        else:  # HOLD / RTL: loiter (RTL about home)
            p = self.params
            if not self._tecs_on:
                self._tecs.reset()
                self._tecs_on = True
            roll_sp = loiter_roll(pos[0], pos[1], vel[0], vel[1], self._loiter_c, p.nav_loiter_rad,
                                  p.loiter_k, p.lateral.k_psi, self._roll_lim)
            out = self._tecs.step(dt, altitude=-pos[2], height_rate=-vel[2], airspeed=s.airspeed_m_s,
                                  airspeed_sp=self._v_trim, altitude_sp=self._loiter_alt, roll=s.euler_rad[0])
            self._fw_sp = (roll_sp, out.pitch_sp)
            self._pusher = out.throttle_sp
        self._set_phase(_FW)

    def _trans_outer(self, pos: Vec3, vel: Vec3, dt: float, w: float, pusher: float) -> None:
        # the MC position loop's vertical demand gives the collective, scaled by the blend weight as
        # the lift rotors hand over to the wing; roll level, pitch toward trans_pitch as they blend out
        out = self._mcp.step(dt, position=pos, velocity=vel, position_sp=(pos[0], pos[1], self._trans_d),
                             yaw_sp=self._trans_yaw)
        pitch = (1.0 - w) * self._trans_pitch
        self._mc_sp = (0.0, pitch, self._trans_yaw, -out.thrust_vector[2])
        self._fw_sp = (0.0, pitch - self._psp_off)
        self._pusher = pusher
        self._tecs_on = False
        self._set_phase(_TRANS)

    def _vtol_event(self, ev: VtolEvent, s: AircraftState) -> None:
        self._event(f"VTOL {ev.name.lower()}")
        if ev is VtolEvent.FW_REACHED:
            if self._mode is Mode.TRANSITION:
                self._start_loiter(self._pos, (s.vel_ned_m_s[0], s.vel_ned_m_s[1]), -self._trans_d)
                self._set_mode(Mode.HOLD, "front transition done")
        elif ev in (VtolEvent.MC_REACHED, VtolEvent.TIMED_OUT, VtolEvent.ABORTED):
            self._want_fw = False
            self._mcp.reset()
            self._hold_pos = (self._pos[0], self._pos[1], self._trans_d)
            self._hold_yaw = wrap_pi(s.euler_rad[2])
            if self._mode is Mode.TRANSITION:
                self._set_mode(Mode.HOLD, f"transition ended ({ev.name.lower()})")

    def _set_phase(self, phase: int) -> None:
        if phase == self._phase:
            return
        prev, self._phase = self._phase, phase
        if phase in (_MC, _TRANS) and prev not in (_MC, _TRANS):
            self._mca.reset()
            if prev != _FW:
                self._mcp.reset()
        if phase in (_FW, _TRANS) and prev not in (_FW, _TRANS):
            self._fwa.reset()
        if phase == _OFF:
            self._ac.set_controls(0.0, 0.0, 0.0, _ZERO4, 0.0)
        elif phase == _IDLE:
            i = self.params.idle_thr
            self._mcp.reset()
            self._ac.set_controls(0.0, 0.0, 0.0, (i, i, i, i), 0.0)

    # ----------------------------------------------------------------- inner loop (attitude rate)
    def _inner(self, roll: float, pitch: float, yaw: float, p: float, q: float, r: float,
               airspeed: float) -> None:
        ph = self._phase
        if ph == _FW:
            r_sp, p_sp = self._fw_sp
            f = self._fwa.step(self._dt_att, roll_sp=r_sp, pitch_sp=p_sp, roll=roll, pitch=pitch,
                               rates=(p, q, r), airspeed=airspeed)
            self._ac.set_controls(f.aileron, f.elevator, f.rudder, _ZERO4, self._pusher)
        elif ph == _MC:
            r_sp, p_sp, y_sp, thr = self._mc_sp
            a = self._mca.step(self._dt_att, roll_sp=r_sp, pitch_sp=p_sp, yaw_sp=y_sp, thrust=thr, roll=roll,
                               pitch=pitch, yaw=yaw, rates=(p, q, r))
            self._ac.set_controls(0.0, 0.0, 0.0, a.motors, self._pusher)
        elif ph == _TRANS:
            rates = (p, q, r)
            r_sp, p_sp, y_sp, thr = self._mc_sp
            w = self._mc_w
            a = self._mca.step(self._dt_att, roll_sp=r_sp, pitch_sp=p_sp, yaw_sp=y_sp, thrust=thr, roll=roll,
                               pitch=pitch, yaw=yaw, rates=rates)
            tq = a.torque
            motors = mix_quad_x(w * thr, w * tq[0], w * tq[1], w * tq[2])
            fr, fp = self._fw_sp
            f = self._fwa.step(self._dt_att, roll_sp=fr, pitch_sp=fp, roll=roll, pitch=pitch, rates=rates,
                               airspeed=airspeed)
            self._ac.set_controls(f.aileron, f.elevator, f.rudder, motors, self._pusher)

    def __repr__(self) -> str:
        return (f"Vehicle(t={self.time_s:.3f}, mode={self._mode.name}, vtol={self._vstate.name}, "
                f"armed={self._armed})")
