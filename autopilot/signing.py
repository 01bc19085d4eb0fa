"""MAVLink 2 message signing: the check of an incoming frame and the timestamps, in the spec's order.

A signed MAVLink 2 frame (``incompat_flags`` bit 0x01) ends in a 13-byte block: the link id (1 byte),
a timestamp (6 bytes, little-endian, 10 µs units since 2015-01-01 GMT) and a signature (6 bytes),
the first 48 bits of ``sha256(secret_key + header + payload + crc + link_id + timestamp)``, i.e. of
the key and every byte of the frame before the signature (the 0xFD start byte included, as the C
library and pymavlink sign). https://mavlink.io/en/guide/message_signing.html

:meth:`SigningState.verify` checks an incoming frame as the MAVLink C library does
(``mavlink_signature_check``): the signature first, and only for a frame whose signature holds the
timestamp rules of its logical stream, the (link id, system id, component id) tuple:

* a stream heard before: the timestamp must be newer than the stream's last accepted one (else it is
  a replay, or older than one);
* a new stream: the timestamp must be at most one minute (6 000 000 units) behind the local
  timestamp (here the larger of the clock and the newest timestamp sent or accepted);
* accepted: the stream's timestamp becomes the frame's, and the local timestamp the larger of the two.

pymavlink 2.4.50's ``MAVLink.check_signature`` stores the stream's timestamp *before* it compares
the signature, so one forged frame (anyone's: the signature may be garbage) carrying a genuine
peer's (link id, system, component) and a far-future timestamp makes every genuine frame after it
"old": the peer is locked out. Here a frame that fails its signature changes nothing.

Outgoing frames (:meth:`SigningState.next_timestamp`) carry ``max(last + 1, clock)``: one more than
the last timestamp sent or accepted (the spec's rule) and never behind the clock, so a peer that
starts later finds this side's stream within its one-minute window however long this side has run.
No timestamp is stored across restarts (the spec asks for it; a simulator and a test client start
afresh); the stream table has no bound, as only holders of the key can add to it.

This module does no I/O and imports no MAVLink library: :class:`autopilot.wire.MavlinkPeer` frames
with pymavlink and calls it.
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import time
from collections.abc import Callable, Mapping
from types import MappingProxyType

__all__ = [
    "IFLAG_SIGNED",
    "NEW_STREAM_WINDOW",
    "SIGNATURE_BLOCK_LEN",
    "SIGNING_EPOCH",
    "Rejection",
    "SigningState",
    "StreamKey",
    "frame_signature",
    "signing_timestamp",
]

SIGNING_EPOCH = 1420070400  # MAVLink 2 signing timestamps count 10 µs since 2015-01-01 (Unix time)
IFLAG_SIGNED = 0x01  # incompat_flags bit of a signed frame
SIGNATURE_BLOCK_LEN = 13  # link id (1), timestamp (6), signature (6)
NEW_STREAM_WINDOW = 6_000_000  # a new stream's timestamp may be this far behind ours: one minute in 10 µs
_STX_V2 = 0xFD
_HEADER_LEN_V2 = 10  # start byte, len, incompat, compat, seq, sysid, compid, msgid (3)
_CRC_LEN = 2

StreamKey = tuple[int, int, int]  # (link id, system id, component id): one logical stream


class Rejection(enum.Enum):
    """Why :meth:`SigningState.verify` refused a frame."""

    UNSIGNED = "unsigned"  # not a signed MAVLink 2 frame (MAVLink 1 frames never are)
    BAD_SIGNATURE = "bad signature"  # wrong key, garbage, or a byte changed on the way
    REPLAY = "timestamp not newer than its stream's last"  # a replayed (or reordered, or old) frame
    STALE_STREAM = "new stream's timestamp more than a minute behind ours"


def signing_timestamp(unix_s: float) -> int:
    """The MAVLink 2 signing timestamp of Unix time ``unix_s``: 10 µs units since 2015-01-01."""
    return int((unix_s - SIGNING_EPOCH) * 100_000)


def frame_signature(key: bytes, signed_part: bytes) -> bytes:
    """The 6-byte signature of ``signed_part`` (a signed frame without its last 6 bytes, i.e. header,
    payload, CRC, link id and timestamp): the first 48 bits of ``sha256(key + signed_part)``."""
    return hashlib.sha256(key + signed_part).digest()[:6]


def _signed_fields(frame: bytes | bytearray) -> tuple[StreamKey, int] | None:
    """(stream, timestamp) of a signed MAVLink 2 frame, None when ``frame`` is not one."""
    n = len(frame)
    if n < _HEADER_LEN_V2 + _CRC_LEN + SIGNATURE_BLOCK_LEN or frame[0] != _STX_V2 \
            or not frame[2] & IFLAG_SIGNED or n != _HEADER_LEN_V2 + frame[1] + _CRC_LEN + SIGNATURE_BLOCK_LEN:
        return None
    block = n - SIGNATURE_BLOCK_LEN
    timestamp = int.from_bytes(frame[block + 1:block + 7], "little")
    return (frame[block], frame[5], frame[6]), timestamp


class SigningState:
    """One side's signing: its key and link id, its local timestamp and the last accepted timestamp of
    every stream it has heard. ``clock()`` is Unix time in seconds (the local timestamp never falls
    behind it)."""

    def __init__(self, key: bytes, *, link_id: int = 0, clock: Callable[[], float] = time.time) -> None:
        if not isinstance(key, bytes) or len(key) != 32:
            raise ValueError(f"the signing key must be 32 bytes, got {key!r}")
        if isinstance(link_id, bool) or not isinstance(link_id, int) or not 0 <= link_id <= 255:
            raise ValueError(f"the signing link id must be an int in [0, 255], got {link_id!r}")
        self.key = key
        self.link_id = link_id
        self._clock = clock
        self._timestamp = signing_timestamp(clock())  # newest sent or accepted
        self._streams: dict[StreamKey, int] = {}

    @property
    def streams(self) -> Mapping[StreamKey, int]:
        """The last accepted timestamp of every stream heard (read-only view)."""
        return MappingProxyType(self._streams)

    def local_timestamp(self) -> int:
        """The local timestamp: the newest sent or accepted, or the clock's if that is later."""
        return max(self._timestamp, signing_timestamp(self._clock()))

    def next_timestamp(self) -> int:
        """The timestamp of the next outgoing frame: one more than the last sent or accepted, and not
        behind the clock. Each call is one frame."""
        self._timestamp = ts = max(self._timestamp + 1, signing_timestamp(self._clock()))
        return ts

    def verify(self, frame: bytes | bytearray) -> Rejection | None:
        """Check one whole incoming frame; None when it is accepted (its stream's timestamp is then
        advanced), else why it is refused (nothing is changed). The signature is checked before any
        timestamp is looked at or stored."""
        fields = _signed_fields(frame)
        if fields is None:
            return Rejection.UNSIGNED
        if not hmac.compare_digest(frame_signature(self.key, bytes(frame[:-6])), bytes(frame[-6:])):
            return Rejection.BAD_SIGNATURE
        stream, timestamp = fields
        last = self._streams.get(stream)
        if last is not None:
            if timestamp <= last:
                return Rejection.REPLAY
        elif timestamp + NEW_STREAM_WINDOW < self.local_timestamp():
            return Rejection.STALE_STREAM
        self._streams[stream] = timestamp
        self._timestamp = max(self._timestamp, timestamp)
        return None
