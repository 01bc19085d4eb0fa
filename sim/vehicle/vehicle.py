"""One simulated vehicle: an :class:`~sim.aircraft.Aircraft` flown by the parts PX4 splits its
firmware into — the commander (state), the navigator (setpoints of the automatic modes) and the
controllers (from ``autopilot/``) — plus the offboard setpoints it receives.

Loop rates (PX4-like, all integer divisors of the physics rate): the attitude/rate loops run every
``attitude_div`` physics steps; the outer loops (multicopter position, TECS, loiter navigation, the
VTOL transition state machine, mode logic and failsafes) every ``position_div`` steps. Between two
runs of a loop its outputs are held, as in a firmware.
"""

from __future__ import annotations

from autopilot import LocalTangentPlane, NonFiniteError, VtolEvent, wrap_pi
from autopilot.modes import Mode, Result, VtolState
from sim.aircraft import Aircraft, AircraftState
from sim.errors import SimDivergedError, VehicleParamError
from sim.vehicle.commander import Commander
from sim.vehicle.controllers import Controllers
from sim.vehicle.estimator import VehicleWindEstimator
from sim.vehicle.navigator import Navigator
from sim.vehicle.offboard import OffboardSetpoints
from sim.vehicle.records import CommandAck, Quat, Vec3, VehicleEvent, VehicleParams, VehicleState

__all__ = ["Vehicle"]

_ZERO3 = (0.0, 0.0, 0.0)


