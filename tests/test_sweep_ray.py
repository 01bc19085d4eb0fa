"""Studies on a local Ray runtime: the table equals the same cells run one by one (exactly: the seeds
are the cells'), a failing cell is recorded and not fatal, a re-run skips the finished cells, SIGTERM
leaves the directory consistent.

One Ray runtime (2 CPUs) serves the module; the tests share the xdist group "ray", so that they run on
one pytest worker, one after the other, and the runtime is started once."""

import csv
import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from missions.cli import main
from missions.sweep.cells import run_cell
from missions.sweep.results import load_study_dir, write_tables
from missions.sweep.run import cell_record, manifest, run_study, tasks
from missions.sweep.study import Study, load_study

ray = pytest.importorskip("ray")
# one worker for the module (one shared runtime), and the PX4 SITL tests' worker: the runtime's own
# worker processes beside PX4 SITL, which flies in real time, starve it (CI saw PX4 bank 50.08° past
# its 50° roll limit, measured 37–40° otherwise)
pytestmark = pytest.mark.xdist_group("px4")

CIRCLE = """
[mission]
name = "circle-short"
duration = 2.0
window = [1.0, 2.0]
fields = ["gvf", "dgvf"]
[guidance]
dt = 0.01
[surface]
kind = "circle"
radius = 1.0
rate = 2.0
[team]
robots = 3
[gains]
k = [10.0, 10.0]
kc = [10.0]
vc = 1.0
normalize = false
[initial]
seed = 0
tau = [0.0]
tau_spread = 0.5
position_spread = 1.0
[[phase]]
v = [1.0]
[phase.formation]
kind = "zeros"
"""

# the Appendix A surface is built when the run starts (not when the file is read): 4 samples make a
# reference that reverses direction, so that cell fails in its task
APPENDIX = """
[mission]
name = "appendix-short"
duration = 1.0
fields = ["dngvf"]
[guidance]
dt = 0.1
[surface]
kind = "appendix-a"
samples = 5
[team]
robots = 2
[gains]
k = [0.1, 0.1, 0.1]
kc = [0.5, 0.2]
vc = 10.0
[[phase]]
v = [-1.0, 0.0]
[phase.formation]
kind = "zeros"
"""

WALL = ("wall_time_s", "real_time_factor")  # the machine's, not the mission's


@pytest.fixture(scope="module")
def runtime():
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
             logging_level="WARNING")
    yield
    ray.shutdown()


def kinematic_study(tmp_path: Path) -> Study:
    (tmp_path / "circle.toml").write_text(CIRCLE)
    p = tmp_path / "study.toml"
    p.write_text('[study]\nname = "circle"\nbase = "circle.toml"\n[axes]\nfield = ["gvf", "dgvf"]\n'
                 'seed = [0, 1, 2]\n')
    return load_study(p)


def csv_rows(text: str) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k not in WALL} for r in csv.DictReader(io.StringIO(text))]


def one_by_one(study: Study, tmp_path: Path) -> tuple[Path, dict]:
    """The study's cells run here, one after the other, and tabled as the study is."""
    results = {t.cell.id: (cell_record(t.cell, r := run_cell(t)), r) for t in tasks(study)}
    d = tmp_path / "alone"
    d.mkdir()
    write_tables(d, manifest(study), {k: rec for k, (rec, _) in results.items()})
    return d, {k: r for k, (_, r) in results.items()}


def test_a_kinematic_study_equals_its_cells_run_one_by_one(runtime, tmp_path: Path) -> None:
    study = kinematic_study(tmp_path)
    rep = run_study(study, tmp_path / "out", quiet=True)
    assert (rep.total, rep.skipped, rep.ran, rep.failed) == (6, 0, 6, 0)
    alone, _ = one_by_one(study, tmp_path)
    got = csv_rows((tmp_path / "out" / "results.csv").read_text())
    assert got == csv_rows((alone / "results.csv").read_text())
    assert [(r["field"], r["seed"], r["status"]) for r in got] == [
        (f, s, "complete") for f in ("gvf", "dgvf") for s in ("0", "1", "2")]
    assert len({r["avg_es"] for r in got}) == 6  # each seed its own start
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert [r["avg_es"] for r in table] == [float(r["avg_es"]) for r in got]

    # a re-run skips every finished cell: nothing runs, nothing is rewritten
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "out" / "cells").glob("*/result.json")}
    seen: list[str] = []
    rep = run_study(study, tmp_path / "out", quiet=True, on_result=lambda c, r: seen.append(c.id))
    assert (rep.skipped, rep.ran, seen) == (6, 0, [])
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    # a cell lost (or never finished) is the only one run again
    lost = study.cells[4]
    for f in (tmp_path / "out" / "cells" / lost.id).iterdir():
        f.unlink()
    (tmp_path / "out" / "cells" / lost.id).rmdir()
    rep = run_study(study, tmp_path / "out", quiet=True, on_result=lambda c, r: seen.append(c.id))
    assert (rep.skipped, rep.ran, seen) == (5, 1, [lost.id])
    assert csv_rows((tmp_path / "out" / "results.csv").read_text()) == got


