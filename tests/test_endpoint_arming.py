"""PX4's arming refusals and health over MAVLink, read with pymavlink: a refused arm (or disarm) is
ACKed as refused with a critical "Arming denied: …" STATUSTEXT before the ACK, an accepted one
(also "already armed") without; SYS_STATUS's pre-arm-check health bit is set exactly when an arm
would be accepted, judged against the ACK of an arm sent at that moment."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from mavlink_helpers import statustexts
from pymavlink.dialects.v20 import common as mavlink
from test_endpoint import Rig

from sim.world import Placement

A, D = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
REFUSED = (mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)  # what PX4 answers
PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK
ARM, FORCE = mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 21196


class ArmRig(Rig):
    """test_endpoint's rig, with arm/disarm commands that return what came with their ACK."""

    def arm_cmd(self, *p: float) -> tuple[int | None, list[mavlink.MAVLink_message]]:
        """An arm/disarm command: its ACK's result and everything received with it, in order."""
        pp = tuple(p) + (0.0,) * (7 - len(p))
        self.gcs.msgs.clear()
        self.gcs.send(self.gcs.mav.command_long_encode(1, 1, ARM, 0, *pp), self.addr)
        self.run(0.02)
        got = list(self.gcs.msgs)
        acks = [m for m in got if m.get_type() == "COMMAND_ACK" and m.command == ARM]
        return (acks[0].result if acks else None), got

    def sys_status(self) -> mavlink.MAVLink_message:
        """The next SYS_STATUS (5 Hz on the API link)."""
        self.gcs.msgs.clear()
        self.run(0.25)
        return [m for m in self.gcs.msgs if m.get_type() == "SYS_STATUS"][-1]


@pytest.fixture
def low() -> Iterator[ArmRig]:
    r = ArmRig((Placement(alt_agl_m=5.0),))  # hovering 5 m up: armed in HOLD
    yield r
    r.close()


def _texts_before_ack(got: list[mavlink.MAVLink_message]) -> list[tuple[int, str]]:
    k = next(i for i, m in enumerate(got) if m.get_type() == "COMMAND_ACK")
    return statustexts(got[:k])


def test_a_refused_arm_says_why_before_its_ack(low: ArmRig) -> None:
    result, got = low.arm_cmd(0, FORCE)  # forced disarm in the air: the vehicle falls, disarmed
    assert result == A
    result, got = low.arm_cmd(1)
    assert result in REFUSED
    assert _texts_before_ack(got) == [(mavlink.MAV_SEVERITY_CRITICAL, "Arming denied: not on the ground")]


def test_a_refused_disarm_says_why_too(low: ArmRig) -> None:
    result, got = low.arm_cmd(0)  # not forced, in the air
    assert result in REFUSED and low.world.vehicle(0).armed
    texts = _texts_before_ack(got)
    assert len(texts) == 1 and texts[0][0] == mavlink.MAV_SEVERITY_CRITICAL
    assert texts[0][1].startswith("Disarming denied: in the air")
    assert len(texts[0][1]) > 50  # longer than one STATUSTEXT: sent in chunks, joined whole


def test_accepted_arms_say_nothing(low: ArmRig) -> None:
    r = ArmRig()  # on the ground, disarmed
    try:
        for _ in range(2):  # the second: already armed, which PX4 accepts without a word
            result, got = r.arm_cmd(1)
            assert result == A and statustexts(got) == []
    finally:
        r.close()
    result, got = low.arm_cmd(1)  # armed in the air: already armed
    assert result == A and statustexts(got) == []


def test_bad_arm_parameter_is_denied_with_px4s_text() -> None:
    r = ArmRig()
    try:
        result, got = r.arm_cmd(7)
        assert result == D and not r.world.vehicle(0).armed
        assert statustexts(got) == [(mavlink.MAV_SEVERITY_CRITICAL, "Unsupported ARM_DISARM param: 7.000")]
    finally:
        r.close()


def test_prearm_health_bit_is_set_exactly_when_an_arm_would_be_accepted(low: ArmRig) -> None:
    """Disarmed in the air (after a forced disarm) the bit is clear and an arm is refused; on the
    ground again it is set and an arm is accepted; armed, it stays set (an arm is then accepted as
    already armed: MAVLink's "always healthy when armed"). Present and enabled always carry it."""
    w = low.world
    seen = []

    def check() -> None:
        st = low.sys_status()
        assert st.onboard_control_sensors_present & st.onboard_control_sensors_enabled & PREARM
        healthy = bool(st.onboard_control_sensors_health & PREARM)
        result, _ = low.arm_cmd(1)  # the probe: refused, "already armed", or it arms the vehicle
        assert (result == A) is healthy, (healthy, result)
        seen.append(healthy)

    check()  # armed in the air
    assert low.arm_cmd(0, FORCE)[0] == A
    check()  # disarmed, falling: refused (the probe does not arm it)
    assert not w.vehicle(0).armed
    low.run(2.0)  # 5 m takes ~1.1 s: on the ground now
    assert w.state(0).landed_state.name == "ON_GROUND"
    check()  # disarmed on the ground: the probe arms it
    assert w.vehicle(0).armed
    check()  # armed on the ground
    assert seen == [True, False, True, True]


def test_gps_and_ahrs_are_healthy_from_the_start() -> None:
    """The firmware flies the true state, so its estimate is ready at once: GPS and AHRS present,
    enabled and healthy in the first SYS_STATUS, and an arm then is accepted."""
    r = ArmRig()
    try:
        r.run(0.01)
        st = next(m for m in r.gcs.msgs if m.get_type() == "SYS_STATUS")
        for bit in (mavlink.MAV_SYS_STATUS_SENSOR_GPS, mavlink.MAV_SYS_STATUS_AHRS,
                    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO, mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL):
            assert st.onboard_control_sensors_present & st.onboard_control_sensors_enabled & bit
            assert st.onboard_control_sensors_health & bit
        assert st.onboard_control_sensors_health & PREARM and r.arm_cmd(1)[0] == A
    finally:
        r.close()
