"""`dngvf paper` shortened (3 vehicles, 60 s of formation) end to end, and `dngvf compare` on its runs:
table, JSON, figures; DNGVF ahead of GVF on all three averages, as in the paper."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from missions.cli import main
from missions.compare import CompareError, format_table, load_run, table_rows


@pytest.fixture(scope="module")
def paper_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("paper") / "out"
    assert main(["paper", "--out", str(out), "--vehicles", "3", "--duration", "60", "--jobs", "1"]) == 0
    return out


def test_paper_writes_both_runs_plots_and_json(paper_dir: Path) -> None:
    assert {p.name for p in paper_dir.iterdir()} == {"gvf", "dngvf", "plots", "comparison.json"}
    assert sorted(p.name for p in (paper_dir / "plots").iterdir()) == [
        "errors_ec.png", "errors_es.png", "trajectories_3d.png", "trajectories_top.png"]
    for p in (paper_dir / "plots").iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    rows = json.loads((paper_dir / "comparison.json").read_text())["runs"]
    assert [r["field"] for r in rows] == ["gvf", "dngvf"]
    assert all(r["complete"] and r["vehicles"] == 3 for r in rows)


def test_dngvf_beats_gvf_on_the_short_mission(paper_dir: Path) -> None:
    gvf, dngvf = (load_run(paper_dir / f).summary["metrics"] for f in ("gvf", "dngvf"))
    for k in ("avg_es", "avg_ec1", "avg_ec2"):
        assert dngvf[k] < gvf[k], k


def test_compare_command_table_json_plots(paper_dir: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    dirs = [str(paper_dir / "dngvf"), str(paper_dir / "gvf")]
    assert main(["compare", *dirs, "--json", str(tmp_path / "c.json"), "--plots", str(tmp_path / "p")]) == 0
    out = capsys.readouterr().out
    assert "avg‖e_s‖" in out and "DNGVF" in out and "GVF" in out and "50–60" in out
    data = json.loads((tmp_path / "c.json").read_text())["runs"]
    assert [r["field"] for r in data] == ["dngvf", "gvf"]
    assert len(list((tmp_path / "p").glob("*.png"))) == 4
    runs = [load_run(d) for d in dirs]
    t, es, ec = runs[0].mean_errors()
    assert t.size == 300 and es.shape == (300,) and ec.shape == (300, 2)
    assert table_rows(runs)[0]["window_s"] == pytest.approx([50.0, 60.0])
    assert format_table(runs).count("\n") == 4  # header, rule, two runs, note


def test_compare_never_overwrites_its_outputs(paper_dir: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    run = str(paper_dir / "dngvf")
    (tmp_path / "c.json").write_text("mine")
    assert main(["compare", run, "--json", str(tmp_path / "c.json")]) == 1
    err = capsys.readouterr()
    assert "c.json: exists; it is never overwritten" in err.err and err.out == ""  # before the table
    assert (tmp_path / "c.json").read_text() == "mine"
    plots = tmp_path / "p"
    plots.mkdir()
    (plots / "errors_es.png").write_bytes(b"mine")
    assert main(["compare", run, "--plots", str(plots), "--json", str(tmp_path / "new.json")]) == 1
    assert "already holds errors_es.png" in capsys.readouterr().err
    assert sorted(q.name for q in plots.iterdir()) == ["errors_es.png"]
    assert (plots / "errors_es.png").read_bytes() == b"mine" and not (tmp_path / "new.json").exists()
    (plots / "other.txt").write_text("unrelated")  # a directory with other files is fine
    (plots / "errors_es.png").unlink()
    assert main(["compare", run, "--plots", str(plots)]) == 0
    assert len(list(plots.glob("*.png"))) == 4 and (plots / "other.txt").read_text() == "unrelated"


def test_compare_refuses_a_directory_that_is_not_a_run(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(CompareError, match=r"no summary\.json"):
        load_run(tmp_path)
    (tmp_path / "summary.json").write_text("{not json")
    with pytest.raises(CompareError, match="unreadable"):
        load_run(tmp_path)
    assert main(["compare", str(tmp_path)]) == 1
    assert "unreadable" in capsys.readouterr().err