class Vehicle:
    """One simulated VTOL: the aircraft, its controllers and its firmware logic.

    The vehicle starts DISARMED if its aircraft rests on the ground; in the air it starts armed in
    HOLD, as a fixed-wing (loitering) if its airspeed is at least VT_ARSP_TRANS, else hovering.
    Commands return a :class:`~sim.vehicle.records.CommandAck` and never stop the simulation; bad
    setpoints raise :class:`~sim.errors.SetpointError` and are not used.

    The parts are attributes, read-only by convention: ``commander``, ``navigator``,
    ``controllers``, ``offboard``.
    """

    def __init__(self, aircraft: Aircraft, ltp: LocalTangentPlane, *, params: VehicleParams | None = None,
                 attitude_div: int = 2, position_div: int = 5) -> None:
        if not isinstance(aircraft, Aircraft):
            raise TypeError(f"aircraft must be an Aircraft, got {type(aircraft).__name__}")
        if not isinstance(ltp, LocalTangentPlane):
            raise TypeError(f"ltp must be a LocalTangentPlane, got {type(ltp).__name__}")
        p = params if params is not None else VehicleParams()
        if not isinstance(p, VehicleParams):
            raise VehicleParamError(f"params must be VehicleParams, got {type(p).__name__}")
        for name, div in (("attitude_div", attitude_div), ("position_div", position_div)):
            if isinstance(div, bool) or not isinstance(div, int) or div < 1:
                raise VehicleParamError(f"{name} must be an int >= 1, got {div!r}")
        self._aircraft = aircraft
        self._ltp = ltp
        self._dt = aircraft.dt
        self._attitude_div, self._position_div = attitude_div, position_div
        self._dt_position = position_div * self._dt

        s = aircraft.state()
        self._steps = 0
        self._estimate = s  # the aircraft state as of the last outer-loop run
        self._pos = self._ned(s)
        airborne_fw = not s.on_ground and s.airspeed_m_s >= p.vtol.vt_arsp_trans
        self.offboard = OffboardSetpoints()
        self.commander = Commander(p, lambda: self.time_s, self.offboard, armed=not s.on_ground)
        self.navigator = Navigator(p, self._pos, s.alt_agl_m, s.euler_rad[2])
        self.controllers = Controllers(aircraft, p, VtolState.FW if airborne_fw else VtolState.MC,
                                       dt_attitude=attitude_div * self._dt)
        self._params = p
        self.wind_estimator = VehicleWindEstimator()  # from the sensed state, never the true wind
        if airborne_fw:
            self.navigator.start_loiter(self._pos, (s.vel_ned_m_s[0], s.vel_ned_m_s[1]), -self._pos[2],
                                        s.euler_rad[2])
        self.commander.event(f"start: {self.mode.name}, {self.vtol_state.name}")

    # ----------------------------------------------------------------- time, parameters, stepping
    @property
    def params(self) -> VehicleParams:
        """The parameter set; a new one reaches every part at once (as PARAM_SET does)."""
        return self._params

    @params.setter
    def params(self, params: VehicleParams) -> None:
        self._params = params
        self.commander.params = self.navigator.params = self.controllers.params = params

    @property
    def aircraft(self) -> Aircraft:
        return self._aircraft

    @property
    def time_s(self) -> float:
        """Time since this vehicle's start (s), counted in physics steps."""
        return self._steps * self._dt

    @property
    def mode(self) -> Mode:
        return self.commander.mode

    @property
    def armed(self) -> bool:
        return self.commander.armed

    @property
    def vtol_state(self) -> VtolState:
        return self.controllers.vtol_state

    @property
    def position_ned(self) -> Vec3:
        """CG position (NED, m) as of the last outer-loop run (at most ``position_div`` steps old)."""
        return self._pos

    @property
    def home_ned(self) -> Vec3:
        return self.navigator.home

    @property
    def events(self) -> tuple[VehicleEvent, ...]:
        return tuple(self.commander.events)

    @property
    def wind_estimate_ned(self) -> Vec3 | None:
        """The firmware's own wind estimate (NED, m/s; :mod:`sim.vehicle.estimator`, from the sensed
        state, not the air's truth); None without one (before its first fixed-wing sample, or 10 s after
        its last)."""
        return self.wind_estimator.wind_ned

    def step(self) -> None:
        """Advance one physics step, running the loops that are due first."""
        k = self._steps
        ac = self._aircraft
        try:
            if k % self._position_div == 0:
                self._estimate = s = ac.state()
                self.wind_estimator.step(self._dt_position, s, self.controllers.vtol_state)
                self._outer(s)
            if k % self._attitude_div == 0:
                self.controllers.inner(*ac.attitude_rates())
        except NonFiniteError as exc:  # setpoints are checked on receipt: this is the aircraft state
            raise SimDivergedError(f"{ac.name} at t = {self.time_s:.3f} s: the flight dynamics gave a "
                                   f"non-finite state ({exc}); the vehicle cannot be flown on") from exc
        ac.step()
        self._steps = k + 1

    # ----------------------------------------------------------------- state out
    def state(self) -> VehicleState:
        s = self._aircraft.state()
        roll, pitch, yaw = s.euler_rad
        c = self._aircraft.controls()
        vs = self.vtol_state
        thr = c[7] if vs is VtolState.FW else 0.25 * (c[3] + c[4] + c[5] + c[6])
        cmd = self.commander
        return VehicleState(
            time_s=self.time_s, position_ned_m=self._ned(s), velocity_ned_m_s=s.vel_ned_m_s,
            quat_wxyz=s.quat_wxyz, euler_rad=(roll, pitch, wrap_pi(yaw)), rates_body_rad_s=s.rates_body_rad_s,
            airspeed_m_s=s.airspeed_m_s, lat_deg=s.lat_deg, lon_deg=s.lon_deg, alt_msl_m=s.alt_msl_m,
            alt_agl_m=s.alt_agl_m, accel_body_m_s2=s.accel_body_m_s2, vtol_state=vs,
            landed_state=cmd.landed_state(s.on_ground), mode=cmd.mode, armed=cmd.armed, throttle=thr)

    def _ned(self, s: AircraftState) -> Vec3:
        n, e, d = self._ltp.to_ned(s.lat_deg, s.lon_deg, s.alt_msl_m)
        return (n, e, d)

    # ----------------------------------------------------------------- commands
    def arm_refusal(self) -> str:
        """Why :meth:`arm` would be refused now ("" if it would be accepted), judged on the state
        :meth:`arm` judges on (the last outer-loop estimate)."""
        return self.commander.arm_refusal(self._estimate.on_ground)

    def arm(self) -> CommandAck:
        cmd = self.commander
        ack = cmd.check_arm(self._estimate.on_ground)
        if ack is not None:
            return ack
        cmd.armed = True
        self.controllers.reset_mc()
        self.navigator.hold_here(self._pos, self._estimate.euler_rad[2])
        cmd.set_mode(Mode.HOLD, "armed")
        return cmd.ack("arm", Result.ACCEPTED)

    def disarm(self, force: bool = False) -> CommandAck:
        """Disarm on the ground; in the air only with ``force`` (the aircraft then falls)."""
        cmd = self.commander
        ack = cmd.check_disarm(force, self._estimate.on_ground)
        if ack is not None:
            return ack
        self._disarm("disarm command" + (" (forced)" if force else ""))
        return cmd.ack("disarm", Result.ACCEPTED)

    def takeoff(self, altitude_m: float | None = None) -> CommandAck:
        """Multicopter climb to ``altitude_m`` above home (MIS_TAKEOFF_ALT if None), then HOLD."""
        cmd = self.commander
        alt = self.params.mis_takeoff_alt if altitude_m is None else altitude_m
        ack = cmd.check_takeoff(alt, self.vtol_state)
        if ack is not None:
            return ack
        self.navigator.start_takeoff(alt, self._estimate.on_ground, self._pos)
        cmd.set_mode(Mode.TAKEOFF, f"takeoff to {alt:g} m")
        return cmd.ack("takeoff", Result.ACCEPTED)

    def transition(self, to_fw: bool) -> CommandAck:
        """Front (``to_fw=True``) or back transition, from HOLD in the air (as DO_VTOL_TRANSITION)."""
        cmd = self.commander
        vs = self.vtol_state
        ack = cmd.check_transition(to_fw, vs, self._estimate.on_ground)
        if ack is not None:
            return ack
        name = "transition_to_fw" if to_fw else "transition_to_mc"
        if not to_fw and vs is VtolState.TRANSITION_TO_FW:
            self.controllers.want_fw = False
            cmd.event("front transition aborted by command")
            return cmd.ack(name, Result.ACCEPTED, "front transition aborted")
        self.controllers.want_fw = to_fw
        self.navigator.start_transition(vs, self._pos, self._estimate.euler_rad[2])
        cmd.set_mode(Mode.TRANSITION, "front transition" if to_fw else "back transition")
        return cmd.ack(name, Result.ACCEPTED)

    def set_mode(self, mode: Mode) -> CommandAck:
        """Switch to HOLD, OFFBOARD, RTL or LAND (TAKEOFF and TRANSITION have their own commands)."""
        cmd = self.commander
        ack = cmd.check_set_mode(mode, self.time_s, self.vtol_state, self._estimate.on_ground)
        if ack is not None:
            return ack
        if mode is Mode.OFFBOARD:
            self.navigator.hold_yaw = wrap_pi(self._estimate.euler_rad[2])
        else:
            self._activate(mode)
        cmd.set_mode(mode, "commanded")
        return cmd.ack(f"set_mode({mode.name})", Result.ACCEPTED)

    # ----------------------------------------------------------------- setpoints
    def set_attitude_target(self, q_wxyz: Quat, thrust: float) -> None:
        """SET_ATTITUDE_TARGET: attitude (Hamilton, body → NED, w first) + normalized thrust [0, 1].

        In FW flight roll and pitch are flown (yaw follows from the coordinated turn) and thrust is
        the pusher; in MC flight the attitude is flown with thrust as the lift-rotor collective.
        """
        self.offboard.set_attitude_target(self.time_s, self.params.com_of_loss_t, q_wxyz, thrust)

    def set_position_target(self, position_ned: Vec3 | None = None, velocity_ned: Vec3 | None = None,
                            yaw: float | None = None) -> None:
        """SET_POSITION_TARGET_LOCAL_NED for MC flight: position and/or velocity (NED, m, m/s) and an
        optional yaw (rad; None keeps the yaw held on entering OFFBOARD). With velocity only the
        position is not held (pure velocity control); with both the velocity is a feed-forward."""
        self.offboard.set_position_target(self.time_s, self.params.com_of_loss_t, position_ned, velocity_ned,
                                          yaw)

    # ----------------------------------------------------------------- mode activations
    def _activate(self, mode: Mode) -> None:
        """Start the navigator's HOLD, RTL or LAND from here."""
        nav, vs, pos, yaw = self.navigator, self.vtol_state, self._pos, self._estimate.euler_rad[2]
        if mode is Mode.HOLD:
            nav.start_hold(vs, pos, self._estimate)
        elif mode is Mode.RTL:
            nav.start_rtl(vs, pos, yaw)
        elif mode is Mode.LAND:
            self.controllers.want_fw = False  # FW: back transition first
            self.commander.touchdown_s = None
            nav.start_land(vs, pos, yaw)

    def _disarm(self, why: str) -> None:
        self.controllers.reset_vtol()
        self.commander.disarm(why)

    # ----------------------------------------------------------------- outer loop (position rate)
    def _outer(self, s: AircraftState) -> None:
        t = self._steps * self._dt
        dt = self._dt_position
        cmd, nav, ctl = self.commander, self.navigator, self.controllers
        self._pos = pos = self._ned(s)
        vel = s.vel_ned_m_s
        on_ground = s.on_ground
        if not cmd.armed:
            ctl.off()
            return

        if cmd.mode is Mode.OFFBOARD:
            lost = cmd.offboard_lost(t, ctl.vtol_state)
            if lost:
                mode = cmd.failsafe(lost, on_ground)
                self._activate(mode)
                cmd.set_mode(mode, "failsafe")

        ev = ctl.step_transition(dt, s.airspeed_m_s)
        if ev is not VtolEvent.NONE:
            self._vtol_event(ev, s)
        vs = ctl.vtol_state
        mode = cmd.mode

        if vs is VtolState.FW:
            att = self.offboard.attitude
            if mode is Mode.OFFBOARD and att is not None:
                ctl.fly_fw_attitude(att[0], att[1], att[3])
            else:  # HOLD / RTL: loiter (RTL about home)
                ctl.fly_fw_altitude(dt, s, pos, vel, nav.loiter_roll(pos, vel), nav.loiter_alt)
            return
        if vs is not VtolState.MC:  # transitions: lift rotors hold the altitude, weighted
            ctl.fly_transition(dt, pos, vel, nav.transition_down, nav.transition_yaw)
            return

        if on_ground and mode in (Mode.HOLD, Mode.LAND, Mode.RTL):
            ctl.idle()
            if cmd.landed_long_enough(t):
                self._disarm("landed")
            return
        cmd.touchdown_s = None
        if mode is Mode.OFFBOARD:
            sp, ff, yaw, takeoff = nav.hold_position, _ZERO3, nav.hold_yaw, False
            ob = self.offboard
            if ob.position_latest and ob.position is not None:
                psp, vsp, ysp = ob.position
                sp = psp if psp is not None else pos
                ff = vsp if vsp is not None else ff
                yaw = ysp if ysp is not None else yaw
            elif ob.attitude is not None:
                ctl.fly_mc_attitude(ob.attitude)
                return
        else:
            sp, ff, yaw, takeoff, done, why = nav.mc_setpoint(mode, pos)
            if done is Mode.LAND:
                self._activate(Mode.LAND)
            if done is not None:
                cmd.set_mode(done, why)
            if not on_ground:  # PX4 weathervanes in the air, in the auto modes
                yaw = nav.weathervane(dt, ctl.mc_thrust_vector, s.euler_rad[2])
        ctl.fly_mc_position(dt, pos, vel, sp, yaw, ff, takeoff)

    def _vtol_event(self, ev: VtolEvent, s: AircraftState) -> None:
        cmd, nav = self.commander, self.navigator
        cmd.event(f"VTOL {ev.name.lower()}")
        if ev is VtolEvent.FW_REACHED:
            if cmd.mode is Mode.TRANSITION:
                nav.start_loiter(self._pos, (s.vel_ned_m_s[0], s.vel_ned_m_s[1]), -nav.transition_down,
                                 s.euler_rad[2])
                cmd.set_mode(Mode.HOLD, "front transition done")
        elif ev in (VtolEvent.MC_REACHED, VtolEvent.TIMED_OUT, VtolEvent.ABORTED):
            self.controllers.want_fw = False
            self.controllers.mc_position.reset()
            nav.transition_ended_in_mc(self._pos, s.euler_rad[2])
            if cmd.mode is Mode.TRANSITION:
                cmd.set_mode(Mode.HOLD, f"transition ended ({ev.name.lower()})")

    def __repr__(self) -> str:
        return (f"Vehicle(t={self.time_s:.3f}, mode={self.mode.name}, vtol={self.vtol_state.name}, "
                f"armed={self.armed})")
