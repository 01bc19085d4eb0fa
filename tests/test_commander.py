"""The commander on its own (no aircraft): which commands it accepts in which state, OFFBOARD entry
and the loss failsafe after COM_OF_LOSS_T, the auto-disarm after touchdown, and its log."""

from __future__ import annotations

import math

import pytest

from autopilot.modes import LandedState, Mode, Result, VtolState
from sim.vehicle.commander import MAX_EVENTS, Commander
from sim.vehicle.offboard import OffboardSetpoints
from sim.vehicle.records import FailsafeAction, VehicleParams

LEVEL = (1.0, 0.0, 0.0, 0.0)


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _commander(armed: bool = False, **params: object) -> tuple[Commander, OffboardSetpoints, Clock]:
    clock = Clock()
    ob = OffboardSetpoints()
    return Commander(VehicleParams(**params), clock, ob, armed=armed), ob, clock  # type: ignore[arg-type]


def _stream(ob: OffboardSetpoints, t0: float, t1: float, dt: float = 0.02, loss_t: float = 1.0) -> None:
    for k in range(round((t1 - t0) / dt) + 1):
        ob.set_attitude_target(t0 + k * dt, loss_t, LEVEL, 0.5)


def test_starts_disarmed_on_the_ground_and_armed_in_hold_in_the_air() -> None:
    assert _commander(armed=False)[0].mode is Mode.DISARMED
    c = _commander(armed=True)[0]
    assert c.mode is Mode.HOLD and c.armed


def test_arming_is_refused_in_the_air() -> None:
    c, _, _ = _commander()
    ack = c.check_arm(on_ground=False)
    assert ack is not None and ack.result is Result.DENIED and ack.reason == "not on the ground"
    assert c.check_arm(on_ground=True) is None  # to be carried out
    assert c.events[-1].text == "arm: DENIED (not on the ground)"
    armed, _, _ = _commander(armed=True)
    ack = armed.check_arm(on_ground=True)
    assert ack is not None and ack.accepted and ack.reason == "already armed"


def test_disarming_in_the_air_needs_force() -> None:
    c, _, _ = _commander(armed=True)
    ack = c.check_disarm(False, on_ground=False)
    assert ack is not None and ack.result is Result.DENIED and "force=True" in ack.reason
    assert c.check_disarm(True, on_ground=False) is None
    ack = c.check_disarm(1, on_ground=True)
    assert ack is not None and ack.result is Result.DENIED and "must be a bool" in ack.reason
    c.disarm("test")
    assert (c.armed, c.mode) == (False, Mode.DISARMED)
    ack = c.check_disarm(False, on_ground=True)
    assert ack is not None and ack.accepted and ack.reason == "already disarmed"


@pytest.mark.parametrize("alt", [0.0, -5.0, math.nan, math.inf, True])
def test_takeoff_needs_a_positive_finite_altitude(alt: float) -> None:
    c, _, _ = _commander(armed=True)
    ack = c.check_takeoff(alt, VtolState.MC)
    assert ack is not None and ack.result is Result.DENIED and "finite number > 0" in ack.reason


def test_takeoff_needs_an_armed_multicopter_outside_transition_land_and_rtl() -> None:
    c, _, _ = _commander()
    assert c.check_takeoff(30.0, VtolState.MC).reason == "disarmed: arm first"  # type: ignore[union-attr]
    c, _, _ = _commander(armed=True)
    assert c.check_takeoff(30.0, VtolState.MC) is None
    assert "takeoff needs MC" in c.check_takeoff(30.0, VtolState.FW).reason  # type: ignore[union-attr]
    for mode in (Mode.TRANSITION, Mode.LAND, Mode.RTL):
        c.mode = mode
        ack = c.check_takeoff(30.0, VtolState.MC)
        assert ack is not None and ack.reason == f"not in {mode.name}"


def test_transition_rules() -> None:
    c, _, _ = _commander(armed=True)
    ack = c.check_transition(True, VtolState.MC, on_ground=True)
    assert ack is not None and ack.reason == "landed: take off first"
    assert c.check_transition(True, VtolState.MC, on_ground=False) is None
    ack = c.check_transition(True, VtolState.FW, on_ground=False)
    assert ack is not None and ack.accepted and ack.reason == "already FW"
    ack = c.check_transition(True, VtolState.TRANSITION_TO_MC, on_ground=False)
    assert ack is not None and ack.result is Result.TEMPORARILY_REJECTED
    ack = c.check_transition(False, VtolState.TRANSITION_TO_MC, on_ground=False)
    assert ack is not None and ack.accepted and ack.reason == "already TRANSITION_TO_MC"
    c.mode = Mode.TRANSITION  # a back transition commanded during the front one: the vehicle aborts it
    assert c.check_transition(False, VtolState.TRANSITION_TO_FW, on_ground=False) is None
    c.mode = Mode.TAKEOFF
    assert c.check_transition(True, VtolState.MC, on_ground=False).reason == "takeoff climb in progress"  # type: ignore[union-attr]
    c.mode = Mode.OFFBOARD
    ack = c.check_transition(True, VtolState.MC, on_ground=False)
    assert ack is not None and ack.reason == "in OFFBOARD: switch to HOLD first"
    ack = c.check_transition("yes", VtolState.MC, on_ground=False)
    assert ack is not None and ack.command == "transition" and ack.result is Result.DENIED