def test_a_flight_study_equals_its_cells_flown_one_by_one(runtime, tmp_path: Path) -> None:
    p = tmp_path / "study.toml"
    p.write_text('[study]\nname = "flight"\nbase = "sitl_8vtol"\n[axes]\nfield = ["gvf", "dngvf"]\n'
                 '"team.vehicles" = [2]\n"flight.duration_s" = [30.0]\n"metrics.settle_s" = [10.0]\n')
    study = load_study(p)
    rep = run_study(study, tmp_path / "out", quiet=True)
    assert (rep.ran, rep.failed) == (2, 0)
    alone, results = one_by_one(study, tmp_path)
    got = csv_rows((tmp_path / "out" / "results.csv").read_text())
    assert got == csv_rows((alone / "results.csv").read_text())
    assert [r["status"] for r in got] == ["complete", "complete"]
    assert all(float(r["formation_time_s"]) == 30.0 for r in got)
    for c in study.cells:  # the logs come back whole, as `dngvf run` writes them
        d = tmp_path / "out" / "cells" / c.id
        assert sorted(f.name for f in d.iterdir()) == ["events.log", "log.csv", "result.json", "summary.json",
                                                        "vehicle0.tlog", "vehicle1.tlog"]
        assert (d / "log.csv").read_bytes() == dict(results[c.id].files)["log.csv"]


def test_a_failing_cell_is_recorded_and_not_fatal(runtime, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "appendix.toml").write_text(APPENDIX)
    p = tmp_path / "study.toml"
    p.write_text('[study]\nname = "fails"\nbase = "appendix.toml"\n[axes]\n"surface.samples" = [4, 5]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(p), "--out", str(out), "--quiet"]) == 3  # some cells failed
    assert "fails: 2 cells: 0 finished before, 2 run now, 1 failed" in capsys.readouterr().out
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert [(r["surface.samples"], r["status"]) for r in rows] == [("4", "failed"), ("5", "complete")]
    assert rows[0]["error"].startswith("ParameterError: points reverses direction at row 0")
    assert rows[1]["error"] == "" and float(rows[1]["avg_es"]) >= 0
    # finished, failed included: a re-run runs nothing, --retry-failed the failed cell only
    assert main(["sweep", str(p), "--out", str(out), "--quiet"]) == 3
    assert "0 run now" in capsys.readouterr().out
    assert main(["sweep", str(p), "--out", str(out), "--quiet", "--retry-failed"]) == 3
    assert "1 finished before, 1 run now, 1 failed" in capsys.readouterr().out
    # a different study in the same directory is refused
    p.write_text('[study]\nname = "fails"\nbase = "appendix.toml"\n[axes]\n"surface.samples" = [5, 6]\n')
    assert main(["sweep", str(p), "--out", str(out), "--quiet"]) == 1
    assert f"dngvf sweep: error: {out}: holds another study ('fails', 2 cells" in capsys.readouterr().err


@pytest.mark.slow
def test_sigterm_cancels_the_study_and_leaves_its_directory_consistent(tmp_path: Path) -> None:
    """In a process of its own (its own local runtime, started and shut down by the study)."""
    (tmp_path / "circle.toml").write_text(CIRCLE.replace("duration = 2.0", "duration = 6.0")
                                          .replace("window = [1.0, 2.0]", "window = [1.0, 6.0]"))
    p = tmp_path / "study.toml"
    p.write_text('[study]\nname = "circle"\nbase = "circle.toml"\n[axes]\nseed = [0, 1, 2, 3, 4, 5]\n')
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "missions.cli", "sweep", str(p), "--out", str(out), "--workers", "1",
           "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not list((out / "cells").glob("*/result.json")) and time.monotonic() < deadline:
            time.sleep(0.2)
        os.kill(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 143, err
    assert "interrupted (SIGTERM)" in err
    done = sorted(d.name for d in (out / "cells").iterdir())
    assert not [d for d in done if d.startswith(".")]  # no half-written cell
    assert 1 <= len(done) < 12
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert sorted(r["cell"] for r in rows) == done
    assert len(load_study_dir(out).results) == len(done)
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert f"12 cells: {len(done)} finished before, {12 - len(done)} run now, 0 failed" in res.stdout
