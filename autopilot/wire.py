"""What the autopilot puts on the wire: MAVLink 2 over UDP datagrams, and its integer fields.

:class:`MavlinkPeer` is one end of a conversation (the simulated firmware's endpoint, the flight
client's link, a test's ground station): a parser that starts afresh at every datagram, since
frames never span datagrams, a packer that counts the sequence number, and optional signing. It
holds no socket: each side owns its own. This is the one module of ``autopilot`` that imports a
MAVLink library, as PX4's ``mavlink`` module is part of its autopilot.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable
from types import MappingProxyType

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["SIGNING_EPOCH", "MavlinkPeer", "clamp_i16", "clamp_i32", "deg_e7", "param_value"]

SIGNING_EPOCH = 1420070400  # MAVLink 2 signing timestamps count 10 µs since 2015-01-01 (Unix time)


class MavlinkPeer:
    """MAVLink 2 framing for one UDP peer, sending as ``system_id``/``component_id``.

    With a 32-byte ``signing_key`` every outgoing frame is signed on ``link_id``, and incoming frames
    must be signed with the same key unless ``accept_unsigned``; the signing timestamp starts at
    ``clock()`` (Unix seconds). ``mav`` is the pymavlink object, for encoding messages.
    """

    def __init__(self, system_id: int, component_id: int, *, signing_key: bytes | None = None,
                 link_id: int = 0, accept_unsigned: bool = False,
                 clock: Callable[[], float] = time.time) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        if signing_key is not None:
            s = self.mav.signing
            s.secret_key = signing_key
            s.sign_outgoing = True
            s.link_id = link_id
            s.allow_unsigned_callback = lambda _mav, _msgid: accept_unsigned
            s.timestamp = int((clock() - SIGNING_EPOCH) * 100_000)

    def pack(self, msg: mavlink.MAVLink_message) -> bytes:
        """``msg`` as one frame with the next sequence number (signed if signing is on)."""
        buf: bytes = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return buf

    def parse(self, data: bytes) -> list[mavlink.MAVLink_message] | None:
        """Every frame of one datagram, bad ones as ``MAVLink_bad_data``; None when the parser itself
        failed on it (garbage from the network). A truncated frame at the end is not carried over to
        the next datagram: :attr:`truncated` tells of it."""
        mav = self.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False
        try:
            return mav.parse_buffer(data) or []
        except Exception:  # the parser is third-party: nothing it raises may stop the caller
            return None

    @property
    def truncated(self) -> bool:
        """The last datagram parsed ended inside a frame."""
        return bool(self.mav.buf_len() > 0)


def clamp_i16(x: float) -> int:
    """``x`` rounded into an int16 field (e.g. cm/s velocities); a non-finite value becomes 0."""
    if not math.isfinite(x):
        return 0
    return max(-32768, min(32767, round(x)))


def clamp_i32(x: float) -> int:
    """``x`` rounded into an int32 field (e.g. mm altitudes); a non-finite value becomes 0."""
    if not math.isfinite(x):
        return 0
    return max(-(2**31), min(2**31 - 1, round(x)))


def deg_e7(deg: float) -> int:
    """An angle in degrees as MAVLink's int32 degE7 (latitude, longitude)."""
    return clamp_i32(deg * 1e7)


# how each integer type sits in the float field's four bytes (little-endian, low bytes first)
_INT_PARAM_FORMATS = MappingProxyType({
    mavlink.MAV_PARAM_TYPE_INT8: "<b3x", mavlink.MAV_PARAM_TYPE_UINT8: "<B3x",
    mavlink.MAV_PARAM_TYPE_INT16: "<h2x", mavlink.MAV_PARAM_TYPE_UINT16: "<H2x",
    mavlink.MAV_PARAM_TYPE_INT32: "<i", mavlink.MAV_PARAM_TYPE_UINT32: "<I"})


def param_value(value: float, param_type: int) -> float:
    """A PARAM_VALUE's number: REAL32 as sent; an integer type is carried bytewise in the float field
    (PX4's PARAM_ENCODE_BYTEWISE), so its bits are read back as the integer."""
    fmt = _INT_PARAM_FORMATS.get(param_type)
    if fmt is None:
        return float(value)
    return float(struct.unpack(fmt, struct.pack("<f", value))[0])
