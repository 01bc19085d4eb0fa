"""MAVLink 2 signing (autopilot.signing, autopilot.wire): the signature is checked before a stream's
timestamp, so a forged frame cannot lock a genuine peer out, on the vehicle's endpoint and on the
flight client's link; replays, unsigned and wrongly keyed frames are refused; the signature is the
spec's, checked against frames built and signed here byte by byte with hashlib."""

from __future__ import annotations

import hashlib
import socket
import struct
import time
from collections.abc import Callable, Iterator

import pytest
from mavlink_helpers import Gcs, free_port_block
from pymavlink.dialects.v20 import common as mavlink

from autopilot.signing import NEW_STREAM_WINDOW, Rejection, SigningState, frame_signature, signing_timestamp
from autopilot.wire import MavlinkPeer, SignatureRejected
from missions.link import MavlinkLink
from sim.endpoint import EndpointConfig, VehicleEndpoint
from sim.world import World, WorldConfig

KEY = bytes(range(32))
OTHER_KEY = bytes(32)
TEN_YEARS = 10 * 365 * 86400 * 100_000  # in signing units (10 µs)
GARBAGE = b"\xa5\x5a\xde\xad\xbe\xef"
A = mavlink.MAV_RESULT_ACCEPTED
ARM, DISARM = (1.0, 0.0)


# ------------------------------------------------------------------ frames built by hand
def _x25(data: bytes) -> int:
    """MAVLink's CRC-16/MCRF4XX (X.25), written out here rather than taken from pymavlink."""
    crc = 0xFFFF
    for b in data:
        tmp = (b ^ crc) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


def _heartbeat_frame(key: bytes, link_id: int, timestamp: int, sysid: int = 245, compid: int = 190,
                     seq: int = 7) -> bytes:
    """A signed MAVLink 2 HEARTBEAT (id 0, CRC extra 50): custom_mode 0x03040000, type 22, autopilot
    12, base_mode 1, system_status 3, version 3; signed as the spec says, with hashlib."""
    payload = struct.pack("<IBBBBB", 0x03040000, 22, 12, 1, 3, 3)
    header = bytes([0xFD, len(payload), 0x01, 0x00, seq, sysid, compid, 0, 0, 0])
    crc = _x25(header[1:] + payload + bytes([50]))
    signed_part = (header + payload + struct.pack("<H", crc)
                   + bytes([link_id]) + timestamp.to_bytes(6, "little"))
    return signed_part + hashlib.sha256(key + signed_part).digest()[:6]


def _now_ts() -> int:
    return signing_timestamp(time.time())


def test_signature_is_the_first_48_bits_of_sha256_of_key_and_frame() -> None:
    ts = _now_ts()
    frame = _heartbeat_frame(KEY, 2, ts)
    plain = mavlink.MAVLink(None)  # no key: pymavlink only frames and decodes (our framing is right)
    (m,) = plain.parse_buffer(frame) or []
    assert (m.get_type(), m.type, m.autopilot, m.custom_mode, m.get_srcSystem()) == ("HEARTBEAT", 22, 12,
                                                                                     0x03040000, 245)
    assert frame_signature(KEY, frame[:-6]) == frame[-6:]
    assert SigningState(KEY).verify(frame) is None
    (got,) = MavlinkPeer(1, 1, signing_key=KEY).parse(frame) or []
    assert got.get_type() == "HEARTBEAT" and got.get_signed() and got.get_link_id() == 2
    assert SigningState(OTHER_KEY).verify(frame) is Rejection.BAD_SIGNATURE
    # any byte of the signed block changed (the CRC does not cover it): the signature no longer holds
    for at in (-13, -12, -7, -6, -1):  # link id, timestamp (low, high byte), signature (first, last)
        bent = bytearray(frame)
        bent[at] ^= 0x01
        assert SigningState(KEY).verify(bytes(bent)) is Rejection.BAD_SIGNATURE, at


