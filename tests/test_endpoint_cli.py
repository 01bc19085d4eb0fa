"""`dngvf sim` on the command line: its flags, one clear error line for a bad value, and a short run
whose vehicles send from local-port+i to port+i with system id i+1 (free loopback ports)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from mavlink_helpers import Gcs, assert_one_sim_error_line, free_port_block, run_sim_command

ROOT = Path(__file__).resolve().parents[1]


def sim(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess[str]:
    return run_sim_command(*args, timeout=timeout)


def test_help_lists_the_flags() -> None:
    r = sim("--help")
    assert r.returncode == 0
    for flag in ("--vehicles", "--port", "--local-port", "--speed", "--seed", "--wind", "--bind", "--rate",
                 "--param", "--signing-key", "--duration"):
        assert flag in r.stdout


BAD = [
    (("--vehicles", "0"), "--vehicles"), (("--vehicles", "x"), "--vehicles"),
    (("--vehicles", "256"), "--vehicles"), (("--port", "70000"), "--port"), (("--port", "-1"), "--port"),
    (("--speed", "0"), "--speed"), (("--speed", "nan"), "--speed"), (("--speed", "fast"), "--speed"),
    (("--speed", "1e6"), "--speed"), (("--seed", "-1"), "--seed"), (("--seed", "1.5"), "--seed"),
    (("--wind", "1,2"), "--wind"), (("--wind", "a,b,c"), "--wind"), (("--wind", "nan,0,0"), "--wind"),
    (("--wind", "1e9,0,0"), "--wind"), (("--duration", "-1"), "--duration"),
    (("--spacing", "0"), "--spacing"),
    (("--rate", "attitude=-5"), "--rate"), (("--rate", "nosuch=5"), "--rate"),
    (("--param", "COM_OF_LOSS_T=abc"), "--param"), (("--param", "COM_OF_LOSS_T"), "--param"),
    (("--param", "NOSUCH=1"), "--param"), (("--param", "COM_OF_LOSS_T=100"), "--param"),  # range 0.05-60
    (("--param", "FW_AIRSPD_TRIM=20"), "--param"),  # read-only: the airframe's, not settable
    (("--param", "COM_OBL_RC_ACT=3.5"), "--param"),  # an integer parameter
    (("--signing-key", "abc"), "--signing-key"), (("--bind", "999.1.1.1"), "--bind"),
    (("--bogus",), "--bogus"),
    (("--port", "65530", "--vehicles", "10"), "--port"),
    (("--vehicles", "2", "--port", "30000", "--local-port", "30001"), "--port"),
]


@pytest.mark.parametrize(("args", "flag"), BAD)
def test_a_bad_value_gives_one_clear_error_line(args: tuple[str, ...], flag: str,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["sim", *args] + ([] if "--duration" in args else ["--duration", "0.01"])
    assert_one_sim_error_line(argv, flag, capsys)


def test_a_bad_value_from_the_shell() -> None:
    r = sim("--speed", "0", "--duration", "0.01")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip().splitlines() == [
        "dngvf sim: error: argument --speed: must be a number in (0, 1000], got '0' (see dngvf sim --help)"]


def test_a_port_already_bound_gives_one_clear_error_line() -> None:
    base = free_port_block(2)
    holder = Gcs(base + 1)  # holds vehicle 0's local port
    try:
        r = sim("--port", str(base), "--local-port", str(base + 1), "--duration", "0.01", "--no-gcs")
    finally:
        holder.close()
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1 and len(lines) == 1 and f"127.0.0.1:{base + 1}" in lines[0], r.stderr


def test_two_vehicles_on_their_ports_with_their_system_ids() -> None:
    base = free_port_block(4)
    gcs = [Gcs(base), Gcs(base + 1)]
    cmd = [sys.executable, "-m", "missions.cli", "sim", "--vehicles", "2", "--port", str(base),
           "--local-port", str(base + 2), "--speed", "4", "--seed", "7", "--wind", "3,0,0", "--duration", "6",
           "--no-gcs"]  # the API link only (tests/test_endpoint_gcs.py has the GCS link)
    proc = subprocess.Popen(cmd, cwd=ROOT, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 30.0
        while proc.poll() is None and time.monotonic() < deadline:
            for g in gcs:  # read as it comes: the socket buffer holds less than a run
                g.read()
            time.sleep(0.005)
        assert proc.poll() == 0
        out, err = proc.communicate(timeout=5)
        assert "ready" in out and "stopped at t=6.0" in err
        for i, g in enumerate(gcs):
            g.read()
            hbs = [m for m in g.msgs if m.get_type() == "HEARTBEAT"]
            assert 6 <= len(hbs) <= 8  # 1 Hz of simulated time over 6 s (and the first at t = 0)
            assert {(m.get_srcSystem(), m.get_srcComponent()) for m in g.msgs} == {(i + 1, 1)}
            assert g.addr == ("127.0.0.1", base + 2 + i)  # sent from local-port + i
            hud = [m for m in g.msgs if m.get_type() == "VFR_HUD"]
            assert 55 <= len(hud) <= 62  # 10 Hz of simulated time
            assert abs(hud[-1].airspeed - 3.0) < 0.5 and hud[-1].groundspeed < 0.1  # the wind, on the ground
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=5)
        for g in gcs:
            g.close()
