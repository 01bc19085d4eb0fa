"""A run's files stay readable whenever the process dies, SIGKILL included: ``summary.json`` is a whole
JSON document (``complete: false`` until the end), ``log.csv`` holds whole rows of every column,
each ``.tlog`` whole records, ``events.log`` whole UTF-8 lines.

Two ways of checking it: a real ``dngvf run`` killed with SIGKILL in formation flight, and an
in-process run whose every ``os.write`` is recorded — a process killed at any instant leaves on disk
exactly the writes that returned, so every file must end on a whole row/record/line after each one.
"""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from helpers import tlog_messages

import missions.logs.files
from missions.config.flight import load_flight, resolve_mission
from missions.logs import CSV_COLUMNS
from missions.runner import Runner, make_link

ROOT = Path(__file__).resolve().parents[1]
TICK_COLUMNS = CSV_COLUMNS[CSV_COLUMNS.index("vx_cmd_m_s"):]  # the guidance terms: formation rows only


# -- strict readers --------------------------------------------------------------------------------


def strict_csv_rows(path: Path) -> list[list[str]]:
    """Every row of ``path``; fails unless the header is CSV_COLUMNS and every row has all its fields
    and ends with the row terminator (no partial last row)."""
    raw = path.read_bytes()
    assert raw.endswith(b"\r\n"), f"{path.name} ends inside a row: {raw[-80:]!r}"
    rows = list(csv.reader(io.StringIO(raw.decode("utf-8"), newline=""), strict=True))
    assert tuple(rows[0]) == CSV_COLUMNS
    bad = [(k, len(r)) for k, r in enumerate(rows) if len(r) != len(CSV_COLUMNS)]
    assert not bad, f"{len(bad)} of {len(rows)} rows lack fields (row, fields): {bad[:5]}"
    return rows[1:]


def tlog_record_ends(raw: bytes) -> list[int]:
    """The offset after each record (8-byte timestamp + MAVLink 2 frame); fails unless the records
    cover ``raw`` exactly (no partial record at the end)."""
    ends, k = [], 0
    while k < len(raw):
        assert len(raw) - k >= 8 + 12, f"a partial record at byte {k} of {len(raw)}"
        stx, plen, incompat = raw[k + 8], raw[k + 9], raw[k + 10]
        assert stx == 0xFD, f"no MAVLink 2 frame at byte {k + 8}"
        k += 8 + 10 + plen + 2 + (13 if incompat & 0x01 else 0)
        assert k <= len(raw), f"the last record is cut: ends at {k}, the file at {len(raw)}"
        ends.append(k)
    return ends


def check_tlog(path: Path) -> int:
    raw = path.read_bytes()
    records = len(tlog_record_ends(raw))
    types = tlog_messages(path)
    assert "BAD_DATA" not in types and "HEARTBEAT" in types
    assert len(types) == records > 0  # pymavlink read every record, the last one too
    return records


def check_events(path: Path) -> list[str]:
    raw = path.read_bytes()
    assert raw.endswith(b"\n"), f"events.log ends inside a line: {raw[-80:]!r}"
    return raw.decode("utf-8").splitlines()  # strict UTF-8: a cut multi-byte character fails


# -- a real SIGKILL --------------------------------------------------------------------------------


def _formation_rows_written(csv_path: Path) -> bool:
    try:
        raw = csv_path.read_bytes()
    except OSError:
        return False
    lines = raw.split(b"\r\n")[1:-1]  # whole rows only
    return sum(1 for line in lines if line.split(b",")[1]) >= 20  # t_formation_s set: 2 s of formation


def test_sigkill_mid_flight_leaves_readable_files(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "missions.cli", "run", "sitl_8vtol", "--vehicles", "2", "--duration", "60",
         "--out", str(out), "--quiet"], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 180.0
        while proc.poll() is None and time.monotonic() < deadline and not _formation_rows_written(
                out / "log.csv"):
            time.sleep(0.02)
        assert proc.poll() is None, "the run ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)  # no handler, no cleanup: what is on disk is what stays
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert s["complete"] is False and s["status"] == "running" and s["error"] is None
    assert s["vehicles"] == 2 and s["formation_start_s"] is not None and s["sim_time_s"] > 30.0
    rows = strict_csv_rows(out / "log.csv")
    stages = {r[CSV_COLUMNS.index("stage")] for r in rows}
    assert {"takeoff", "transition", "guidance"} <= stages  # rows before formation are read too
    last = float(rows[-1][0])
    assert last >= s["sim_time_s"] - 1e-6  # the summary is a checkpoint at or before the last row
    for i in range(2):
        check_tlog(out / f"vehicle{i}.tlog")
    events = check_events(out / "events.log")
    assert any("offboard" in e for e in events)
    assert sorted(p.name for p in out.iterdir() if p.name != "summary.json.tmp") == [
        "events.log", "log.csv", "summary.json", "vehicle0.tlog", "vehicle1.tlog"]


