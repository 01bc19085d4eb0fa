"""What the command line turns into one ``dngvf CMD: error: …`` line (the project's input errors, a
path or address the user gave) and what it lets through with its traceback (everything else: a bug)."""

from __future__ import annotations

import argparse
import errno
import socket
import subprocess
import sys
from pathlib import Path

import pytest

import missions.cli.demo
from autopilot.errors import ParameterError as AutopilotParameterError
from guidance.errors import GraphError
from missions.cli.main import is_user_error, main
from missions.config.flight import FlightConfigError
from missions.errors import CommandLineError
from missions.link import LinkError
from missions.logs import LogError, RunDirExistsError
from missions.runner import RunnerError
from sim.errors import WorldConfigError

ROOT = Path(__file__).resolve().parents[1]

USER = [
    CommandLineError("--jobs must be >= 1, got 0"),
    FlightConfigError(Path("m.toml"), "mission.vehicles", "must be >= 1"),
    RunnerError("--endpoint must look like udp://127.0.0.1:14540, got 'x'"),
    RunDirExistsError("run: exists and is not empty"),
    GraphError("adjacency: no directed spanning tree"),
    AutopilotParameterError("tecs gain must be > 0"),
    WorldConfigError("n_vehicles must be >= 1"),
    FileNotFoundError(errno.ENOENT, "No such file or directory", "missing.toml"),
    PermissionError(errno.EACCES, "Permission denied", "/root/out"),
    IsADirectoryError(errno.EISDIR, "Is a directory", "dir"),
    NotADirectoryError(errno.ENOTDIR, "Not a directory", "/dev/null/x"),
    FileExistsError(errno.EEXIST, "File exists", "plan.json"),
    OSError(errno.EADDRINUSE, "vehicle 0 (system id 1) cannot bind UDP 127.0.0.1:14580: in use"),
    socket.gaierror(socket.EAI_NONAME, "Name or service not known"),
]
BUGS = [
    ValueError("operands could not be broadcast together with shapes (3,) (4,)"),
    TypeError("unsupported operand type(s) for +: 'NoneType' and 'float'"),
    KeyError("tau1"),
    IndexError("list index out of range"),
    ZeroDivisionError("float division by zero"),
    OSError(errno.ENOSPC, "No space left on device"),
    LinkError("no vehicle 9 on this link (it has 2)"),  # the project's, but an API misused: a bug
    LogError("the log is closed"),
    RuntimeError("integration failed"),
]


@pytest.mark.parametrize("exc", USER, ids=lambda e: type(e).__name__)
def test_input_errors_are_the_users(exc: Exception) -> None:
    assert is_user_error(exc)


@pytest.mark.parametrize("exc", BUGS, ids=lambda e: type(e).__name__)
def test_other_errors_are_bugs(exc: Exception) -> None:
    assert not is_user_error(exc)


def _raising(exc: BaseException):  # type: ignore[no-untyped-def]
    def run_demo(args: argparse.Namespace) -> int:
        raise exc

    return run_demo


@pytest.mark.parametrize("exc", USER, ids=lambda e: type(e).__name__)
def test_a_user_error_is_one_line_and_status_1(exc: Exception, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(missions.cli.demo, "run_demo", _raising(exc))
    assert main(["demo"]) == 1
    out, err = capsys.readouterr()
    assert out == "" and err.splitlines() == [f"dngvf demo: error: {exc}"]


@pytest.mark.parametrize("exc", BUGS, ids=lambda e: type(e).__name__)
def test_a_bug_propagates_unchanged(exc: Exception, monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(missions.cli.demo, "run_demo", _raising(exc))
    with pytest.raises(type(exc)) as info:
        main(["demo"])
    assert info.value is exc
    assert "error:" not in capsys.readouterr().err  # not turned into the one-line form


_SCRIPT = """
import sys
import missions.cli.demo
from missions.cli import main

def run_demo(args):
    {body}

missions.cli.demo.run_demo = run_demo
raise SystemExit(main(["demo"]))
"""


@pytest.mark.parametrize(("body", "last"), [
    ("return {}['tau1']", "KeyError: 'tau1'"),
    ("raise ValueError('shapes (3,) (4,) do not match')", "ValueError: shapes (3,) (4,) do not match"),
    ("raise TypeError('bad operand')", "TypeError: bad operand"),
])
def test_a_bug_from_the_shell_shows_its_traceback(body: str, last: str) -> None:
    r = subprocess.run([sys.executable, "-c", _SCRIPT.format(body=body)], cwd=ROOT, text=True,
                       capture_output=True, timeout=120)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1 and r.stdout == ""
    assert lines[0] == "Traceback (most recent call last):" and lines[-1] == last, r.stderr
    assert 'in run_demo' in r.stderr and "dngvf demo: error:" not in r.stderr


def test_a_user_error_from_the_shell_is_one_line(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "missions.cli", "run", "sitl_8vtol", "--out",
                        str(tmp_path / "run"), "--connect-timeout", "0", "--quiet"], cwd=ROOT, text=True,
                       capture_output=True, timeout=120)
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr.splitlines() == ["dngvf run: error: --connect-timeout must be > 0, got 0.0"]
    assert not (tmp_path / "run").exists()  # refused before the run directory


def test_an_out_path_under_a_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "file").write_text("x")
    assert main(["run", "sitl_8vtol", "--out", str(tmp_path / "file" / "run"), "--quiet"]) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("dngvf run: error: [Errno 20] Not a directory: ")
    assert str(tmp_path / "file" / "run") in err[0]


def test_an_endpoint_host_that_does_not_resolve_is_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    def no_such_host(host: str, port: int, *a: object, **kw: object) -> list[object]:
        raise socket.gaierror(socket.EAI_NONAME, "Name or service not known")

    monkeypatch.setattr(socket, "getaddrinfo", no_such_host)
    out = tmp_path / "run"
    assert main(["run", "sitl_8vtol", "--out", str(out), "--endpoint", "udp://nosuch.invalid:14540",
                 "--quiet"]) == 1
    assert capsys.readouterr().err.splitlines() == [
        "dngvf run: error: --endpoint udp://nosuch.invalid:14540: host 'nosuch.invalid' does not resolve "
        "(Name or service not known)"]
    assert not out.exists()
