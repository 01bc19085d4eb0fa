"""PX4 SITL in the tests: find the peer build, start N instances, wait for them, always stop them.

The build is the SIH standard-VTOL SITL of ``../shared/peers/px4-sitl`` (from the repository root;
``DNGVF_PX4_SITL`` names another folder holding its ``start.sh`` and ``stop.sh``). Without it the
tests that ask for the :func:`px4_sitl` fixture are skipped, the reason shown by ``-ra``. This is
the one skip of the suite: PX4 is a peer on the machine, not a dependency in ``pyproject.toml``.

PX4's ports are fixed by instance number (it sends instance i's API link from 14580+i to
127.0.0.1:14540+i, its GCS link from 18570+i to 14550), so two sets of instances cannot run at
once on one machine: tests using the fixture are marked ``px4`` and put in the xdist group ``px4``
(``pyproject.toml`` runs xdist with ``--dist loadgroup``), and nothing else may hold those ports.
"""

from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.wire import MavlinkPeer

__all__ = ["PX4_SITL_ENV", "Px4Sitl", "Px4SitlError", "find_px4_sitl", "px4_sitl"]

ROOT = Path(__file__).resolve().parents[1]
PX4_SITL_ENV = "DNGVF_PX4_SITL"
API_PORT = 14540  # instance i sends its API (offboard) link to 127.0.0.1:14540+i
LOCAL_PORT = 14580  # ... from UDP 14580+i
GCS_LOCAL_PORT = 18570  # and its GCS link from 18570+i to 127.0.0.1:14550
MAV_AUTOPILOT_PX4 = 12
# Measured on the peer build: the first HEARTBEAT comes ≈ 1.2 s of PX4 time after boot (positions
# ≈ 2.8 s); with the unpack into a fresh --dir both of two instances are heard ≈ 1.7 s after start.sh
# is called. 60 s leaves room for a loaded machine.
READY_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 10.0


class Px4SitlError(RuntimeError):
    """PX4 SITL could not be started (ports taken, start.sh failed, no HEARTBEAT in time)."""


def find_px4_sitl() -> tuple[Path | None, str]:
    """The folder holding the peer's ``start.sh`` and ``stop.sh`` (``$DNGVF_PX4_SITL``, else
    ``../shared/peers/px4-sitl`` from the repository root) and "", or None and why not."""
    env = os.environ.get(PX4_SITL_ENV)
    home = Path(env) if env else ROOT.parent / "shared" / "peers" / "px4-sitl"
    missing = [name for name in ("start.sh", "stop.sh") if not (home / name).is_file()]
    if missing:
        how = f"from ${PX4_SITL_ENV}" if env else f"the default; ${PX4_SITL_ENV} names another folder"
        return None, f"no PX4 SITL at {home} ({how}): no {' or '.join(missing)} there"
    return home, ""


def _port_free(port: int) -> bool:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
    except OSError:
        return False
    finally:
        s.close()
    return True