# -- every write of an in-process run ---------------------------------------------------------------


class _RecordingOs:
    """``os`` for missions.logs.files (every log write goes through it), recording after every
    os.write the file's size (by path) and every document written to a ``.tmp`` file."""

    def __init__(self) -> None:
        self.paths: dict[int, str] = {}
        self.sizes: dict[str, list[int]] = {}
        self.tmp_docs: list[bytes] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(os, name)

    def open(self, path: Any, flags: int, mode: int = 0o777) -> int:
        fd = os.open(path, flags, mode)
        self.paths[fd] = os.fspath(path)
        return fd

    def write(self, fd: int, data: Any) -> int:
        k = os.write(fd, data)
        path = self.paths[fd]
        self.sizes.setdefault(Path(path).name, []).append(os.fstat(fd).st_size)
        if path.endswith(".tmp"):
            self.tmp_docs.append(bytes(data[:k]))
        return k


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, _RecordingOs]]:
    m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(vehicles=2, duration_s=4.0)
    out = tmp_path_factory.mktemp("recorded") / "run"
    rec = _RecordingOs()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(missions.logs.files, "os", rec)
        Runner(m, make_link(m), out).run()
    yield out, rec


def test_every_row_of_a_whole_run_has_every_field(recorded_run: tuple[Path, _RecordingOs]) -> None:
    out, _ = recorded_run
    rows = strict_csv_rows(out / "log.csv")
    stage = CSV_COLUMNS.index("stage")
    tick = [CSV_COLUMNS.index(c) for c in TICK_COLUMNS]
    before = [r for r in rows if r[1] == ""]  # no t_formation_s: before the formation phase
    during = [r for r in rows if r[1] != ""]
    assert len(before) > len(during) > 0  # ~35 s of climb and transition, 4 s of formation
    assert {r[stage] for r in before} >= {"takeoff", "transition"}
    assert all(r[k] == "" for r in before for k in tick)  # not applicable: empty, but present
    assert all(r[k] != "" for r in during for k in tick)


def test_every_write_leaves_whole_pieces(recorded_run: tuple[Path, _RecordingOs]) -> None:
    out, rec = recorded_run
    csv_raw = (out / "log.csv").read_bytes()
    row_ends = {k + 2 for k in range(len(csv_raw)) if csv_raw.startswith(b"\r\n", k)}
    ev_raw = (out / "events.log").read_bytes()
    line_ends = {k + 1 for k, b in enumerate(ev_raw) if b == 0x0A}
    expect = {"log.csv": row_ends, "events.log": line_ends}
    for i in range(2):
        expect[f"vehicle{i}.tlog"] = set(tlog_record_ends((out / f"vehicle{i}.tlog").read_bytes()))
    for name, ends in expect.items():
        sizes = rec.sizes.get(name, [])
        assert len(sizes) >= 5, f"{name}: {len(sizes)} writes seen (not written through os.write?)"
        cut = [s for s in sizes if s not in ends]
        assert not cut, f"{name}: a kill after these writes would leave a partial piece at bytes {cut[:5]}"
        assert sizes[-1] == (out / name).stat().st_size
    assert len(rec.sizes["log.csv"]) < len(strict_csv_rows(out / "log.csv"))  # whole samples at a time
    # summary.json only ever replaced by a whole document: each .tmp written whole, in one write
    docs = [json.loads(d) for d in rec.tmp_docs]
    assert len(docs) >= 6 and rec.sizes["summary.json.tmp"] == [len(d) for d in rec.tmp_docs]
    assert all(d["complete"] is False for d in docs[:-1]) and docs[-1]["complete"] is True
    rows = strict_csv_rows(out / "log.csv")  # read once for every checkpoint's stage
    assert {"takeoff", "transition", "guidance"} <= {_stage_at(rows, d["sim_time_s"]) for d in docs}
    assert json.loads((out / "summary.json").read_bytes()) == docs[-1]
    assert not (out / "summary.json.tmp").exists()


def _stage_at(rows: list[list[str]], t: float) -> str:
    """The stage of the log row (of ``rows``, log.csv's) at time ``t`` (a summary checkpoint)."""
    for r in rows:
        if abs(float(r[0]) - t) < 1e-3:
            return r[CSV_COLUMNS.index("stage")]
    return "none"
