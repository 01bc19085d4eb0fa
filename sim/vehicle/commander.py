"""The commander of a simulated vehicle (PX4's ``commander`` module): arming, which commands are
accepted in which state, mode changes, the offboard-loss failsafe and the auto-disarm after
touchdown. It decides what state the vehicle is in and logs why; it flies nothing.

Each ``check_*`` method returns the command's final :class:`~sim.vehicle.records.CommandAck` when
the command ends there (refused, or nothing to do), or None when the vehicle is to carry it out.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

from autopilot.modes import LandedState, Mode, Result, VtolState
from autopilot.validation import is_positive_number
from sim.vehicle.offboard import OffboardSetpoints
from sim.vehicle.records import CommandAck, FailsafeAction, VehicleEvent, VehicleParams

__all__ = ["MAX_EVENTS", "Commander"]

MAX_EVENTS = 10_000  # the event log keeps the latest this many


class Commander:
    """Arming state, flight mode and the event log of one vehicle.

    ``clock`` gives the vehicle's time (s) for the log; ``offboard`` is the setpoint store whose
    streams decide OFFBOARD entry and the loss failsafe.
    """

    def __init__(self, params: VehicleParams, clock: Callable[[], float], offboard: OffboardSetpoints, *,
                 armed: bool) -> None:
        self.params = params
        self.offboard = offboard
        self.armed = armed
        self.mode = Mode.HOLD if armed else Mode.DISARMED
        self.touchdown_s: float | None = None  # when the landed vehicle touched down (auto-disarm timer)
        self.events: deque[VehicleEvent] = deque(maxlen=MAX_EVENTS)
        self._clock = clock

    # ----------------------------------------------------------------- log, acknowledgements, modes
    def event(self, text: str) -> None:
        self.events.append(VehicleEvent(self._clock(), text))

    def ack(self, command: str, result: Result, reason: str = "") -> CommandAck:
        """The acknowledgement of ``command``; refusals and remarks are logged."""
        ack = CommandAck(command, result, reason)
        if result is not Result.ACCEPTED or reason:
            self.event(f"{command}: {result.name}" + (f" ({reason})" if reason else ""))
        return ack

    def set_mode(self, mode: Mode, why: str) -> None:
        if mode is not self.mode:
            self.event(f"mode {self.mode.name} -> {mode.name}: {why}")
            self.mode = mode

    def disarm(self, why: str) -> None:
        self.armed = False
        self.touchdown_s = None
        self.set_mode(Mode.DISARMED, why)

    def landed_state(self, on_ground: bool) -> LandedState:
        if self.armed and self.mode is Mode.TAKEOFF:
            return LandedState.TAKEOFF
        if self.armed and self.mode is Mode.LAND and not on_ground:
            return LandedState.LANDING
        return LandedState.ON_GROUND if on_ground else LandedState.IN_AIR

    # ----------------------------------------------------------------- command checks
    def arm_refusal(self, on_ground: bool) -> str:
        """Why an arm request would be refused now ("" if it would be accepted, also when already
        armed: PX4 acknowledges that as accepted). The one rule behind :meth:`check_arm` and the
        pre-arm-check bit the MAVLink endpoint reports."""
        if not self.armed and not on_ground:
            return "not on the ground"
        return ""

    def check_arm(self, on_ground: bool) -> CommandAck | None:
        if self.armed:
            return self.ack("arm", Result.ACCEPTED, "already armed")
        why = self.arm_refusal(on_ground)
        if why:
            return self.ack("arm", Result.DENIED, why)
        return None

    def check_disarm(self, force: object, on_ground: bool) -> CommandAck | None:
        if not isinstance(force, bool):
            return self.ack("disarm", Result.DENIED, f"force must be a bool, got {force!r}")
        if not self.armed:
            return self.ack("disarm", Result.ACCEPTED, "already disarmed")
        if not on_ground and not force:
            return self.ack("disarm", Result.DENIED, "in the air (use force=True to stop the motors)")
        return None

    def check_takeoff(self, altitude_m: float, vtol_state: VtolState) -> CommandAck | None:
        alt = altitude_m
        if not is_positive_number(alt):
            return self.ack("takeoff", Result.DENIED, f"altitude must be a finite number > 0, got {alt!r}")
        if not self.armed:
            return self.ack("takeoff", Result.DENIED, "disarmed: arm first")
        if vtol_state is not VtolState.MC:
            return self.ack("takeoff", Result.DENIED, f"VTOL state {vtol_state.name}: takeoff needs MC")
        if self.mode in (Mode.TRANSITION, Mode.LAND, Mode.RTL):
            return self.ack("takeoff", Result.DENIED, f"not in {self.mode.name}")
        return None

    def check_transition(self, to_fw: object, vtol_state: VtolState, on_ground: bool) -> CommandAck | None:
        """None also for a back transition commanded during the front one: the vehicle aborts it."""
        name = "transition_to_fw" if to_fw else "transition_to_mc"
        if not isinstance(to_fw, bool):
            return self.ack("transition", Result.DENIED, f"to_fw must be a bool, got {to_fw!r}")
        vs = vtol_state
        if not self.armed:
            return self.ack(name, Result.DENIED, "disarmed")
        if on_ground:
            return self.ack(name, Result.DENIED, "landed: take off first")
        if to_fw:
            if vs is VtolState.FW or vs is VtolState.TRANSITION_TO_FW:
                return self.ack(name, Result.ACCEPTED, f"already {vs.name}")
            if vs is VtolState.TRANSITION_TO_MC:
                return self.ack(name, Result.TEMPORARILY_REJECTED, "back transition in progress")
        else:
            if vs is VtolState.MC or vs is VtolState.TRANSITION_TO_MC:
                return self.ack(name, Result.ACCEPTED, f"already {vs.name}")
            if vs is VtolState.TRANSITION_TO_FW:
                return None  # abort the front transition
        if self.mode is Mode.TAKEOFF:
            return self.ack(name, Result.DENIED, "takeoff climb in progress")
        if self.mode is not Mode.HOLD:
            return self.ack(name, Result.DENIED, f"in {self.mode.name}: switch to HOLD first")
        return None

    def check_set_mode(self, mode: object, t: float, vtol_state: VtolState,
                       on_ground: bool) -> CommandAck | None:
        if not isinstance(mode, Mode):
            return self.ack("set_mode", Result.DENIED, f"mode must be a Mode, got {mode!r}")
        cmd = f"set_mode({mode.name})"
        if mode is Mode.DISARMED:
            return self.ack(cmd, Result.DENIED, "use disarm()")
        if mode is Mode.TAKEOFF:
            return self.ack(cmd, Result.DENIED, "use takeoff()")
        if mode is Mode.TRANSITION:
            return self.ack(cmd, Result.DENIED, "use transition()")
        if not self.armed:
            return self.ack(cmd, Result.DENIED, "disarmed: arm first")
        if mode is self.mode:
            return self.ack(cmd, Result.ACCEPTED, "already in this mode")
        if self.mode is Mode.TRANSITION:
            return self.ack(cmd, Result.TEMPORARILY_REJECTED, "transition in progress")
        if mode is Mode.OFFBOARD:
            reason = self.offboard_refusal(t, vtol_state)
            if reason:
                return self.ack(cmd, Result.DENIED, reason)
        elif mode in (Mode.RTL, Mode.LAND) and on_ground:
            return self.ack(cmd, Result.DENIED, "landed")
        return None

    def offboard_refusal(self, t: float, vtol_state: VtolState) -> str:
        """Why OFFBOARD cannot be entered at ``t`` ("" if it can): the followed stream must flow
        (COM_OF_LOSS_T) and be at least ``of_stream_min_t`` old."""
        need = self.params.of_stream_min_t
        last, start = self.offboard.followed(vtol_state is VtolState.FW)
        if t - last > self.params.com_of_loss_t:
            kinds = "attitude" if vtol_state is VtolState.FW else "position/velocity or attitude"
            return f"no offboard setpoint stream ({kinds} setpoints needed)"
        if t - start < need:
            return f"offboard setpoint stream younger than {need:g} s"
        return ""

    # ----------------------------------------------------------------- monitoring (position-loop rate)
    def offboard_lost(self, t: float, vtol_state: VtolState) -> str:
        """Why the OFFBOARD flight has lost its setpoints at ``t`` ("" while they flow)."""
        last, _ = self.offboard.followed(vtol_state is VtolState.FW)
        if t - last > self.params.com_of_loss_t:
            return f"no offboard setpoint for {t - last:.2f} s"
        return ""

    def failsafe(self, why: str, on_ground: bool) -> Mode:
        """The mode the failsafe action (COM_OBL_RC_ACT) leads to; HOLD on the ground. Logged."""
        act = self.params.com_obl_rc_act
        self.event(f"failsafe: {why} -> {act.name}")
        if act is FailsafeAction.RTL and not on_ground:
            return Mode.RTL
        if act is FailsafeAction.LAND and not on_ground:
            return Mode.LAND
        return Mode.HOLD

    def landed_long_enough(self, t: float) -> bool:
        """Called while the armed vehicle idles on the ground: True once it has stayed there
        COM_DISARM_LAND seconds after a landing (a vehicle armed in HOLD on the ground waits)."""
        if self.mode is not Mode.HOLD or self.touchdown_s is not None:
            self.touchdown_s = t if self.touchdown_s is None else self.touchdown_s
            return t - self.touchdown_s >= self.params.com_disarm_land
        return False