def test_outgoing_frames_are_signed_on_the_link_id_with_timestamps_that_never_go_back() -> None:
    now = [1.7e9]
    peer = MavlinkPeer(245, 190, signing_key=KEY, link_id=3, clock=lambda: now[0])

    def sent() -> tuple[bytes, int]:
        frame = peer.pack(peer.mav.heartbeat_encode(6, 8, 0, 0, 4))
        return frame, int.from_bytes(frame[-12:-6], "little")

    frame, ts0 = sent()
    assert frame[2] & 0x01 and frame[-13] == 3
    assert frame[-6:] == hashlib.sha256(KEY + frame[:-6]).digest()[:6]
    assert signing_timestamp(now[0]) <= ts0 <= signing_timestamp(now[0]) + 1
    assert sent()[1] == ts0 + 1  # the clock has not moved: one more per frame
    now[0] += 100.0
    assert sent()[1] == signing_timestamp(now[0])  # never behind the clock
    ts = sent()[1]
    now[0] -= 200.0
    assert sent()[1] == ts + 1  # a clock stepped back does not take the timestamps with it


# ------------------------------------------------------------------ the rules, unit by unit
def test_a_forged_far_future_frame_changes_nothing() -> None:
    st = SigningState(KEY)
    ts = _now_ts()
    assert st.verify(_heartbeat_frame(KEY, 0, ts)) is None
    before, local = dict(st.streams), st.local_timestamp()
    forged = _heartbeat_frame(OTHER_KEY, 0, ts + TEN_YEARS)[:-6] + GARBAGE
    assert st.verify(forged) is Rejection.BAD_SIGNATURE
    assert dict(st.streams) == before and st.local_timestamp() < ts + TEN_YEARS
    assert st.local_timestamp() - local < 100_000  # only the clock moved it
    assert st.verify(_heartbeat_frame(KEY, 0, ts + 1)) is None  # the genuine peer goes on
    # a new stream forged the same way is not added either
    assert st.verify(_heartbeat_frame(OTHER_KEY, 9, ts + TEN_YEARS)) is Rejection.BAD_SIGNATURE
    assert (9, 245, 190) not in st.streams


def test_timestamps_per_stream_replays_and_the_new_stream_window() -> None:
    now = [1.7e9]
    st = SigningState(KEY, clock=lambda: now[0])
    t = signing_timestamp(now[0])
    assert st.verify(_heartbeat_frame(KEY, 0, t)) is None
    assert st.streams == {(0, 245, 190): t}
    assert st.verify(_heartbeat_frame(KEY, 0, t)) is Rejection.REPLAY  # the same frame again
    assert st.verify(_heartbeat_frame(KEY, 0, t - 5)) is Rejection.REPLAY  # older
    assert st.verify(_heartbeat_frame(KEY, 0, t + 1)) is None
    # a new stream (another link id, or component) may be up to one minute behind, no more
    assert st.verify(_heartbeat_frame(KEY, 1, t - NEW_STREAM_WINDOW - 1)) is Rejection.STALE_STREAM
    assert (1, 245, 190) not in st.streams
    assert st.verify(_heartbeat_frame(KEY, 1, t - NEW_STREAM_WINDOW + 100)) is None  # its own stream:
    assert st.streams[(0, 245, 190)] == t + 1  # link 0's is untouched
    assert st.verify(_heartbeat_frame(KEY, 0, t - 59 * 100_000, compid=191)) is None
    # a genuine peer ahead of us moves our timestamp (and so what we send and the window) on
    ahead = t + 3600 * 100_000
    assert st.verify(_heartbeat_frame(KEY, 2, ahead)) is None
    assert st.local_timestamp() == ahead and st.next_timestamp() == ahead + 1
    assert st.verify(_heartbeat_frame(KEY, 3, t)) is Rejection.STALE_STREAM  # an hour behind ours now


