"""Shared helpers of the MAVLink tests: free loopback ports and a pymavlink test client."""

from __future__ import annotations

import socket
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.wire import MavlinkPeer
from sim.endpoint import EndpointConfig, VehicleEndpoint
from sim.ports import free_port_block
from sim.world import World

__all__ = ["Gcs", "GcsListener", "dngvf_sim", "free_port_block", "statustexts"]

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
                    self._heard(m, addr)
        self.msgs.extend(out)
        return out

    def _heard(self, m: mavlink.MAVLink_message, addr: tuple[str, int]) -> None:
        """Each good message as it is read, with the address it came from (for subclasses)."""

    def close(self) -> None:
        self.sock.close()


class EndpointRig:
    """Vehicle 0 of ``world`` served by one :class:`VehicleEndpoint` and a pymavlink ground station, on
    free loopback ports; the test steps the world and the endpoint itself. ``key``: the endpoint's
    signing key, ``gcs_key`` the ground station's."""

    def __init__(self, world: World, key: bytes | None = None, gcs_key: bytes | None = None) -> None:
        self.world = world
        base = free_port_block(2)
        self.gcs = Gcs(base, gcs_key)
        self.ep = VehicleEndpoint(world, 0, EndpointConfig(local_port=base + 1, remote_port=base,
                                                            signing_key=key))
        self.addr = ("127.0.0.1", base + 1)


class GcsListener(Gcs):
    """A ground station on one port that many vehicles send to (as QGroundControl on 14550 hears
    every PX4 SITL instance): a plain UDP socket parsed with pymavlink, recording, per system id,
    the addresses its datagrams came from (``sources``)."""

    def __init__(self, port: int, key: bytes | None = None) -> None:
        super().__init__(port, key)
        self.sources: dict[int, set[tuple[str, int]]] = {}

    def _heard(self, m: mavlink.MAVLink_message, addr: tuple[str, int]) -> None:
        self.sources.setdefault(m.get_srcSystem(), set()).add(addr)

    def of(self, sysid: int, kind: str) -> list[mavlink.MAVLink_message]:
        """The messages of type ``kind`` received from ``sysid``, oldest first."""
        return [m for m in self.msgs if m.get_srcSystem() == sysid and m.get_type() == kind]


def statustexts(msgs: list[mavlink.MAVLink_message]) -> list[tuple[int, str]]:
    """(severity, text) of every STATUSTEXT in ``msgs``, chunks (MAVLink 2 id/chunk_seq) joined."""
    out: list[tuple[int, str]] = []
    pending: dict[tuple[int, int], list[str]] = {}
    for m in msgs:
        if m.get_type() != "STATUSTEXT":
            continue
        text = m.text.rstrip("\x00") if isinstance(m.text, str) else m.text.decode().rstrip("\x00")
        if m.id == 0:
            out.append((m.severity, text))
            continue
        key = (m.get_srcSystem(), m.id)
        pending.setdefault(key, []).append(text)
        if len(text) < 50:  # a chunk that does not fill the field is the last
            out.append((m.severity, "".join(pending.pop(key))))
    return out


def assert_one_sim_error_line(argv: list[str], flag: str, capsys: pytest.CaptureFixture[str]) -> None:
    """``dngvf ARGV`` (in this process) is refused with one ``dngvf sim: error: …`` line naming ``flag``."""
    from missions.cli import main

    try:
        code = main(argv)
    except SystemExit as exc:  # argparse: a bad flag value
        code = exc.code  # type: ignore[assignment]
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code in (1, 2) and out == ""
    assert len(lines) == 1 and lines[0].startswith("dngvf sim: error: ") and flag in lines[0], err


def run_sim_command(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess[str]:
    """``dngvf sim ARGS`` to its end (for flag checks), output captured."""
    return subprocess.run([sys.executable, "-m", "missions.cli", "sim", *args], cwd=ROOT, text=True,
                          capture_output=True, timeout=timeout)


@contextmanager
def dngvf_sim(vehicles: int, base: int, speed: float, duration_s: float = 400.0,
              params: dict[str, float] | None = None, gcs: tuple[int, int] | None = None,
              wind: tuple[float, float, float] | None = None) -> Iterator[subprocess.Popen[str]]:
    """``dngvf sim`` in a subprocess, vehicle i on ``base + i`` (sending from ``base + vehicles + i``),
    with ``params`` set at start-up (``--param``), yielded once it says it is ready; terminated
    (killed if it does not stop) on exit. ``gcs=(port, local_port)`` gives its GCS link those (free)
    ports; by default it has none (``--no-gcs``), so a test never sends to the real 14550. ``wind``:
    the steady wind (NED, m/s; ``--wind``)."""
    flags = [f"--param={k}={v}" for k, v in (params or {}).items()]
    flags += [] if wind is None else ["--wind=" + ",".join(f"{x:g}" for x in wind)]  # "=": "-5,…" is no flag
    flags += ["--no-gcs"] if gcs is None else ["--gcs-port", str(gcs[0]), "--gcs-local-port", str(gcs[1])]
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