def test_set_mode_rules() -> None:
    c, _, _ = _commander(armed=True)
    for mode, reason in ((Mode.DISARMED, "use disarm()"), (Mode.TAKEOFF, "use takeoff()"),
                         (Mode.TRANSITION, "use transition()")):
        ack = c.check_set_mode(mode, 0.0, VtolState.MC, on_ground=False)
        assert ack is not None and ack.result is Result.DENIED and ack.reason == reason
    ack = c.check_set_mode(Mode.HOLD, 0.0, VtolState.MC, on_ground=False)
    assert ack is not None and ack.accepted and ack.reason == "already in this mode"
    for mode in (Mode.RTL, Mode.LAND):
        ack = c.check_set_mode(mode, 0.0, VtolState.MC, on_ground=True)
        assert ack is not None and ack.reason == "landed"
        assert c.check_set_mode(mode, 0.0, VtolState.MC, on_ground=False) is None
    c.mode = Mode.TRANSITION
    ack = c.check_set_mode(Mode.RTL, 0.0, VtolState.TRANSITION_TO_FW, on_ground=False)
    assert ack is not None and ack.result is Result.TEMPORARILY_REJECTED
    disarmed, _, _ = _commander()
    ack = disarmed.check_set_mode(Mode.HOLD, 0.0, VtolState.MC, on_ground=True)
    assert ack is not None and ack.reason == "disarmed: arm first"
    ack = c.check_set_mode("HOLD", 0.0, VtolState.MC, on_ground=False)
    assert ack is not None and ack.command == "set_mode" and ack.result is Result.DENIED


def test_offboard_entry_needs_a_flowing_stream_old_enough() -> None:
    c, ob, _ = _commander(armed=True)
    assert c.offboard_refusal(1.0, VtolState.MC) == \
        "no offboard setpoint stream (position/velocity or attitude setpoints needed)"
    assert c.offboard_refusal(1.0, VtolState.FW) == "no offboard setpoint stream (attitude setpoints needed)"
    _stream(ob, 1.0, 1.3)
    assert c.offboard_refusal(1.3, VtolState.MC) == "offboard setpoint stream younger than 0.5 s"
    _stream(ob, 1.32, 1.6)
    assert c.offboard_refusal(1.6, VtolState.MC) == ""
    assert c.check_set_mode(Mode.OFFBOARD, 1.6, VtolState.MC, on_ground=False) is None
    # a pause longer than COM_OF_LOSS_T starts the stream again
    _stream(ob, 3.0, 3.2)
    assert c.offboard_refusal(3.2, VtolState.MC) == "offboard setpoint stream younger than 0.5 s"


def test_fixed_wing_follows_attitude_setpoints_only() -> None:
    c, ob, _ = _commander(armed=True)
    for k in range(60):  # a velocity stream only
        ob.set_position_target(k * 0.02, 1.0, None, (1.0, 0.0, 0.0), None)
    assert c.offboard_refusal(1.18, VtolState.MC) == ""
    assert c.offboard_refusal(1.18, VtolState.FW) == "no offboard setpoint stream (attitude setpoints needed)"


@pytest.mark.parametrize(("loss_t", "action", "mode"), [
    (1.0, FailsafeAction.RTL, Mode.RTL), (0.3, FailsafeAction.LAND, Mode.LAND),
    (2.0, FailsafeAction.HOLD, Mode.HOLD),
])
def test_failsafe_action_after_com_of_loss_t(loss_t: float, action: FailsafeAction, mode: Mode) -> None:
    c, ob, clock = _commander(armed=True, com_of_loss_t=loss_t, com_obl_rc_act=action)
    _stream(ob, 0.0, 1.0, loss_t=loss_t)  # the last setpoint at t = 1 s
    assert ob.attitude_last == pytest.approx(1.0)
    assert c.offboard_lost(1.0 + loss_t - 1e-6, VtolState.MC) == ""  # not yet
    why = c.offboard_lost(1.0 + loss_t + 0.02, VtolState.MC)
    assert why == f"no offboard setpoint for {loss_t + 0.02:.2f} s"
    clock.t = 1.0 + loss_t + 0.02
    assert c.failsafe(why, on_ground=False) is mode
    assert c.events[-1].time_s == clock.t
    assert c.events[-1].text == f"failsafe: {why} -> {action.name}"
    assert c.failsafe(why, on_ground=True) is Mode.HOLD  # no RTL or LAND from the ground


def test_auto_disarm_after_touchdown() -> None:
    c, _, _ = _commander(armed=True, com_disarm_land=2.0)
    c.mode = Mode.LAND
    assert not c.landed_long_enough(10.0)
    assert not c.landed_long_enough(11.9)
    assert c.landed_long_enough(12.0)
    c.touchdown_s = None  # back in the air
    assert not c.landed_long_enough(20.0)
    held, _, _ = _commander(armed=True)  # armed in HOLD on the ground: waits for a take-off
    assert not any(held.landed_long_enough(t) for t in (0.0, 10.0, 100.0))


def test_landed_state() -> None:
    c, _, _ = _commander(armed=True)
    assert c.landed_state(False) is LandedState.IN_AIR
    c.mode = Mode.TAKEOFF
    assert c.landed_state(True) is LandedState.TAKEOFF
    c.mode = Mode.LAND
    assert (c.landed_state(False), c.landed_state(True)) == (LandedState.LANDING, LandedState.ON_GROUND)
    c.disarm("test")
    assert c.landed_state(True) is LandedState.ON_GROUND


def test_mode_changes_are_logged_once_and_the_log_is_bounded() -> None:
    c, _, clock = _commander(armed=True)
    clock.t = 3.5
    c.set_mode(Mode.RTL, "why")
    c.set_mode(Mode.RTL, "again")
    assert [(e.time_s, e.text) for e in c.events] == [(3.5, "mode HOLD -> RTL: why")]
    assert c.ack("x", Result.ACCEPTED).accepted and len(c.events) == 1  # plain acceptances are not logged
    for k in range(MAX_EVENTS + 5):
        c.event(str(k))
    assert len(c.events) == MAX_EVENTS and c.events[-1].text == str(MAX_EVENTS + 4)
