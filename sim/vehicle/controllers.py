"""The controllers of a simulated vehicle, from ``autopilot/`` (PX4's ``mc_pos_control``,
``mc_att_control``, ``fw_att_control``, TECS and ``vtol_att_control``): each takes the setpoint
above it and the aircraft's state and sets the next one down, to the aircraft's controls. No
controller knows which mode asked for its setpoint.

The outer methods (``fly_*``, :meth:`Controllers.step_transition`) run at the position-loop rate and
hold their outputs; :meth:`Controllers.inner` runs the attitude/rate loops on them at the attitude
rate. Which loops run is the *phase*: off, idle on the ground, MC, FW or the transition blend.
"""

from __future__ import annotations

import math

from autopilot import (
    FwAttitudeControl,
    McAttitudeControl,
    McPositionControl,
    Tecs,
    VtolEvent,
    VtolTransition,
    mix_quad_x,
)
from autopilot.modes import VtolState
from sim.aircraft import Aircraft, AircraftState
from sim.vehicle.records import Vec3, VehicleParams

__all__ = ["PHASE_FW", "PHASE_IDLE", "PHASE_MC", "PHASE_OFF", "PHASE_TRANSITION", "Controllers"]

# phases (plain ints: compared every attitude step)
PHASE_OFF, PHASE_IDLE, PHASE_MC, PHASE_FW, PHASE_TRANSITION = 0, 1, 2, 3, 4
_ZERO4 = (0.0, 0.0, 0.0, 0.0)


