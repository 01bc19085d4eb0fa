"""The MAVLink endpoint, driven in-process (the test steps the world): every command and its ACK,
PX4 encodings, parameters, signing, fuzzing, and the offboard-loss failsafe in HEARTBEAT."""

from __future__ import annotations

import math
import random
import re
import socket
import struct
from collections.abc import Callable

import pytest
from mavlink_helpers import EndpointRig, Gcs, free_port_block
from pymavlink.dialects.v20 import common as mavlink

from autopilot.modes import Px4Mode
from autopilot.wire import MavlinkPeer
from sim.endpoint import EndpointConfig, EndpointConfigError, StreamRates, VehicleEndpoint
from sim.vehicle import FailsafeAction
from sim.world import Placement, World, WorldConfig

NAN = math.nan


class Rig(EndpointRig):
    def __init__(self, placements: tuple[Placement, ...] = (), key: bytes | None = None,
                 gcs_key: bytes | None = None) -> None:
        super().__init__(World(WorldConfig(placements=placements) if placements else WorldConfig()), key,
                         gcs_key)
        self.run(0.05)

    def run(self, seconds: float) -> None:
        end = self.world.time_s + seconds
        k = 0
        while self.world.time_s < end:
            self.world.step()
            self.ep.poll()
            self.ep.tick()
            k += 1
            if k % 10 == 0:  # read often: the socket buffer holds ~200 datagrams
                self.gcs.read()
        self.gcs.read()

    def run_until(self, pred: Callable[[], bool], max_s: float, step_s: float = 0.1) -> bool:
        """Run in ``step_s`` slices until ``pred()`` holds (True) or ``max_s`` of simulated time passed."""
        end = self.world.time_s + max_s
        while self.world.time_s < end:
            self.run(step_s)
            if pred():
                return True
        return False

    def cmd(self, command: int, *p: float) -> int | None:
        pp = tuple(p) + (0.0,) * (7 - len(p))
        self.gcs.msgs.clear()
        self.gcs.send(self.gcs.mav.command_long_encode(1, 1, command, 0, *pp), self.addr)
        self.run(0.02)
        acks = [m for m in self.gcs.msgs if m.get_type() == "COMMAND_ACK" and m.command == command]
        return acks[0].result if acks else None

    def last(self, kind: str) -> mavlink.MAVLink_message:
        return [m for m in self.gcs.msgs if m.get_type() == kind][-1]

    def close(self) -> None:
        self.ep.close()
        self.gcs.close()


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


A, D, U = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_UNSUPPORTED
# PX4's base_mode in every AUTO mode and in OFFBOARD (its auto_mode_flags), armed
ARMED_AUTO = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_AUTO_ENABLED
              | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
              | mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def test_heartbeat_and_streams_as_px4(rig: Rig) -> None:
    rig.gcs.msgs.clear()
    rig.run(2.0)
    hb = rig.last("HEARTBEAT")
    assert (hb.autopilot, hb.type) == (12, 22)
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == 0x03040000  # AUTO.LOITER, as PX4 at boot
    assert rig.last("SYS_STATUS").onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    counts: dict[str, int] = {}
    for m in rig.gcs.msgs:
        counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
    assert hb.system_status == mavlink.MAV_STATE_STANDBY
    rates = StreamRates()
    for name, hz in (("ATTITUDE", rates.attitude), ("GLOBAL_POSITION_INT", rates.global_position_int),
                     ("ATTITUDE_QUATERNION", rates.attitude_quaternion),
                     ("LOCAL_POSITION_NED", rates.local_position_ned), ("VFR_HUD", rates.vfr_hud),
                     ("EXTENDED_SYS_STATE", rates.extended_sys_state), ("GPS_RAW_INT", rates.gps_raw_int),
                     ("ALTITUDE", rates.altitude), ("TIMESYNC", rates.timesync),
                     ("SYS_STATUS", rates.sys_status), ("HEARTBEAT", rates.heartbeat),
                     ("HOME_POSITION", rates.home_position)):
        assert abs(counts.get(name, 0) - 2.0 * hz) <= 2, (name, counts.get(name))
    assert "ATTITUDE_TARGET" not in counts  # no setpoint held yet: nothing to echo
    ess = rig.last("EXTENDED_SYS_STATE")
    assert (ess.vtol_state, ess.landed_state) == (3, 1)  # MC, on ground
    g = rig.last("GLOBAL_POSITION_INT")
    assert abs(g.lat * 1e-7 - 47.397742) < 1e-6 and abs(g.relative_alt) < 50