def test_unsigned_frames_and_accept_unsigned() -> None:
    plain = MavlinkPeer(245, 190)
    v2 = plain.pack(plain.mav.heartbeat_encode(6, 8, 0, 0, 4))
    v1 = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
    v1.WIRE_PROTOCOL_VERSION = "1.0"
    frame_v1 = v1.heartbeat_encode(6, 8, 0, 0, 4).pack(v1, force_mavlink1=True)
    assert frame_v1[0] == 0xFE
    st = SigningState(KEY)
    assert st.verify(v2) is Rejection.UNSIGNED and st.verify(frame_v1) is Rejection.UNSIGNED
    strict = MavlinkPeer(1, 1, signing_key=KEY)
    for frame in (v2, frame_v1):
        (got,) = strict.parse(frame) or []
        assert isinstance(got, SignatureRejected) and got.rejection is Rejection.UNSIGNED
        assert got.reason == "signature: unsigned"
    lax = MavlinkPeer(1, 1, signing_key=KEY, accept_unsigned=True)
    forged = _heartbeat_frame(OTHER_KEY, 0, _now_ts() + TEN_YEARS)
    for frame in (v2, forged):  # delivered, as unsigned; the forged timestamp is not taken
        (got,) = lax.parse(frame) or []
        assert got.get_type() == "HEARTBEAT" and not got.get_signed()
    assert lax.signing is not None and dict(lax.signing.streams) == {}


# ------------------------------------------------------------------ the attack, over UDP
def _forged(command: int, p1: float, *, sysid: int, compid: int, link_id: int) -> bytes:
    """A COMMAND_LONG from (``link_id``, ``sysid``, ``compid``) ten years in the future, its signature
    garbage: what anyone on the network can send."""
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.link_id = OTHER_KEY, True, link_id
    mav.signing.timestamp = _now_ts() + TEN_YEARS
    frame = mav.command_long_encode(1, 1, command, 0, p1, 0, 0, 0, 0, 0, 0).pack(mav)
    return frame[:-6] + GARBAGE


class SignedRig:
    """Vehicle 0's endpoint with the key, stepped by the test, and a ground station (245/190, link id
    0) with the key on a free port."""

    def __init__(self) -> None:
        self.world = World(WorldConfig())
        base = free_port_block(2)
        self.gcs = Gcs(base, KEY)
        try:
            self.ep = VehicleEndpoint(self.world, 0, EndpointConfig(local_port=base + 1, remote_port=base,
                                                                     signing_key=KEY))
        except BaseException:
            self.gcs.close()
            raise
        self.addr = ("127.0.0.1", base + 1)
        self.run(0.05)

    def run(self, seconds: float) -> None:
        end = self.world.time_s + seconds
        while self.world.time_s < end:
            self.world.step()
            self.ep.poll()
            self.ep.tick()
            self.gcs.read()

    def genuine(self, command: int, p1: float) -> bytes:
        return self.gcs.wire.pack(self.gcs.mav.command_long_encode(1, 1, command, 0, p1, 0, 0, 0, 0, 0, 0))

    def acks_to(self, frame: bytes) -> list[int]:
        """Send ``frame`` from the ground station's socket; the results of the COMMAND_ACKs it got."""
        self.gcs.msgs.clear()
        self.gcs.sock.sendto(frame, self.addr)
        self.run(0.04)
        return [m.result for m in self.gcs.msgs if m.get_type() == "COMMAND_ACK"]

    @property
    def armed(self) -> bool:
        return self.world.vehicle(0).armed

    def close(self) -> None:
        self.ep.close()
        self.gcs.close()


@pytest.fixture
def signed() -> Iterator[SignedRig]:
    r = SignedRig()
    yield r
    r.close()


