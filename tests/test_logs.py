"""Run directories: never overwritten; an interrupted or crashed flight leaves readable logs and a
summary marked incomplete; the .tlog framing."""

from __future__ import annotations

import csv
import json
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from helpers import tlog_messages
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from autopilot.modes import LandedState, Mode, VtolState
from missions.cli import main
from missions.client import Stage
from missions.config.flight import load_flight, resolve_mission
from missions.link import Telemetry
from missions.logs import (
    CSV_COLUMNS,
    RunDirExistsError,
    RunStatus,
    TlogWriter,
    package_versions,
    prepare_run_dir,
)
from missions.logs.csv import team_surface_error
from missions.logs.summary import MetricsAccumulator
from missions.runner import Runner, make_link


def _short(n: int = 2, duration: float = 30.0):  # type: ignore[no-untyped-def]
    return load_flight(resolve_mission("sitl_8vtol")).with_overrides(vehicles=n, duration_s=duration)


def test_existing_dir_is_refused(tmp_path: Path) -> None:
    d = tmp_path / "run"
    d.mkdir()
    (d / "keep.txt").write_text("mine")
    with pytest.raises(RunDirExistsError, match="never overwritten"):
        prepare_run_dir(d)
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(RunDirExistsError, match="not a directory"):
        prepare_run_dir(f)
    assert prepare_run_dir(tmp_path / "empty") == tmp_path / "empty"  # new, or empty, is fine
    assert prepare_run_dir(tmp_path / "empty").is_dir()


