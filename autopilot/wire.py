"""What the autopilot puts on the wire: MAVLink 2 over UDP datagrams, and its integer fields.

:class:`MavlinkPeer` is one end of a conversation (the simulated firmware's endpoint, the flight
client's link, a test's ground station): a parser that starts afresh at every datagram, since
frames never span datagrams, a packer that counts the sequence number, and optional signing. It
holds no socket: each side owns its own. This is the one module of ``autopilot`` that imports a
MAVLink library, as PX4's ``mavlink`` module is part of its autopilot.

Signing: pymavlink frames, parses and signs outgoing frames, but incoming signatures are checked by
:class:`autopilot.signing.SigningState`, not by pymavlink's ``check_signature`` (which stores a
stream's timestamp before it compares the signature, so one forged frame can lock a genuine peer
out; :mod:`autopilot.signing`). The parser is a second pymavlink object that holds no key, so it
frames, checks CRCs and decodes every frame, signed or not, and :meth:`MavlinkPeer.parse` then
verifies each decoded frame's raw bytes (unknown message ids included): a refused one comes back as
:class:`SignatureRejected`, a ``MAVLink_bad_data`` that says why.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable
from types import MappingProxyType

from pymavlink.dialects.v20 import common as mavlink

from autopilot.signing import SIGNING_EPOCH, Rejection, SigningState

__all__ = ["SIGNING_EPOCH", "MavlinkPeer", "SignatureRejected", "clamp_i16", "clamp_i32", "deg_e7",
           "param_value"]


class SignatureRejected(mavlink.MAVLink_bad_data):
    """A frame refused by signing (``rejection`` says why); its ``reason`` starts with "signature"."""

    def __init__(self, data: bytes | bytearray, rejection: Rejection) -> None:
        super().__init__(data, f"signature: {rejection.value}")
        self.rejection = rejection


class MavlinkPeer:
    """MAVLink 2 framing for one UDP peer, sending as ``system_id``/``component_id``.

    With a 32-byte ``signing_key`` every outgoing frame is signed on ``link_id`` (timestamps from
    :meth:`SigningState.next_timestamp`: never behind ``clock()``, Unix seconds), and every incoming
    frame must pass :meth:`SigningState.verify`: signed with the same key, then newer than its
    stream's last (or, a new stream, within a minute of the local timestamp). With ``accept_unsigned``
    a frame that fails is still delivered, as unsigned (pymavlink's and the C library's behaviour
    with an accept-unsigned callback), and never advances a stream. Without a key nothing is checked
    (a signed frame is read as any other). ``mav`` is the pymavlink object, for encoding messages;
    ``signing`` the :class:`SigningState` (None without a key).
    """

    def __init__(self, system_id: int, component_id: int, *, signing_key: bytes | None = None,
                 link_id: int = 0, accept_unsigned: bool = False,
                 clock: Callable[[], float] = time.time) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        # framing, CRCs and decoding only: it holds no key, so pymavlink checks no signature
        self._parser = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._parser.robust_parsing = True
        self.accept_unsigned = accept_unsigned
        self.signing: SigningState | None = None
        if signing_key is not None:
            self.signing = SigningState(signing_key, link_id=link_id, clock=clock)
            s = self.mav.signing
            s.secret_key = signing_key
            s.sign_outgoing = True
            s.link_id = link_id
            s.timestamp = self.signing.local_timestamp()

    def pack(self, msg: mavlink.MAVLink_message) -> bytes:
        """``msg`` as one frame with the next sequence number (signed if signing is on)."""
        if self.signing is not None:
            self.mav.signing.timestamp = self.signing.next_timestamp()  # pymavlink signs with it
        buf: bytes = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return buf

    def parse(self, data: bytes) -> list[mavlink.MAVLink_message] | None:
        """Every frame of one datagram, bad ones as ``MAVLink_bad_data`` (refused by signing:
        :class:`SignatureRejected`); None when the parser itself failed on it (garbage from the
        network). A truncated frame at the end is not carried over to the next datagram:
        :attr:`truncated` tells of it."""
        mav = self._parser
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False
        try:
            msgs = mav.parse_buffer(data) or []
        except Exception:  # the parser is third-party: nothing it raises may stop the caller
            return None
        signing = self.signing
        if signing is None:
            return msgs
        return [self._verified(signing, m) for m in msgs]

    def _verified(self, signing: SigningState, m: mavlink.MAVLink_message) -> mavlink.MAVLink_message:
        """``m`` if its frame passes ``signing`` (marked signed), else a :class:`SignatureRejected`
        (or ``m`` as unsigned, with ``accept_unsigned``); bad data is passed on as it is."""
        if isinstance(m, mavlink.MAVLink_bad_data):
            return m
        frame = m.get_msgbuf()
        rejection = signing.verify(frame)
        if rejection is None:
            m._signed = True
            m._link_id = frame[-13]
            return m
        if self.accept_unsigned:
            return m
        return SignatureRejected(frame, rejection)

    @property
    def truncated(self) -> bool:
        """The last datagram parsed ended inside a frame."""
        return bool(self._parser.buf_len() > 0)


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