@pytest.mark.parametrize("heard_before", [False, True])
def test_a_forged_packet_does_not_lock_the_ground_station_out(signed: SignedRig, heard_before: bool) -> None:
    """One forged ARM with the GCS's (link id, system, component), a timestamp ten years ahead and a
    garbage signature, whether the GCS's stream is new or already heard: refused, and the genuinely
    signed ARM after it is ACKed (pymavlink's check_signature stored the forged timestamp first and
    refused it as old)."""
    r = signed
    st = r.ep.stats
    if heard_before:
        r.gcs.send(r.gcs.mav.heartbeat_encode(6, 8, 0, 0, 4), r.addr)
        r.run(0.02)
        assert st.messages == 1 and st.rejected_signature == 0
    assert r.acks_to(_forged(400, ARM, sysid=245, compid=190, link_id=0)) == []
    assert not r.armed
    assert (st.rejected_signature, st.rejected_bad_signature) == (1, 1)
    assert r.acks_to(r.genuine(400, ARM)) == [A]
    assert r.armed
    assert st.rejected_signature == 1


def test_replayed_unsigned_and_wrongly_keyed_packets_are_refused(signed: SignedRig) -> None:
    r = signed
    st = r.ep.stats
    arm = r.genuine(400, ARM)
    assert r.acks_to(arm) == [A] and r.armed
    assert r.acks_to(r.genuine(400, DISARM)) == [A] and not r.armed
    assert r.acks_to(arm) == [] and not r.armed  # the captured ARM, sent again: refused
    assert st.rejected_replay == 1
    unsigned, wrong = MavlinkPeer(245, 190), MavlinkPeer(245, 190, signing_key=OTHER_KEY)
    assert r.acks_to(unsigned.pack(unsigned.mav.command_long_encode(1, 1, 400, 0, ARM, *[0] * 6))) == []
    assert st.rejected_unsigned == 1
    assert r.acks_to(wrong.pack(wrong.mav.command_long_encode(1, 1, 400, 0, ARM, *[0] * 6))) == []
    assert st.rejected_bad_signature == 1 and not r.armed
    assert (st.rejected_signature, st.rejected_stale_stream) == (3, 0)
    assert r.acks_to(r.genuine(400, ARM)) == [A] and r.armed  # none of it disturbed the genuine stream


def test_a_forged_vehicle_packet_does_not_cut_the_link_off_its_vehicle() -> None:
    """The client side: a forged frame claiming to be the vehicle (system 1, component 1, the API
    link's id 0), ten years ahead, garbage signature, sent to the link's port: refused alone, and the
    vehicle's telemetry goes on arriving; a genuine vehicle frame replayed is refused."""
    world = World(WorldConfig())
    base = free_port_block(2)
    link = MavlinkLink(1, ports=(base,), signing_key=KEY)
    try:
        ep = VehicleEndpoint(world, 0, EndpointConfig(local_port=base + 1, remote_port=base, signing_key=KEY))
    except BaseException:
        link.close()
        raise

    def run(until: Callable[[], bool], max_s: float) -> bool:
        end = world.time_s + max_s
        while world.time_s < end:
            world.step()
            ep.poll()
            ep.tick()
            link.pump()
            if until():
                return True
        return False

    to_link = ("127.0.0.1", base)
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # anyone on the network
    try:
        assert run(lambda: link.heard(0), 3.0)
        tel = link.telemetry(0)
        assert tel is not None
        t0, bad0 = tel.time_s, link.bad_datagrams(0)
        raw.sendto(_forged(400, ARM, sysid=1, compid=1, link_id=0), to_link)

        def fresh() -> bool:
            t = link.telemetry(0)
            return t is not None and t.time_s > t0 + 1.0

        assert run(fresh, 2.0), "the vehicle's telemetry stopped after the forged frame"
        assert link.bad_datagrams(0) == bad0 + 1 and not link.is_stale(0)
        # a genuine frame of the vehicle's (its key; its own stream, link id 5), then the same again
        vehicle = MavlinkPeer(1, 1, signing_key=KEY, link_id=5)
        text = vehicle.pack(vehicle.mav.statustext_encode(mavlink.MAV_SEVERITY_INFO, b"genuine"))
        link.status_texts(0)
        for _ in range(2):
            raw.sendto(text, to_link)
            run(lambda: False, 0.02)
        assert [s for _, _, s in link.status_texts(0)] == ["genuine"]
        assert link.bad_datagrams(0) == bad0 + 2
    finally:
        raw.close()
        ep.close()
        link.close()
