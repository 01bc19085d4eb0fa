"""Shared helpers of the MAVLink tests: free loopback ports and a pymavlink test client."""

from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from sim.ports import free_port_block

__all__ = ["Gcs", "free_port_block"]


class Gcs:
    """A pymavlink peer on one port (system 245, component 190), driven by the test."""

    def __init__(self, port: int, key: bytes | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.setblocking(False)
        self.mav = mavlink.MAVLink(None, 245, 190)
        self.mav.robust_parsing = True
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 100_000)
        self.addr: tuple[str, int] | None = None
        self.msgs: list[mavlink.MAVLink_message] = []

    def send(self, msg: mavlink.MAVLink_message, addr: tuple[str, int]) -> None:
        self.sock.sendto(msg.pack(self.mav), addr)
        self.mav.seq = (self.mav.seq + 1) % 256

    def read(self) -> list[mavlink.MAVLink_message]:
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except BlockingIOError:
                break
            self.addr = addr
            self.mav.buf, self.mav.buf_index = bytearray(), 0
            for m in self.mav.parse_buffer(data) or []:
                if not isinstance(m, mavlink.MAVLink_bad_data):
                    out.append(m)
        self.msgs.extend(out)
        return out

    def close(self) -> None:
        self.sock.close()