class Px4Sitl:
    """``n`` PX4 SITL instances started by the peer's ``start.sh`` into ``work_dir`` (its ``--dir``:
    the unpacked build, and per instance ``rootfs/<i>/`` with ``px4.log`` and the ULog).

    :meth:`start` checks that PX4's ports are free, binds the API ports 14540+i itself so as to hear
    the very first packets, runs ``start.sh``, waits until every instance has sent a HEARTBEAT (from
    system id i+1, component 1, autopilot PX4) on its API port, then releases the ports for the
    client under test. PX4 answers whoever last sent to it; nothing is sent here. :meth:`stop` runs
    ``stop.sh`` and then kills, by their process ids, any instance that has not exited; it may be
    called any number of times, and also after a failed :meth:`start`. A context manager.
    """

    def __init__(self, home: Path, n: int, work_dir: Path, *, speed: float = 1.0,
                 spacing_m: float | None = None, ready_timeout_s: float = READY_TIMEOUT_S) -> None:
        if not 1 <= n <= 10:  # PX4 sends every instance from 9 on to 14549: at most 10 tell apart
            raise ValueError(f"1..10 PX4 SITL instances, got {n}")
        self.home, self.n, self.work_dir = home, n, Path(work_dir)
        self.speed, self.spacing_m, self.ready_timeout_s = speed, spacing_m, ready_timeout_s
        self.pids: list[int] = []
        self.ready_s: float | None = None  # wall seconds from start.sh to the last first HEARTBEAT
        self._started = False

    @property
    def endpoint(self) -> str:
        """The ``--endpoint`` of ``dngvf run`` for these instances (vehicle i on 14540 + i)."""
        return f"udp://127.0.0.1:{API_PORT}"

    def log(self, i: int) -> Path:
        """Instance ``i``'s console log (``px4.log``)."""
        return self.work_dir / "rootfs" / str(i) / "px4.log"

    def log_tails(self, lines: int = 15) -> str:
        """The last ``lines`` of every instance's ``px4.log``, for a failure message."""
        out = []
        for i in range(self.n):
            p = self.log(i)
            text = p.read_text(errors="replace").splitlines()[-lines:] if p.is_file() else ["(no log)"]
            out.append(f"--- PX4 instance {i} ({p}):\n" + "\n".join(text))
        return "\n".join(out)

    def alive(self) -> list[bool]:
        """Per started process: still running (not exited, not a zombie)."""
        return [_running(pid) for pid in self.pids]

    def start(self) -> Px4Sitl:
        taken = [p for i in range(self.n) for p in (API_PORT + i, LOCAL_PORT + i, GCS_LOCAL_PORT + i)
                 if not _port_free(p)]
        if taken:
            raise Px4SitlError(f"PX4 SITL's ports {taken} are in use (another PX4 SITL or dngvf sim?); "
                               "PX4's ports are fixed, only one set of instances can run")
        socks = []
        try:
            for i in range(self.n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", API_PORT + i))
                s.setblocking(False)
            cmd = [str(self.home / "start.sh"), str(self.n), "--speed", f"{self.speed:g}",
                   "--dir", str(self.work_dir)]
            if self.spacing_m is not None:
                cmd += ["--spacing", f"{self.spacing_m:g}"]
            t0 = time.monotonic()
            self._started = True  # from here on stop() has something to do, whatever happens
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=120,
                               stdin=subprocess.DEVNULL)
            self.pids = [int(w) for w in r.stdout.split() if w.isdigit()]
            if r.returncode != 0 or len(self.pids) != self.n:
                raise Px4SitlError(f"{' '.join(cmd)} exited with {r.returncode}, printed {r.stdout!r}, "
                                   f"{r.stderr.strip()!r}")
            self._wait_heartbeats(socks, t0)
        finally:
            for s in socks:
                s.close()
        return self

    def _wait_heartbeats(self, socks: list[socket.socket], t0: float) -> None:
        peers = [MavlinkPeer(245, 190) for _ in socks]
        heard = [False] * self.n
        deadline = t0 + self.ready_timeout_s
        while not all(heard):
            left = deadline - time.monotonic()
            if left <= 0:
                missing = [i for i in range(self.n) if not heard[i]]
                raise Px4SitlError(f"no HEARTBEAT from PX4 instance(s) {missing} on port(s) "
                                   f"{[API_PORT + i for i in missing]} within {self.ready_timeout_s:g} s "
                                   f"(alive: {self.alive()})\n{self.log_tails()}")
            if not all(self.alive()):
                raise Px4SitlError(f"a PX4 instance exited during start-up (alive: {self.alive()})\n"
                                   f"{self.log_tails()}")
            ready, _, _ = select.select(socks, [], [], min(left, 0.2))
            for s in ready:
                i = socks.index(s)
                while True:
                    try:
                        data = s.recv(65535)
                    except BlockingIOError:
                        break
                    for m in peers[i].parse(data) or []:
                        if (isinstance(m, mavlink.MAVLink_heartbeat_message) and m.get_srcSystem() == i + 1
                                and m.get_srcComponent() == 1 and m.autopilot == MAV_AUTOPILOT_PX4):
                            heard[i] = True
        self.ready_s = time.monotonic() - t0

    def stop(self) -> None:
        if not self._started:
            return
        try:
            subprocess.run([str(self.home / "stop.sh"), "--dir", str(self.work_dir)], capture_output=True,
                           timeout=30, stdin=subprocess.DEVNULL)
        finally:
            deadline = time.monotonic() + STOP_TIMEOUT_S
            while any(self.alive()) and time.monotonic() < deadline:
                time.sleep(0.1)
            for pid, up in zip(self.pids, self.alive(), strict=True):
                if up:  # only the processes this object started, by their ids
                    try:
                        os.kill(pid, signal.SIGKILL)
                    except ProcessLookupError:
                        pass
            self._started = False

    def __enter__(self) -> Px4Sitl:
        try:
            return self.start()
        except BaseException:
            self.stop()
            raise

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:  # a zombie (state Z) has exited
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, IndexError, ProcessLookupError):
        return False


@pytest.fixture
def px4_sitl(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Callable[..., Px4Sitl]]:
    """A function ``start(n, speed=1.0, spacing_m=None)`` → :class:`Px4Sitl`, started and ready
    (every instance's HEARTBEAT heard), in a fresh directory under pytest's temporary base; every
    set it started is stopped at teardown, whatever the test did. Skips the test when the PX4 SITL
    peer is absent (:func:`find_px4_sitl`)."""
    home, why = find_px4_sitl()
    if home is None:
        pytest.skip(why)
    started: list[Px4Sitl] = []

    def start(n: int, *, speed: float = 1.0, spacing_m: float | None = None) -> Px4Sitl:
        sitl = Px4Sitl(home, n, tmp_path_factory.mktemp("px4-sitl"), speed=speed, spacing_m=spacing_m)
        started.append(sitl)
        return sitl.start()

    try:
        yield start
    finally:
        for sitl in started:
            sitl.stop()
