"""Shared helpers of the MAVLink tests: free loopback ports and a pymavlink test client."""

from __future__ import annotations

import socket
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from autopilot.wire import MavlinkPeer
from sim.ports import free_port_block

__all__ = ["Gcs", "dngvf_sim", "free_port_block"]

ROOT = Path(__file__).resolve().parents[1]


class Gcs:
    """A pymavlink peer on one port (system 245, component 190), driven by the test."""

    def __init__(self, port: int, key: bytes | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.setblocking(False)
        self.wire = MavlinkPeer(245, 190, signing_key=key)
        self.mav = self.wire.mav
        self.addr: tuple[str, int] | None = None
        self.msgs: list[mavlink.MAVLink_message] = []

    def send(self, msg: mavlink.MAVLink_message, addr: tuple[str, int]) -> None:
        self.sock.sendto(self.wire.pack(msg), addr)

    def read(self) -> list[mavlink.MAVLink_message]:
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except BlockingIOError:
                break
            self.addr = addr
            msgs = self.wire.parse(data)
            assert msgs is not None, "the endpoint sent a datagram the parser fails on"
            for m in msgs:
                if not isinstance(m, mavlink.MAVLink_bad_data):
                    out.append(m)
        self.msgs.extend(out)
        return out

    def close(self) -> None:
        self.sock.close()


@contextmanager
def dngvf_sim(vehicles: int, base: int, speed: float, duration_s: float = 400.0,
              params: dict[str, float] | None = None) -> Iterator[subprocess.Popen[str]]:
    """``dngvf sim`` in a subprocess, vehicle i on ``base + i`` (sending from ``base + vehicles + i``),
    with ``params`` set at start-up (``--param``), yielded once it says it is ready; terminated
    (killed if it does not stop) on exit."""
    flags = [f"--param={k}={v}" for k, v in (params or {}).items()]
    srv = subprocess.Popen([sys.executable, "-m", "missions.cli", "sim", "--vehicles", str(vehicles),
                            "--port", str(base), "--local-port", str(base + vehicles), "--speed", str(speed),
                            "--duration", str(duration_s), *flags],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "ready" in (srv.stdout.readline() if srv.stdout else ""), "dngvf sim did not start"
        yield srv
    finally:
        srv.terminate()
        try:
            srv.wait(10)
        except subprocess.TimeoutExpired:
            srv.kill()
            srv.wait(5)