def test_streams_are_one_table_entry_per_message() -> None:
    """Every StreamRates field is the rate of exactly one stream, whose id is its message's; the one
    stream without a rate (AUTOPILOT_VERSION) is sent on request only."""
    from dataclasses import fields

    from sim.endpoint import STREAM_BY_ID, STREAMS

    rated = [st.rate for st in STREAMS.values() if st.rate is not None]
    assert rated == [f.name for f in fields(StreamRates)]
    for st in STREAMS.values():
        assert mavlink.mavlink_map[st.msg_id].msgname.lower() == st.name
    assert [st.name for st in STREAMS.values() if st.rate is None] == ["autopilot_version"]
    assert mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION not in STREAM_BY_ID


def test_every_command_and_its_ack(rig: Rig) -> None:
    c = rig.cmd
    assert c(mavlink.MAV_CMD_DO_VTOL_TRANSITION, 4) == D  # disarmed
    ack = rig.last("COMMAND_ACK")  # to the sender: its system and component, at its address
    assert (ack.command, ack.target_system, ack.target_component) == (3000, 245, 190)
    assert rig.gcs.addr == rig.addr
    assert c(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN) == D  # disarmed
    assert c(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == A
    assert rig.last("HEARTBEAT").base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # announced at once
    assert c(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0) == A
    assert c(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 7) == D
    assert c(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, NAN) == D
    assert c(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == A
    assert c(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == D  # OFFBOARD without a setpoint stream
    assert c(mavlink.MAV_CMD_DO_SET_MODE, 1, 3, 0) == D  # POSCTL: not simulated
    assert c(mavlink.MAV_CMD_DO_SET_MODE, 0, 4, 3) == D  # not a custom mode
    home = rig.last("HOME_POSITION").altitude / 1000.0 if any(
        m.get_type() == "HOME_POSITION" for m in rig.gcs.msgs) else 488.195
    assert c(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, home + 20.0) == A  # param7 AMSL
    assert Px4Mode.from_custom_mode(rig.last("HEARTBEAT").custom_mode) is Px4Mode.AUTO_TAKEOFF
    assert c(mavlink.MAV_CMD_DO_VTOL_TRANSITION, 4) == D  # during the climb, as PX4
    rig.run(12.0)
    assert c(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0) == D  # in the air
    assert c(mavlink.MAV_CMD_DO_VTOL_TRANSITION, 9) == D
    assert c(mavlink.MAV_CMD_DO_VTOL_TRANSITION, 4) == A
    rig.run(8.0)
    assert rig.last("EXTENDED_SYS_STATE").vtol_state == mavlink.MAV_VTOL_STATE_FW
    assert c(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 5) == A  # RTL
    assert Px4Mode.from_custom_mode(rig.last("HEARTBEAT").custom_mode) is Px4Mode.AUTO_RTL
    assert c(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 3) == A  # HOLD
    assert c(mavlink.MAV_CMD_DO_VTOL_TRANSITION, 3) == A  # back to multicopter
    rig.run(0.3)
    assert rig.last("EXTENDED_SYS_STATE").vtol_state == mavlink.MAV_VTOL_STATE_TRANSITION_TO_MC
    assert rig.run_until(lambda: rig.last("EXTENDED_SYS_STATE").vtol_state == mavlink.MAV_VTOL_STATE_MC, 20.0)
    assert c(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == A
    assert Px4Mode.from_custom_mode(rig.last("HEARTBEAT").custom_mode) is Px4Mode.AUTO_RTL
    assert c(mavlink.MAV_CMD_NAV_LAND) == A
    assert Px4Mode.from_custom_mode(rig.last("HEARTBEAT").custom_mode) is Px4Mode.AUTO_LAND
    assert c(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 3) == A  # HOLD again
    assert c(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 6) == A  # AUTO.LAND as a mode
    assert Px4Mode.from_custom_mode(rig.last("HEARTBEAT").custom_mode) is Px4Mode.AUTO_LAND
    # the same commands as COMMAND_INT: answered alike
    g = rig.gcs
    g.msgs.clear()
    g.send(g.mav.command_int_encode(1, 1, 0, 176, 0, 0, 1, 4, 3, 0, 0, 0, 0), rig.addr)  # DO_SET_MODE HOLD
    g.send(g.mav.command_int_encode(1, 1, 0, 31337, 0, 0, 0, 0, 0, 0, 0, 0, 0), rig.addr)
    rig.run(0.02)
    assert [(m.command, m.result) for m in g.msgs if m.get_type() == "COMMAND_ACK"] == [(176, A), (31337, U)]
    assert Px4Mode.from_custom_mode(rig.last("HEARTBEAT").custom_mode) is Px4Mode.AUTO_LOITER
    assert c(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_VFR_HUD, -1) == A  # off
    rig.gcs.msgs.clear()
    rig.run(1.0)
    assert not any(m.get_type() == "VFR_HUD" for m in rig.gcs.msgs)
    assert c(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_VFR_HUD, 0) == A  # default again
    rig.gcs.msgs.clear()
    rig.run(1.0)
    assert abs(sum(m.get_type() == "VFR_HUD" for m in rig.gcs.msgs) - StreamRates().vfr_hud) <= 1
    assert c(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_VFR_HUD, 20000) == A
    assert c(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 20000) == D
    assert c(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, NAN, 20000) == D
    assert c(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == A
    av = rig.last("AUTOPILOT_VERSION")
    caps = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT)
    assert av.capabilities & caps == caps and av.uid & 0xFF == 1
    assert c(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION) == A
    assert any(m.get_type() == "HOME_POSITION" for m in rig.gcs.msgs)  # sent with the ACK, not at 0.5 Hz
    assert c(mavlink.MAV_CMD_REQUEST_MESSAGE, 60000) == D
    assert c(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) == A
    assert any(m.get_type() == "AUTOPILOT_VERSION" for m in rig.gcs.msgs)
    assert c(mavlink.MAV_CMD_GET_HOME_POSITION) == A
    assert any(m.get_type() == "HOME_POSITION" for m in rig.gcs.msgs)
    assert c(mavlink.MAV_CMD_DO_SET_SERVO, 1, 1500) == U
    assert c(31337) == U
    rig.gcs.msgs.clear()
    rig.run(1.0)
    assert abs(sum(m.get_type() == "VFR_HUD" for m in rig.gcs.msgs) - 50) <= 1  # 50 Hz now
    assert rig.world.vehicle(0).armed and rig.cmd(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0) == D  # in the air
    assert c(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == A  # forced, as PX4
    assert not rig.last("HEARTBEAT").base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    st = rig.ep.stats
    assert st.commands_unsupported == 3 and st.commands_denied >= 11 and st.handler_errors == 0


def test_vtol_takeoff_climbs_then_transitions(rig: Rig) -> None:
    rig.cmd(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert rig.cmd(mavlink.MAV_CMD_NAV_VTOL_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN) == A
    assert Px4Mode.from_custom_mode(rig.last("HEARTBEAT").custom_mode) is Px4Mode.AUTO_VTOL_TAKEOFF
    rig.run(40.0)
    assert rig.world.vehicle(0).vtol_state.name == "FW"


def test_other_system_and_target_ignored(rig: Rig) -> None:
    rig.gcs.send(rig.gcs.mav.command_long_encode(7, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0), rig.addr)
    rig.gcs.send(rig.gcs.mav.command_long_encode(1, 99, 400, 0, 1, 0, 0, 0, 0, 0, 0), rig.addr)
    rig.gcs.msgs.clear()
    rig.run(0.05)
    assert not [m for m in rig.gcs.msgs if m.get_type() == "COMMAND_ACK"]
    assert rig.ep.stats.other_system == 2 and not rig.world.vehicle(0).armed


def test_parameters(rig: Rig) -> None:
    g = rig.gcs
    g.msgs.clear()
    g.send(g.mav.param_request_list_encode(1, 1), rig.addr)
    rig.run(0.02)
    vals = {m.param_id: m for m in g.msgs if m.get_type() == "PARAM_VALUE"}
    assert "MIS_TAKEOFF_ALT" in vals and "COM_OF_LOSS_T" in vals
    assert len(vals) == vals["MIS_TAKEOFF_ALT"].param_count
    g.send(g.mav.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", 25.0, mavlink.MAV_PARAM_TYPE_REAL32), rig.addr)
    g.send(g.mav.param_set_encode(1, 1, b"COM_OF_LOSS_T", 2.0, mavlink.MAV_PARAM_TYPE_REAL32), rig.addr)
    g.send(g.mav.param_set_encode(1, 1, b"COM_OF_LOSS_T", NAN, mavlink.MAV_PARAM_TYPE_REAL32), rig.addr)
    g.send(g.mav.param_set_encode(1, 1, b"FW_AIRSPD_TRIM", 30.0, mavlink.MAV_PARAM_TYPE_REAL32), rig.addr)
    g.msgs.clear()
    rig.run(0.02)
    echoes = [(m.param_id, m.param_value) for m in g.msgs if m.get_type() == "PARAM_VALUE"]
    assert ("MIS_TAKEOFF_ALT", 25.0) in echoes and ("FW_AIRSPD_TRIM", 15.0) in echoes
    assert echoes.count(("COM_OF_LOSS_T", 2.0)) == 2  # the NaN set is refused, the value echoed
    assert rig.world.vehicle(0).params.com_of_loss_t == 2.0
    g.msgs.clear()
    g.send(g.mav.param_request_read_encode(1, 1, b"NAV_LOITER_RAD", -1), rig.addr)
    rig.run(0.02)
    assert rig.last("PARAM_VALUE").param_value == 80.0
    rig.cmd(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert rig.cmd(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN) == A
    rig.run(15.0)
    assert abs(-rig.world.vehicle(0).position_ned[2] - 25.0) < 1.0  # MIS_TAKEOFF_ALT was used


def test_timesync_and_ping(rig: Rig) -> None:
    g = rig.gcs
    g.msgs.clear()
    g.send(g.mav.timesync_encode(0, 123456789), rig.addr)
    g.send(g.mav.ping_encode(42, 7, 0, 0), rig.addr)
    rig.run(0.01)
    assert any(m.get_type() == "TIMESYNC" and m.ts1 == 123456789 and m.tc1 > 0 for m in g.msgs)
    assert any(m.get_type() == "PING" and m.seq == 7 and m.target_system == 245 for m in g.msgs)


def test_answers_whoever_last_talked(rig: Rig) -> None:
    other = Gcs(free_port_block(1))
    try:
        other.send(other.mav.heartbeat_encode(6, 8, 0, 0, 4), rig.addr)
        rig.run(1.5)
        assert other.read() and rig.ep.remote == other.sock.getsockname()
    finally:
        other.close()


def test_signing() -> None:
    key = bytes(range(32))
    r = Rig(key=key)
    try:
        assert r.cmd(400, 1) is None  # unsigned: rejected, no answer
        assert r.ep.stats.rejected_signature >= 1
        wrong = Gcs(free_port_block(1), key=bytes(32))
        wrong.send(wrong.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0), r.addr)
        r.run(0.02)
        assert not r.world.vehicle(0).armed
        wrong.close()
        r.gcs.wire = MavlinkPeer(245, 190, signing_key=key)  # the same ground station, now with the key
        r.gcs.mav = r.gcs.wire.mav
        assert r.cmd(400, 1) == A
        hb = r.last("HEARTBEAT")
        assert hb.get_signed()  # what the vehicle sends is signed with the key (checked by the GCS)
    finally:
        r.close()


def test_fuzz_keeps_serving() -> None:
    r = Rig()
    rng = random.Random(1)
    g = r.gcs
    good = [g.mav.command_long_encode(1, 1, 511, 0, 30, 1000, 0, 0, 0, 0, 0).pack(g.mav),
            g.mav.set_attitude_target_encode(0, 1, 1, 7, (1, 0, 0, 0), 0, 0, 0, 0.5).pack(g.mav),
            g.mav.param_set_encode(1, 1, b"COM_OF_LOSS_T", 1.0, 9).pack(g.mav),
            g.mav.heartbeat_encode(6, 8, 0, 0, 4).pack(g.mav)]
    nan_sp = g.mav.set_attitude_target_encode(0, 1, 1, 7, (NAN, 0, 0, 0), 0, 0, 0, 2.0).pack(g.mav)
    inf = math.inf
    nan_pos = [g.mav.set_position_target_local_ned_encode(0, 1, 1, 1, 0b110111111000, NAN, 0, -5, 0, 0, 0,
                                                          0, 0, 0, 0, 0).pack(g.mav),
               g.mav.set_position_target_local_ned_encode(0, 1, 1, 1, 0b110111000111, 0, 0, 0, inf, 0, 0,
                                                          0, 0, 0, 0, 0).pack(g.mav),
               g.mav.set_position_target_local_ned_encode(0, 1, 1, 1, 0b100111000111, 0, 0, 0, 1, 0, 0,
                                                          0, 0, 0, NAN, 0).pack(g.mav)]
    nan_cmds = [g.mav.command_long_encode(1, 1, c, 0, NAN, NAN, NAN, NAN, NAN, NAN, NAN).pack(g.mav)
                for c in (400, 22, 84, 3000, 176, 511, 512)]
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for k in range(4000):
            kind = k % 5
            if kind == 0:
                data = rng.randbytes(rng.randrange(1, 300))
            elif kind == 1:  # a valid frame with flipped bytes
                b = bytearray(rng.choice(good))
                for _ in range(rng.randrange(1, 4)):
                    b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
                data = bytes(b)
            elif kind == 2:  # truncated
                b = rng.choice(good)
                data = b[: rng.randrange(1, len(b))]
            elif kind == 3:  # an unknown message id with a plausible header
                data = bytes([0xFD, 4, 0, 0, 1, 245, 190, 0xAB, 0xCD, 0x0E]) + rng.randbytes(6)
            elif k % 4 == 0:  # 200 NaN/inf setpoints of both kinds
                data = nan_sp if k % 8 == 0 else rng.choice(nan_pos)
            elif k % 4 == 1:  # 200 commands with NaN parameters
                data = rng.choice(nan_cmds)
            else:  # two good frames in one datagram
                data = rng.choice(good) * 2
            raw.sendto(data, r.addr)
            if k % 50 == 0:
                r.run(0.004)
        r.run(0.1)
        st = r.ep.stats
        assert st.datagrams >= 3900 and st.handler_errors == 0
        assert st.bad_frames > 1000
        assert st.unknown_messages >= 780  # the 800 frames of unknown ids, less any the kernel dropped
        assert 190 <= st.bad_setpoints <= 200  # every NaN/inf setpoint refused, nothing else
        assert 190 <= st.commands_denied <= 200 and st.commands_unsupported == 0  # NaN parameters: DENIED
        s = r.world.state(0)
        assert all(math.isfinite(x) for x in (*s.position_ned_m, *s.velocity_ned_m_s, *s.quat_wxyz))
        assert r.cmd(400, 1) == A  # still serving
        assert r.world.vehicle(0).armed
    finally:
        raw.close()
        r.close()


def test_offboard_loss_failsafe_in_heartbeat() -> None:
    r = Rig(placements=(Placement(alt_agl_m=80.0, airspeed_m_s=15.0),))
    try:
        g = r.gcs
        loss_t = r.world.vehicle(0).params.com_of_loss_t
        for _ in range(20):  # 2 s of attitude setpoints at 10 Hz
            g.send(g.mav.set_attitude_target_encode(0, 1, 1, 7, (1, 0, 0, 0), 0, 0, 0, 0.62), r.addr)
            r.run(0.1)
        assert r.cmd(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == A
        hb = r.last("HEARTBEAT")  # announced at the mode change, with PX4's flags for OFFBOARD
        assert hb.custom_mode == Px4Mode.OFFBOARD.custom_mode == 6 << 16
        assert hb.base_mode == ARMED_AUTO
        g.send(g.mav.set_attitude_target_encode(0, 1, 1, 7, (1, 0, 0, 0), 0, 0, 0, 0.62), r.addr)
        r.run(0.001)
        t_last = r.world.time_s
        g.msgs.clear()
        t_seen = None
        while r.world.time_s < t_last + loss_t + 1.0 and t_seen is None:
            r.run(0.01)
            for m in g.msgs:
                hb = m.get_type() == "HEARTBEAT"
                if hb and Px4Mode.from_custom_mode(m.custom_mode) is Px4Mode.AUTO_RTL:
                    t_seen = r.world.time_s
        assert t_seen is not None and loss_t - 0.05 <= t_seen - t_last <= loss_t + 0.5  # not early, not late
        assert r.world.vehicle(0).mode.name == "RTL"
    finally:
        r.close()


def test_telemetry_of_one_tick_shares_datagrams(rig: Rig) -> None:
    rig.gcs.read()
    sent0 = rig.ep.stats.sent
    raw: list[bytes] = []
    for _ in range(50):
        rig.world.step()
        rig.ep.poll()
        rig.ep.tick()
        while True:
            try:
                raw.append(rig.gcs.sock.recvfrom(65535)[0])
            except BlockingIOError:
                break
    mav = mavlink.MAVLink(None)
    frames = []
    for d in raw:
        mav.buf, mav.buf_index = bytearray(), 0
        msgs = mav.parse_buffer(d) or []
        assert msgs and not any(isinstance(m, mavlink.MAVLink_bad_data) for m in msgs)
        assert len(d) <= 1400 and mav.buf_len() == 0  # whole frames only, within one MTU
        frames.append(len(msgs))
    assert max(frames) > 1 and sum(frames) > len(raw)  # fewer datagrams than messages
    assert sum(frames) == rig.ep.stats.sent - sent0  # every message sent arrived


def _near(a: tuple[float, ...], b: tuple[float, ...], tol: float) -> bool:
    return max(abs(x - y) for x, y in zip(a, b, strict=True)) <= tol


def test_telemetry_contents_are_the_vehicle_state() -> None:
    """Every streamed message, read right after the tick that sent it, carries that tick's state in
    PX4's units and frames (LOCAL_POSITION_NED about the vehicle's own home, GLOBAL_POSITION_INT in
    1e-7 deg / mm / cm/s / cdeg)."""
    r = Rig(placements=(Placement(alt_agl_m=80.0, airspeed_m_s=15.0),))
    try:
        w, ep, g = r.world, r.ep, r.gcs
        v = w.vehicle(0)
        hn, he, hd = v.home_ned
        home_lat, home_lon, home_alt = w.ltp.to_geodetic(hn, he, hd)
        seen: set[str] = set()
        for _ in range(300):  # 1.25 s: every stream at least once (HOME_POSITION is asked for)
            w.step()
            if w.steps % 100 == 0:
                g.send(g.mav.command_long_encode(1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0), r.addr)
            ep.poll()
            ep.tick()
            s = w.state(0)
            n, e, d = s.position_ned_m
            vn, ve, vd = s.velocity_ned_m_s
            for m in g.read():
                k = m.get_type()
                seen.add(k)
                if k == "ATTITUDE":
                    assert m.time_boot_ms == int(s.time_s * 1000)
                    assert _near((m.roll, m.pitch, m.yaw), s.euler_rad, 1e-6)
                    assert _near((m.rollspeed, m.pitchspeed, m.yawspeed), s.rates_body_rad_s, 1e-6)
                elif k == "ATTITUDE_QUATERNION":
                    assert _near((m.q1, m.q2, m.q3, m.q4), s.quat_wxyz, 1e-6)
                elif k == "LOCAL_POSITION_NED":
                    assert math.dist((m.x, m.y, m.z), (n - hn, e - he, d - hd)) < 1e-4
                    assert math.dist((m.vx, m.vy, m.vz), (vn, ve, vd)) < 1e-5
                elif k == "GLOBAL_POSITION_INT":
                    assert abs(m.lat - s.lat_deg * 1e7) <= 0.5 and abs(m.lon - s.lon_deg * 1e7) <= 0.5
                    assert abs(m.alt - s.alt_msl_m * 1000) <= 0.5
                    assert abs(m.relative_alt - (s.alt_msl_m - home_alt) * 1000) <= 1.0
                    assert _near((m.vx, m.vy, m.vz), (100 * vn, 100 * ve, 100 * vd), 0.5)
                    assert abs(math.remainder(m.hdg / 100 - math.degrees(s.euler_rad[2]), 360)) <= 0.005
                elif k == "HOME_POSITION":
                    assert _near((m.latitude, m.longitude), (home_lat * 1e7, home_lon * 1e7), 0.5)
                    assert abs(m.altitude - home_alt * 1000) <= 0.5 and (m.x, m.y, m.z) == (0, 0, 0)
                elif k == "VFR_HUD":
                    assert abs(m.airspeed - s.airspeed_m_s) < 1e-4
                    assert abs(m.groundspeed - math.hypot(vn, ve)) < 1e-4
                    assert abs(m.alt - s.alt_msl_m) < 1e-3 and abs(m.climb + vd) < 1e-5
                    assert m.throttle == round(100 * s.throttle)
                    assert abs(math.remainder(m.heading - math.degrees(s.euler_rad[2]), 360)) <= 0.5
                elif k == "ALTITUDE":
                    assert abs(m.altitude_amsl - s.alt_msl_m) < 1e-3
                    assert abs(m.altitude_relative - (s.alt_msl_m - home_alt)) < 1e-3
                    assert abs(m.altitude_local - (hd - d)) < 1e-3  # up, about the local origin (home)
                    assert abs(m.bottom_clearance - s.alt_agl_m) < 1e-3
                elif k == "GPS_RAW_INT":
                    assert m.fix_type == 3 and m.satellites_visible > 5
                    assert abs(m.lat - s.lat_deg * 1e7) <= 0.5 and abs(m.alt - s.alt_msl_m * 1000) <= 0.5
                    assert abs(m.vel - math.hypot(vn, ve) * 100) <= 1.0
                    assert abs(math.remainder(m.cog / 100 - math.degrees(math.atan2(ve, vn)), 360)) <= 0.01
                elif k == "EXTENDED_SYS_STATE":
                    assert (m.vtol_state, m.landed_state) == (mavlink.MAV_VTOL_STATE_FW,
                                                              mavlink.MAV_LANDED_STATE_IN_AIR)
                elif k == "HEARTBEAT":
                    assert m.base_mode == ARMED_AUTO
                    assert m.custom_mode == Px4Mode.AUTO_LOITER.custom_mode
                    assert m.system_status == mavlink.MAV_STATE_ACTIVE
                elif k == "SYS_STATUS":
                    bit = mavlink.MAV_SYS_STATUS_PREARM_CHECK
                    assert m.onboard_control_sensors_present & m.onboard_control_sensors_enabled & bit
                    assert m.onboard_control_sensors_health & bit
        assert seen >= {"ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                        "HOME_POSITION", "VFR_HUD", "ALTITUDE", "GPS_RAW_INT", "EXTENDED_SYS_STATE",
                        "HEARTBEAT", "SYS_STATUS", "TIMESYNC"}, seen
    finally:
        r.close()


def _stream(r: Rig, seconds: float, make: Callable[[], mavlink.MAVLink_message], hz: float = 10.0) -> None:
    for _ in range(round(seconds * hz)):
        r.gcs.send(make(), r.addr)
        r.run(1.0 / hz)


def test_offboard_entry_needs_a_flowing_stream_of_what_the_flight_follows() -> None:
    r = Rig(placements=(Placement(alt_agl_m=80.0, airspeed_m_s=15.0),))
    try:
        g = r.gcs
        att = lambda: g.mav.set_attitude_target_encode(0, 1, 1, 7, (1, 0, 0, 0), 0, 0, 0, 0.62)  # noqa: E731
        vel = lambda: g.mav.set_position_target_local_ned_encode(  # noqa: E731
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111000111, 0, 0, 0, 15, 0, 0, 0, 0, 0, 0, 0)
        loss_t = r.world.vehicle(0).params.com_of_loss_t
        offboard = (mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0)
        _stream(r, 2.0, vel)  # velocity-only: PX4 does not follow it in fixed-wing flight
        assert r.cmd(*offboard) == D
        _stream(r, 0.2, att)  # an attitude stream just started: too young
        assert r.cmd(*offboard) == D
        _stream(r, 2.0, att)
        r.run(loss_t + 0.3)  # ... and then stopped for longer than COM_OF_LOSS_T
        assert r.cmd(*offboard) == D
        _stream(r, 2.0, att)  # flowing again
        assert r.cmd(*offboard) == A
        assert r.world.vehicle(0).mode.name == "OFFBOARD"
        assert r.ep.stats.setpoints >= 60 and r.ep.stats.bad_setpoints == 0
    finally:
        r.close()


POS_ONLY = 0b110111111000  # SET_POSITION_TARGET_LOCAL_NED type_mask: position only (yaw kept)


def test_position_setpoints_followed_in_multicopter_flight(rig: Rig) -> None:
    g = rig.gcs
    assert rig.cmd(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == A
    assert rig.cmd(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, rig.ep._home_alt() + 15.0) == A
    assert rig.run_until(lambda: rig.world.vehicle(0).mode.name == "HOLD", 30.0)
    target = (12.0, -8.0, -15.0)  # PX4's local frame: about this vehicle's home

    def pos() -> mavlink.MAVLink_message:
        return g.mav.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POS_ONLY,
                                                          *target, 0, 0, 0, 0, 0, 0, 0, 0)

    _stream(rig, 1.0, pos)
    assert rig.cmd(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == A
    _stream(rig, 12.0, pos)
    lp = rig.last("LOCAL_POSITION_NED")
    assert math.dist((lp.x, lp.y, lp.z), target) < 1.0 and math.hypot(lp.vx, lp.vy) < 0.5
    # a frame the vehicle does not fly (global) is refused and counted, the target stands
    n0 = rig.ep.stats.bad_setpoints
    g.send(g.mav.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_GLOBAL, POS_ONLY,
                                                      0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0), rig.addr)
    _stream(rig, 1.0, pos)
    assert rig.ep.stats.bad_setpoints == n0 + 1
    lp = rig.last("LOCAL_POSITION_NED")
    assert math.dist((lp.x, lp.y, lp.z), target) < 1.0


def test_parameters_by_index_and_integer_bytewise(rig: Rig) -> None:
    g = rig.gcs
    g.msgs.clear()
    g.send(g.mav.param_request_list_encode(1, 1), rig.addr)
    rig.run(0.02)
    listed = [m for m in g.msgs if m.get_type() == "PARAM_VALUE"]
    assert [m.param_index for m in listed] == list(range(listed[0].param_count))
    idx = {m.param_id: m.param_index for m in listed}
    g.msgs.clear()
    g.send(g.mav.param_request_read_encode(1, 1, b"", idx["COM_OBL_RC_ACT"]), rig.addr)
    rig.run(0.02)
    m = rig.last("PARAM_VALUE")
    assert (m.param_id, m.param_type) == ("COM_OBL_RC_ACT", mavlink.MAV_PARAM_TYPE_INT32)
    assert struct.unpack("<i", struct.pack("<f", m.param_value))[0] == 3  # RTL, as PX4's default

    def as_float(i: int) -> float:
        return struct.unpack("<f", struct.pack("<i", i))[0]

    for value, expect in ((4, 4), (1, 4), (5, 5)):  # 1 (altitude mode) is not simulated: refused
        g.msgs.clear()
        g.send(g.mav.param_set_encode(1, 1, b"COM_OBL_RC_ACT", as_float(value), mavlink.MAV_PARAM_TYPE_INT32),
               rig.addr)
        rig.run(0.02)
        m = rig.last("PARAM_VALUE")
        assert struct.unpack("<i", struct.pack("<f", m.param_value))[0] == expect
    assert rig.world.vehicle(0).params.com_obl_rc_act.name == "HOLD"
    g.msgs.clear()
    g.send(g.mav.param_request_read_encode(1, 1, b"NO_SUCH_PARAM", -1), rig.addr)
    rig.run(0.02)
    assert not any(m.get_type() == "PARAM_VALUE" for m in g.msgs)  # PX4 does not answer unknown names


def test_start_up_parameters_are_set_as_param_set_would_and_read_back() -> None:
    world = World(WorldConfig())
    base = free_port_block(2)
    gcs = Gcs(base)
    cfg = EndpointConfig(local_port=base + 1, remote_port=base,
                         params={"COM_OF_LOSS_T": 4.0, "COM_OBL_RC_ACT": 4, "MIS_TAKEOFF_ALT": 35.0})
    ep = VehicleEndpoint(world, 0, cfg)
    try:
        p = world.vehicle(0).params
        assert p.com_of_loss_t == 4.0 and p.com_obl_rc_act is FailsafeAction.LAND  # PX4's 4 = land
        gcs.send(gcs.mav.param_request_read_encode(1, 1, b"MIS_TAKEOFF_ALT", -1), ("127.0.0.1", base + 1))
        gcs.send(gcs.mav.param_request_read_encode(1, 1, b"COM_OF_LOSS_T", -1), ("127.0.0.1", base + 1))
        for _ in range(20):
            world.step()
            ep.poll()
            ep.tick()
        gcs.read()
        got = {m.param_id: m.param_value for m in gcs.msgs if m.get_type() == "PARAM_VALUE"}
        assert got == {"MIS_TAKEOFF_ALT": 35.0, "COM_OF_LOSS_T": 4.0}
    finally:
        ep.close()
        gcs.close()


@pytest.mark.parametrize(("params", "words"), [
    ({"NOSUCH": 1.0}, "'NOSUCH' is not a writable parameter"),
    ({"FW_AIRSPD_TRIM": 15.0}, "'FW_AIRSPD_TRIM' is not a writable parameter"),  # the airframe's
    ({"COM_OF_LOSS_T": 0.0}, "COM_OF_LOSS_T must be a number in [0.05, 60]"),
    ({"COM_OF_LOSS_T": NAN}, "COM_OF_LOSS_T must be a number in [0.05, 60]"),
    ({"COM_OF_LOSS_T": True}, "COM_OF_LOSS_T must be a number in [0.05, 60]"),
    ({"COM_OBL_RC_ACT": 3.5}, "COM_OBL_RC_ACT must be an integer in [3, 5]"),
])
def test_bad_start_up_parameters_are_refused_by_name(params: dict[str, float], words: str) -> None:
    with pytest.raises(EndpointConfigError, match=re.escape(words)):
        EndpointConfig(params=params)
