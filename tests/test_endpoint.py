"""The MAVLink endpoint, driven in-process (the test steps the world): every command and its ACK,
PX4 encodings, parameters, signing, fuzzing, and the offboard-loss failsafe in HEARTBEAT."""

from __future__ import annotations

import math
import random
import socket
import time

import pytest
from mavlink_helpers import Gcs, free_port_block
from pymavlink.dialects.v20 import common as mavlink

from sim.endpoint import EndpointConfig, Px4Mode, StreamRates, VehicleEndpoint
from sim.world import Placement, World, WorldConfig

NAN = math.nan


class Rig:
    def __init__(self, placements: tuple[Placement, ...] = (), key: bytes | None = None,
                 gcs_key: bytes | None = None) -> None:
        self.world = World(WorldConfig(placements=placements) if placements else WorldConfig())
        base = free_port_block(2)
        self.gcs = Gcs(base, gcs_key)
        self.ep = VehicleEndpoint(self.world, 0, EndpointConfig(local_port=base + 1, remote_port=base,
                                                                 signing_key=key))
        self.addr = ("127.0.0.1", base + 1)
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
    rates = StreamRates()
    for name, hz in (("ATTITUDE", rates.attitude), ("GLOBAL_POSITION_INT", rates.global_position_int),
                     ("LOCAL_POSITION_NED", rates.local_position_ned), ("VFR_HUD", rates.vfr_hud),
                     ("EXTENDED_SYS_STATE", rates.extended_sys_state), ("GPS_RAW_INT", rates.gps_raw_int),
                     ("ALTITUDE", rates.altitude), ("TIMESYNC", rates.timesync)):
        assert abs(counts[name] - 2.0 * hz) <= 2, (name, counts[name])
    ess = rig.last("EXTENDED_SYS_STATE")
    assert (ess.vtol_state, ess.landed_state) == (3, 1)  # MC, on ground
    g = rig.last("GLOBAL_POSITION_INT")
    assert abs(g.lat * 1e-7 - 47.397742) < 1e-6 and abs(g.relative_alt) < 50


def test_every_command_and_its_ack(rig: Rig) -> None:
    c = rig.cmd
    assert c(mavlink.MAV_CMD_DO_VTOL_TRANSITION, 4) == D  # disarmed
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
    assert c(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == A
    assert c(mavlink.MAV_CMD_NAV_LAND) == A
    assert c(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_VFR_HUD, 20000) == A
    assert c(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 20000) == D
    assert c(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, NAN, 20000) == D
    assert c(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == A
    av = rig.last("AUTOPILOT_VERSION")
    assert av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert c(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION) == A
    assert c(mavlink.MAV_CMD_REQUEST_MESSAGE, 60000) == D
    assert c(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) == A
    assert c(mavlink.MAV_CMD_GET_HOME_POSITION) == A
    assert c(mavlink.MAV_CMD_DO_SET_SERVO, 1, 1500) == U
    assert c(31337) == U
    rig.gcs.msgs.clear()
    rig.run(1.0)
    assert sum(m.get_type() == "VFR_HUD" for m in rig.gcs.msgs) >= 45  # 50 Hz now
    st = rig.ep.stats
    assert st.commands_unsupported == 2 and st.commands_denied >= 10 and st.handler_errors == 0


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
        r.gcs.mav.signing.secret_key = key
        r.gcs.mav.signing.sign_outgoing = True
        # pymavlink records a stream's timestamp before checking the hash: start past the forger's
        r.gcs.mav.signing.timestamp = int((time.time() - 1420070400) * 100_000) + 100_000
        assert r.cmd(400, 1) == A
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
            else:
                data = nan_sp if k % 2 else rng.choice(good) * 2
            raw.sendto(data, r.addr)
            if k % 50 == 0:
                r.run(0.004)
        r.run(0.1)
        st = r.ep.stats
        assert st.datagrams >= 3900 and st.handler_errors == 0
        assert st.bad_frames > 1000 and st.bad_setpoints > 100
        assert st.unknown_messages + st.bad_frames > 1500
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
        assert t_seen is not None and t_seen - t_last <= loss_t + 0.5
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