class Controllers:
    """The control laws flying one aircraft, their held outputs and the VTOL transition state.

    ``dt_attitude`` is the period (s) of the inner loops (the outer ones are given theirs);
    ``vtol_state`` is the state the aircraft starts in (FW or MC).
    """

    def __init__(self, aircraft: Aircraft, params: VehicleParams, vtol_state: VtolState, *,
                 dt_attitude: float) -> None:
        p = params
        self.params = params
        self._aircraft = aircraft
        self._dt_att = dt_attitude
        self.mc_position = McPositionControl(p.mc_position)
        self.mc_attitude = McAttitudeControl(p.mc_attitude)
        self.fw_attitude = FwAttitudeControl(p.fw_attitude)
        self.tecs = Tecs(p.tecs)
        self._fw_pitch_offset = math.radians(p.fw_attitude.fw_psp_off)  # FW_PSP_OFF [rad]
        self._trans_pitch = math.radians(p.trans_pitch)
        self._v_trim = p.tecs.airspeed.fw_airspd_trim
        self._surface_gain = 0.0 if p.vtol.vt_elev_mc_lock else p.vtol.mc_surface_gain
        self.vtol = VtolTransition(p.vtol, vtol_state)
        self.vtol_state = self.vtol.state
        self.want_fw = vtol_state is VtolState.FW  # the transition target: fixed-wing flight
        # held loop outputs
        self.phase = -1
        self._mc_sp = (0.0, 0.0, 0.0, 0.0)  # roll, pitch, yaw, collective
        self.mc_thrust_vector: Vec3 = (0.0, 0.0, 0.0)  # the MC position loop's last (NED, normalised)
        self._fw_sp = (0.0, 0.0)  # roll, pitch (FW_PSP_OFF is added by the attitude loop)
        self._pusher = 0.0
        self._mc_weight = 1.0  # the lift rotors' share through a transition
        self._trans_pusher = 0.0
        self._tecs_active = False  # TECS flew the last FW step (else it is reset before use)

    def reset_mc(self) -> None:
        self.mc_position.reset()
        self.mc_attitude.reset()

    def reset_vtol(self) -> None:
        """An armed-again vehicle starts as MC on the ground."""
        self.want_fw = False
        self.vtol.reset()
        self.vtol_state = VtolState.MC

    # ----------------------------------------------------------------- outer loops (position rate)
    def step_transition(self, dt: float, airspeed: float) -> VtolEvent:
        """Step the VTOL transition state machine toward ``want_fw`` (a no-op in steady MC/FW flight
        with no change requested); returns its event."""
        vs = self.vtol_state
        if (vs is VtolState.MC and self.want_fw) or (vs is VtolState.FW and not self.want_fw) or (
                vs is not VtolState.MC and vs is not VtolState.FW):
            vt = self.vtol.step(dt, airspeed, self.want_fw)
            self.vtol_state = vt.state
            self._mc_weight, self._trans_pusher = vt.mc_weight, vt.pusher_throttle or 0.0
            return vt.event
        return VtolEvent.NONE

    def off(self) -> None:
        self.set_phase(PHASE_OFF)

    def idle(self) -> None:
        """Armed on the ground: lift rotors at idle, pusher off."""
        self._tecs_active = False
        self._pusher = 0.0
        self.set_phase(PHASE_IDLE)

    def fly_mc_position(self, dt: float, position: Vec3, velocity: Vec3, position_sp: Vec3, yaw_sp: float,
                        velocity_ff: Vec3, takeoff: bool) -> None:
        self._tecs_active = False
        self._pusher = 0.0
        out = self.mc_position.step(dt, position=position, velocity=velocity, position_sp=position_sp,
                                    yaw_sp=yaw_sp, velocity_ff=velocity_ff, takeoff=takeoff)
        self._mc_sp = (out.roll, out.pitch, out.yaw, out.thrust)
        self.mc_thrust_vector = out.thrust_vector
        self.set_phase(PHASE_MC)

    def fly_mc_attitude(self, attitude_sp: tuple[float, float, float, float]) -> None:
        """Roll, pitch, yaw (rad) and the lift-rotor collective [0, 1], flown as they are."""
        self._tecs_active = False
        self._pusher = 0.0
        self._mc_sp = attitude_sp
        self.set_phase(PHASE_MC)

    def fly_fw_attitude(self, roll_sp: float, pitch_sp: float, thrust: float) -> None:
        """Roll and pitch (rad) flown by the FW attitude loop, ``thrust`` the pusher [0, 1]."""
        self._fw_sp = (roll_sp, pitch_sp)
        self._pusher = thrust
        self._tecs_active = False
        self.set_phase(PHASE_FW)

    def fly_fw_altitude(self, dt: float, s: AircraftState, position: Vec3, velocity: Vec3, roll_sp: float,
                        altitude_sp: float) -> None:
        """TECS holds ``altitude_sp`` (m above the origin) at trim airspeed while rolling ``roll_sp``."""
        if not self._tecs_active:
            self.tecs.reset()
            self._tecs_active = True
        out = self.tecs.step(dt, altitude=-position[2], height_rate=-velocity[2], airspeed=s.airspeed_m_s,
                             airspeed_sp=self._v_trim, altitude_sp=altitude_sp, roll=s.euler_rad[0])
        self._fw_sp = (roll_sp, out.pitch_sp)
        self._pusher = out.throttle_sp
        self.set_phase(PHASE_FW)

    def fly_transition(self, dt: float, position: Vec3, velocity: Vec3, down_sp: float,
                       yaw_sp: float) -> None:
        """The blend of a transition: the lift rotors, weighted, hold ``down_sp``; roll level."""
        # the MC position loop's vertical demand gives the collective, scaled by the blend weight as
        # the lift rotors hand over to the wing; roll level, pitch toward trans_pitch as they blend out
        out = self.mc_position.step(dt, position=position, velocity=velocity,
                                    position_sp=(position[0], position[1], down_sp), yaw_sp=yaw_sp)
        pitch = (1.0 - self._mc_weight) * self._trans_pitch
        self._mc_sp = (0.0, pitch, yaw_sp, -out.thrust_vector[2])
        self._fw_sp = (0.0, pitch - self._fw_pitch_offset)
        self._pusher = self._trans_pusher
        self._tecs_active = False
        self.set_phase(PHASE_TRANSITION)

    def set_phase(self, phase: int) -> None:
        """Switch the loops that run, resetting those that start (and setting the controls when off
        or idle, which no loop holds)."""
        if phase == self.phase:
            return
        prev, self.phase = self.phase, phase
        if phase in (PHASE_MC, PHASE_TRANSITION) and prev not in (PHASE_MC, PHASE_TRANSITION):
            self.mc_attitude.reset()
            if prev != PHASE_FW:
                self.mc_position.reset()
        if phase in (PHASE_FW, PHASE_TRANSITION) and prev not in (PHASE_FW, PHASE_TRANSITION):
            self.fw_attitude.reset()
        if phase == PHASE_OFF:
            self._aircraft.set_controls(0.0, 0.0, 0.0, _ZERO4, 0.0)
        elif phase == PHASE_IDLE:
            i = self.params.idle_thr
            self.mc_position.reset()
            self._aircraft.set_controls(0.0, 0.0, 0.0, (i, i, i, i), 0.0)

    # ----------------------------------------------------------------- inner loops (attitude rate)
    def inner(self, roll: float, pitch: float, yaw: float, p: float, q: float, r: float,
              airspeed: float) -> None:
        """Run the attitude and rate loops of the phase on the held setpoints; set the controls."""
        ph = self.phase
        ac = self._aircraft
        if ph == PHASE_FW:
            r_sp, p_sp = self._fw_sp
            f = self.fw_attitude.step(self._dt_att, roll_sp=r_sp, pitch_sp=p_sp, roll=roll, pitch=pitch,
                                      rates=(p, q, r), airspeed=airspeed)
            ac.set_controls(f.aileron, f.elevator, f.rudder, _ZERO4, self._pusher)
        elif ph == PHASE_MC:
            r_sp, p_sp, y_sp, thr = self._mc_sp
            a = self.mc_attitude.step(self._dt_att, roll_sp=r_sp, pitch_sp=p_sp, yaw_sp=y_sp, thrust=thr,
                                      roll=roll, pitch=pitch, yaw=yaw, rates=(p, q, r))
            if self._surface_gain:  # VT_ELEV_MC_LOCK = 0: the surfaces add the rate loops' torques
                # (their effect grows with the dynamic pressure by itself; above trim airspeed the
                # FW loops' scaling (trim/V)² keeps the gain from growing with it)
                k = self._surface_gain * min(1.0, (self._v_trim / max(airspeed, 1e-3)) ** 2)
                tq = a.torque
                ac.set_controls(max(-1.0, min(1.0, k * tq[0])), max(-1.0, min(1.0, k * tq[1])),
                                max(-1.0, min(1.0, k * tq[2])), a.motors, self._pusher)
            else:
                ac.set_controls(0.0, 0.0, 0.0, a.motors, self._pusher)
        elif ph == PHASE_TRANSITION:
            rates = (p, q, r)
            r_sp, p_sp, y_sp, thr = self._mc_sp
            w = self._mc_weight
            a = self.mc_attitude.step(self._dt_att, roll_sp=r_sp, pitch_sp=p_sp, yaw_sp=y_sp, thrust=thr,
                                      roll=roll, pitch=pitch, yaw=yaw, rates=rates)
            tq = a.torque
            motors = mix_quad_x(w * thr, w * tq[0], w * tq[1], w * tq[2])
            fr, fp = self._fw_sp
            f = self.fw_attitude.step(self._dt_att, roll_sp=fr, pitch_sp=fp, roll=roll, pitch=pitch,
                                      rates=rates, airspeed=airspeed)
            ac.set_controls(f.aileron, f.elevator, f.rudder, motors, self._pusher)
