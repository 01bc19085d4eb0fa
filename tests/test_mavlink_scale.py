"""`dngvf sim --vehicles 51` at real time keeps every stream at its rate (issue 17, "Over MAVLink").

The server runs as the mission flies it: a subprocess (its own process, as beside `dngvf run`), the
API link only (``--no-gcs``), the streams at the rates `dngvf run`'s link asks
(``CLIENT_STREAM_RATES``, given here as ``--rate`` flags so no SET_MESSAGE_INTERVAL round is needed).
The test's reader is as cheap as it can be: it binds the 51 client ports and counts frames by their
MAVLink 2 header (no pymavlink decoding), so the measurement does not take the server's CPU.

Tolerances: a stream at f Hz on its grid of simulated time sends f·T messages in a window of T
simulated seconds, ±1 for where the window's edges fall (the bench's ±1 message); 5 % of f·T more for
the schedule at 1x on a shared machine (a span stepped late, then caught up); simulated time is
measured from the vehicles' own ATTITUDE stamps, so a server that fell behind shows as a low
achieved speed (at least 0.95x asked), not as off-rate streams.
"""

from __future__ import annotations

import select
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

from mavlink_helpers import free_port_block
from pymavlink.dialects.v20 import common as mavlink

from missions.link.mavlink import CLIENT_STREAM_RATES
from sim.endpoint import STREAM_BY_ID

ROOT = Path(__file__).resolve().parents[1]
N = 51
WARMUP_S = 1.5  # wall: the first datagrams, the first spans
WINDOW_S = 4.0  # wall seconds counted
RATE_TOL = 0.05

# what the vehicles on the ground send at the mission's rates (no WIND_COV: no estimate on the ground)
EXPECTED = {mid: hz for mid, hz in CLIENT_STREAM_RATES.items()
            if hz > 0 and mid != mavlink.MAVLINK_MSG_ID_WIND_COV}
EXPECTED[mavlink.MAVLINK_MSG_ID_HEARTBEAT] = 1.0
EXPECTED[mavlink.MAVLINK_MSG_ID_HOME_POSITION] = 0.5


def _frames(data: bytes) -> list[tuple[int, bytes]]:
    """(message id, payload) of every MAVLink 2 frame of a datagram (unsigned: 12 + len bytes)."""
    out, k = [], 0
    while k + 12 <= len(data) and data[k] == 0xFD:
        n = data[k + 1]
        mid = data[k + 7] | data[k + 8] << 8 | data[k + 9] << 16
        out.append((mid, data[k + 10:k + 10 + n]))
        k += 12 + n + (13 if data[k + 2] & 1 else 0)
    return out


def test_51_vehicles_keep_every_stream_at_its_rate_at_real_time() -> None:
    base = free_port_block(2 * N)
    socks = []
    for i in range(N):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        s.bind(("127.0.0.1", base + i))
        s.setblocking(False)
        socks.append(s)
    rates = {STREAM_BY_ID[mid]: hz for mid, hz in CLIENT_STREAM_RATES.items()}
    flags = [f"--rate={name}={hz:g}" for name, hz in rates.items()]
    srv = subprocess.Popen([sys.executable, "-m", "missions.cli", "sim", "--vehicles", str(N),
                            "--port", str(base), "--local-port", str(base + N), "--no-gcs", "--speed", "1",
                            "--duration", "60", *flags],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "ready" in (srv.stdout.readline() if srv.stdout else ""), "dngvf sim did not start"
        by_fd = {s.fileno(): (i, s) for i, s in enumerate(socks)}
        counts: dict[tuple[int, int], int] = {}
        stamps: list[float] = []  # vehicle 0's ATTITUDE time_boot_ms (s) within the window
        t0 = time.monotonic()
        while (now := time.monotonic()) < t0 + WARMUP_S + WINDOW_S:
            counting = now >= t0 + WARMUP_S
            ready, _, _ = select.select(list(by_fd), [], [], 0.05)
            for fd in ready:
                i, s = by_fd[fd]
                while True:
                    try:
                        data = s.recv(65535)
                    except BlockingIOError:
                        break
                    if not counting:
                        continue
                    for mid, payload in _frames(data):
                        counts[(i, mid)] = counts.get((i, mid), 0) + 1
                        if i == 0 and mid == mavlink.MAVLINK_MSG_ID_ATTITUDE:
                            stamps.append(struct.unpack_from("<I", payload.ljust(4, b"\0"))[0] / 1000.0)
        wall = time.monotonic() - t0 - WARMUP_S
        assert srv.poll() is None, srv.stderr.read() if srv.stderr else ""
    finally:
        srv.terminate()
        try:
            srv.wait(10.0)
        except subprocess.TimeoutExpired:
            srv.kill()
            srv.wait(5.0)
        for s in socks:
            s.close()
    sim_t = stamps[-1] - stamps[0] + 1.0 / EXPECTED[mavlink.MAVLINK_MSG_ID_ATTITUDE]
    assert sim_t / wall >= 0.95, f"the server kept {sim_t / wall:.3f}x of 1x"
    off = []
    for mid, hz in EXPECTED.items():
        exp = hz * sim_t
        for i in range(N):
            got = counts.get((i, mid), 0)
            if abs(got - exp) > 1 + RATE_TOL * exp:
                off.append(f"vehicle {i} message {mid}: {got} in {sim_t:.2f} s (want {exp:.1f})")
    assert not off, f"{len(off)} streams off rate, e.g. {off[:5]}"


def test_bad_mission_and_max_span_give_one_error_line() -> None:
    from mavlink_helpers import run_sim_command

    for args, flag in ((("--mission", "no_such_mission"), "--mission"), (("--max-span", "2"), "--max-span"),
                       (("--mission", "taes_51vtol", "--vehicles", "60"), "--vehicles")):
        r = run_sim_command(*args, "--duration", "0.01")
        lines = r.stderr.strip().splitlines()
        assert r.returncode != 0 and len(lines) == 1 and flag in lines[0], r.stderr
