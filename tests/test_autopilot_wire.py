"""MAVLink's integer fields as the endpoint and the logs fill them (autopilot.wire)."""

from __future__ import annotations

import math

from autopilot.wire import clamp_i16, clamp_i32, deg_e7


def test_clamps_round_saturate_and_zero_non_finite_values() -> None:
    assert clamp_i16(1234.5) == 1234 and clamp_i16(-1234.6) == -1235  # round half to even, as round()
    assert (clamp_i16(1e9), clamp_i16(-1e9)) == (32767, -32768)
    assert (clamp_i32(1e12), clamp_i32(-1e12)) == (2**31 - 1, -(2**31))
    for bad in (math.nan, math.inf, -math.inf):
        assert clamp_i16(bad) == 0 and clamp_i32(bad) == 0


def test_deg_e7() -> None:
    assert deg_e7(47.397742) == 473977420
    assert deg_e7(-8.5) == -85000000


def test_peer_packs_with_sequence_numbers_and_parses_per_datagram() -> None:
    from autopilot.wire import MavlinkPeer

    a, b = MavlinkPeer(1, 1), MavlinkPeer(245, 190)
    frames = [a.pack(a.mav.heartbeat_encode(22, 12, 0, 0, 3)) for _ in range(3)]
    assert [f[4] for f in frames] == [0, 1, 2]  # MAVLink 2 header: the sequence number is byte 4
    msgs = b.parse(b"".join(frames))  # several frames share a datagram
    assert msgs is not None and [m.get_seq() for m in msgs] == [0, 1, 2] and not b.truncated
    assert b.parse(frames[0][:-3]) == [] and b.truncated  # a frame cut short ...
    msgs = b.parse(frames[1])  # ... does not swallow the next datagram
    assert msgs is not None and [m.get_type() for m in msgs] == ["HEARTBEAT"] and not b.truncated
    for _ in range(256):
        a.pack(a.mav.heartbeat_encode(22, 12, 0, 0, 3))
    assert a.mav.seq == (3 + 256) % 256


def test_peer_signing() -> None:
    from pymavlink.dialects.v20 import common as mavlink

    from autopilot.wire import MavlinkPeer

    key = bytes(range(32))
    signed, strict, lax = MavlinkPeer(1, 1, signing_key=key), MavlinkPeer(2, 1, signing_key=key), \
        MavlinkPeer(3, 1, signing_key=key, accept_unsigned=True)
    plain = MavlinkPeer(4, 1)
    frame = signed.pack(signed.mav.heartbeat_encode(22, 12, 0, 0, 3))
    assert frame[2] & 0x01  # incompat_flags: MAVLINK_IFLAG_SIGNED
    got = strict.parse(frame)
    assert got is not None and [m.get_type() for m in got] == ["HEARTBEAT"]
    unsigned = plain.pack(plain.mav.heartbeat_encode(22, 12, 0, 0, 3))
    got = strict.parse(unsigned)
    assert got is not None and len(got) == 1 and isinstance(got[0], mavlink.MAVLink_bad_data)
    got = lax.parse(unsigned)
    assert got is not None and [m.get_type() for m in got] == ["HEARTBEAT"]