def test_cli_refuses_existing_dir_before_flying(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "run"
    d.mkdir()
    (d / "summary.json").write_text("{}")
    assert main(["run", "sitl_8vtol", "--out", str(d), "--quiet"]) == 1
    assert "never overwritten" in capsys.readouterr().err
    assert sorted(p.name for p in d.iterdir()) == ["summary.json"]
    assert (d / "summary.json").read_text() == "{}"


@pytest.mark.parametrize(("exc", "status"), [(KeyboardInterrupt, RunStatus.INTERRUPTED),
                                             (RuntimeError, RunStatus.FAILED)])
def test_interrupted_run_leaves_readable_logs(tmp_path: Path, exc: type[BaseException],
                                              status: RunStatus) -> None:
    m = _short()
    out = tmp_path / "run"

    def boom(t: float, stage: Stage) -> None:
        if stage is Stage.GUIDANCE and t > 45.0:  # ~10 s into the formation phase
            raise exc("stop here")

    with pytest.raises(exc):
        Runner(m, make_link(m), out, on_sample=boom).run()
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and s["status"] == status.value
    assert s["error"] == ("interrupted (Ctrl-C)" if exc is KeyboardInterrupt else "RuntimeError: stop here")
    assert 40 < s["sim_time_s"] < 50 and s["formation_time_s"] > 5
    assert s["metrics"]["avg_es"] is None  # the 15 s window start was never reached
    assert s["metrics"]["max_bank_deg"] is not None and s["metrics"]["min_separation_m"] > 0
    with (out / "log.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == CSV_COLUMNS and 40 < float(rows[-1]["time_s"]) < 50
    assert any(r["t_formation_s"] for r in rows)
    for i in range(2):
        types = set(tlog_messages(out / f"vehicle{i}.tlog"))
        assert "BAD_DATA" not in types and {"HEARTBEAT", "NAMED_VALUE_FLOAT"} <= types


def test_ctrl_c_on_the_command_leaves_readable_logs(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.Popen(  # SIGINT as a terminal sends it (a default handler in the child)
        [sys.executable, "-m", "missions.cli", "run", "sitl_8vtol", "--out", str(out), "--vehicles", "2",
         "--duration", "400", "--quiet"], cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                s = json.loads((out / "summary.json").read_text())
            except (OSError, ValueError):
                s = {}
            if (s.get("sim_time_s") or 0.0) >= 50.0:  # formation flight under way
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the flight ended before it could be interrupted"
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, stderr
    assert "interrupted: logs kept in" in stderr and "Traceback" not in stderr and stdout == ""
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["complete"] is False and s["error"] == "interrupted (Ctrl-C)"
    assert 50.0 <= s["sim_time_s"] < 434.0 and s["formation_time_s"] > 10.0
    with (out / "log.csv").open(newline="") as fh:
        header, *cells = list(csv.reader(fh))  # plain reader: DictReader would pad a short row
    assert tuple(header) == CSV_COLUMNS and all(len(r) == len(CSV_COLUMNS) for r in cells)
    rows = [dict(zip(header, r, strict=True)) for r in cells]
    assert float(rows[-1]["time_s"]) == pytest.approx(s["sim_time_s"], abs=0.25)
    for i in range(2):
        types = set(tlog_messages(out / f"vehicle{i}.tlog"))
        assert "BAD_DATA" not in types and {"HEARTBEAT", "NAMED_VALUE_FLOAT"} <= types


def _signal_when(cmd: list[str], sig: int, ready: Callable[[], bool],
                 timeout_s: float = 120.0) -> subprocess.CompletedProcess[str]:
    """Start ``dngvf CMD`` (default signal handlers in the child), send ``sig`` once ``ready()``."""
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.Popen(
        [sys.executable, "-m", "missions.cli", *cmd], cwd=root, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: [signal.signal(s, signal.SIG_DFL) for s in (signal.SIGINT, signal.SIGTERM)])
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and proc.poll() is None and not ready():
            time.sleep(0.05)
        assert proc.poll() is None, "the flight ended before it could be interrupted"
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


def _sim_time(summary: Path) -> float:
    try:
        return float(json.loads(summary.read_text()).get("sim_time_s") or 0.0)
    except (OSError, ValueError):
        return 0.0


def _assert_readable_logs(out: Path, n: int) -> None:
    with (out / "log.csv").open(newline="") as fh:
        header, *cells = list(csv.reader(fh))  # plain reader: DictReader would pad a short row
    assert tuple(header) == CSV_COLUMNS and all(len(r) == len(CSV_COLUMNS) for r in cells)
    rows = [dict(zip(header, r, strict=True)) for r in cells]
    s = json.loads((out / "summary.json").read_text())
    assert float(rows[-1]["time_s"]) == pytest.approx(s["sim_time_s"], abs=0.25)
    for i in range(n):
        types = set(tlog_messages(out / f"vehicle{i}.tlog"))
        assert "BAD_DATA" not in types and "HEARTBEAT" in types


def test_sigterm_on_the_command_stops_as_ctrl_c_with_exit_143(tmp_path: Path) -> None:
    out = tmp_path / "run"
    res = _signal_when(["run", "sitl_8vtol", "--out", str(out), "--vehicles", "2", "--duration", "400",
                        "--quiet"], signal.SIGTERM, lambda: _sim_time(out / "summary.json") >= 50.0)
    assert res.returncode == 143, res.stderr
    assert "interrupted (SIGTERM): logs kept in" in res.stderr and "Traceback" not in res.stderr
    assert res.stdout == ""
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["complete"] is False and s["error"] == "interrupted (SIGTERM)"
    assert 50.0 <= s["sim_time_s"] < 434.0 and s["formation_time_s"] > 10.0
    _assert_readable_logs(out, 2)


@pytest.mark.slow
@pytest.mark.parametrize("jobs", ["1", "2"])
def test_sigterm_on_paper_stops_every_flight(tmp_path: Path, jobs: str) -> None:
    out = tmp_path / "paper"
    dirs = [out / "gvf"] if jobs == "1" else [out / "gvf", out / "dngvf"]
    res = _signal_when(["paper", "--out", str(out), "--vehicles", "2", "--duration", "400", "--jobs", jobs],
                       signal.SIGTERM, lambda: all(_sim_time(d / "summary.json") >= 10.0 for d in dirs))
    assert res.returncode == 143, res.stderr
    assert "interrupted (SIGTERM): logs kept in" in res.stderr and "Traceback" not in res.stderr
    assert not (out / "plots").exists() and not (out / "comparison.json").exists()
    if jobs == "1":  # the second flight is not started after the first was stopped
        assert not (out / "dngvf").exists() or not any((out / "dngvf").iterdir())
    for d in dirs:
        s = json.loads((d / "summary.json").read_text())
        assert s["status"] == "interrupted" and s["complete"] is False, d
        assert s["error"] == "interrupted (SIGTERM)" and 10.0 <= s["sim_time_s"] < 434.0
        _assert_readable_logs(d, 2)


def test_package_versions_name_the_project() -> None:
    import tomllib

    root = Path(__file__).resolve().parents[1]
    version = tomllib.loads((root / "pyproject.toml").read_text())["project"]["version"]
    v = package_versions()
    assert v["dngvf"].startswith(version)  # installed, or this source tree
    assert {"python", "numpy", "scipy", "jsbsim", "pymavlink", "matplotlib"} <= set(v)


def test_summary_exists_while_flying(tmp_path: Path) -> None:
    m = _short(duration=20.0)
    out = tmp_path / "run"
    seen: list[dict[str, object]] = []

    def peek(t: float, stage: Stage) -> None:
        if not seen and t > 12.0:
            seen.append(json.loads((out / "summary.json").read_text()))

    Runner(m, make_link(m), out, on_sample=peek).run()
    assert seen[0]["complete"] is False and seen[0]["status"] == "running"
    assert 9 < seen[0]["sim_time_s"] < 13  # rewritten every ~10 s of flight  # type: ignore[operator]
    assert json.loads((out / "summary.json").read_text())["complete"] is True


def test_tlog_framing(tmp_path: Path) -> None:
    w = TlogWriter(tmp_path / "v.tlog", 3, epoch_s=1_700_000_000.0)
    w.write(1.5, w.mav.heartbeat_encode(22, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0))
    w.write(2.0, w.mav.attitude_encode(2000, 0.1, 0.2, 0.3, 0, 0, 0))
    w.close()
    raw = (tmp_path / "v.tlog").read_bytes()
    (stamp,) = struct.unpack(">Q", raw[:8])
    assert stamp == 1_700_000_001_500_000 and raw[8] == 0xFD  # µs since the epoch, then MAVLink 2
    mlog = mavutil.mavlink_connection(str(tmp_path / "v.tlog"))
    a, b = mlog.recv_match(), mlog.recv_match()
    assert a.get_type() == "HEARTBEAT" and a.get_srcSystem() == 3
    assert a._timestamp == pytest.approx(1.7e9 + 1.5)
    assert b.get_type() == "ATTITUDE" and b.roll == pytest.approx(0.1) and b.get_seq() == 1


def test_min_separation_over_the_flight_and_after_the_settle_time() -> None:
    """The least CG-to-CG distance of any pair: over every sample (with its pair and time), and over
    the formation samples from the window's start (settle_s) on; computed here by hand."""
    def tel(n: float, e: float, d: float) -> Telemetry:
        return Telemetry(0.0, (n, e, d), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 15.0, 0.0, 0.0, 0.0,
                         VtolState.FW, LandedState.IN_AIR, Mode.OFFBOARD, True)

    acc = MetricsAccumulator(3)
    # before formation: 2 m between 0 and 1; formation at 10 s: 5 m (1-2); at 60 s: 6 m (0-2)
    acc.distances(1.0, [tel(0, 0, -80), tel(2, 0, -80), tel(0, 50, -80)], None)
    acc.distances(11.0, [tel(0, 0, -80), tel(0, 30, -80), tel(0, 35, -80)], 10.0)
    acc.distances(61.0, [tel(0, 0, -80), tel(0, 30, -80), tel(0, 6, -80)], 60.0)
    acc.distances(62.0, [tel(0, 0, -80), None, tel(0, 40, -80)], 61.0)  # a vehicle not heard: skipped
    m = acc.result((50.0, 100.0)).to_dict((50.0, 100.0))
    assert (m["min_separation_m"], m["min_separation_pair"], m["min_separation_time_s"]) == (2.0, [0, 1], 1.0)
    assert m["min_separation_formation_m"] == 6.0


def test_team_surface_error_is_the_mean_over_the_team_of_each_tick(tmp_path: Path) -> None:
    p = tmp_path / "log.csv"
    rows = [("", 0, ""), ("0.0", 0, "2.0"), ("0.0", 1, "4.0"), ("0.2", 0, "1.0"), ("0.2", 1, ""),
            ("0.4", 0, "6.0")]  # a sample before formation, a vehicle without a tick at 0.2
    with p.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_formation_s", "vehicle", "es_m"])
        w.writerows(rows)
    assert team_surface_error(p) == ([0.0, 0.2, 0.4], [3.0, 1.0, 6.0])
