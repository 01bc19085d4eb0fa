"""The controllers on their own, over a real aircraft but no commander or navigator: the phases set
the controls they own, multicopter setpoints are flown, and the VTOL transition steps only when asked."""

from __future__ import annotations

import pytest

from autopilot import VtolEvent
from autopilot.modes import VtolState
from sim.aircraft import Aircraft
from sim.vehicle.controllers import PHASE_FW, PHASE_IDLE, PHASE_MC, PHASE_OFF, PHASE_TRANSITION, Controllers
from sim.vehicle.records import VehicleParams


@pytest.fixture(scope="module")
def aircraft() -> Aircraft:
    return Aircraft()


def test_off_and_idle_own_the_controls(aircraft: Aircraft) -> None:
    c = Controllers(aircraft, VehicleParams(idle_thr=0.07), VtolState.MC, dt_attitude=0.008)
    c.idle()
    assert c.phase == PHASE_IDLE
    assert aircraft.controls() == pytest.approx((0.0, 0.0, 0.0, 0.07, 0.07, 0.07, 0.07, 0.0))
    c.inner(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # no attitude loop runs on the ground
    assert aircraft.controls()[3:7] == pytest.approx((0.07,) * 4)
    c.off()
    assert c.phase == PHASE_OFF and aircraft.controls() == (0.0,) * 8


def test_mc_setpoints_reach_the_lift_rotors(aircraft: Aircraft) -> None:
    c = Controllers(aircraft, VehicleParams(), VtolState.MC, dt_attitude=0.008)
    zero = (0.0, 0.0, 0.0)
    c.fly_mc_position(0.02, (0.0, 0.0, -10.0), zero, (0.0, 0.0, -20.0), 0.0, zero, False)
    assert c.phase == PHASE_MC
    c.inner(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    low = aircraft.controls()
    assert low[7] == 0.0 and all(x > VehicleParams().mc_position.mpc_thr_hover for x in low[3:7])  # climb
    c.fly_mc_attitude((0.0, 0.0, 0.0, 0.3))  # an offboard collective, flown as it is
    c.inner(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert aircraft.controls()[3:7] == pytest.approx((0.3,) * 4)


def test_fw_attitude_drives_the_surfaces_and_the_pusher(aircraft: Aircraft) -> None:
    c = Controllers(aircraft, VehicleParams(), VtolState.FW, dt_attitude=0.008)
    c.fly_fw_attitude(0.3, 0.0, 0.55)
    assert c.phase == PHASE_FW
    c.inner(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 15.0)
    ail, _, _, *lift, pusher = aircraft.controls()
    assert ail > 0.0 and lift == [0.0] * 4 and pusher == pytest.approx(0.55)  # roll right, rotors off


def test_transition_steps_only_when_a_change_is_asked() -> None:
    ac = Aircraft()
    c = Controllers(ac, VehicleParams(), VtolState.MC, dt_attitude=0.008)
    assert c.step_transition(0.02, 0.0) is VtolEvent.NONE and c.vtol_state is VtolState.MC
    c.want_fw = True
    c.step_transition(0.02, 0.0)
    assert c.vtol_state is VtolState.TRANSITION_TO_FW
    c.fly_transition(0.02, (0.0, 0.0, -50.0), (0.0, 0.0, 0.0), -50.0, 0.0)
    assert c.phase == PHASE_TRANSITION
    c.inner(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0)
    assert ac.controls()[7] > 0.0  # the pusher spins up
    c.reset_vtol()
    assert (c.vtol_state, c.want_fw) == (VtolState.MC, False)
