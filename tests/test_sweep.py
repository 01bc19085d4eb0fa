"""Studies without Ray: the study file, its axes and cells checked by the missions' readers, the study
directory and what ``dngvf compare DIR`` prints for it (the Ray runs: test_sweep_ray.py)."""

import json
from pathlib import Path

import pytest

from missions.cli import main
from missions.config.flight import MISSIONS_DIR
from missions.sweep.cells import CellResult, CellStatus
from missions.sweep.results import StudyDir, StudyDirError, load_study_dir
from missions.sweep.run import cell_record, manifest
from missions.sweep.stats import format_study, group_by
from missions.sweep.study import MissionKind, StudyConfigError, load_study, set_key

SITL = MISSIONS_DIR / "sitl_8vtol.toml"
CIRCLE = MISSIONS_DIR / "circle-case1.toml"


def write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_set_key_sets_a_copy_and_creates_missing_tables() -> None:
    base = {"guidance": {"kc": [1.0, 2.0]}, "phase": [{"v": [1.0]}]}
    out = set_key(base, "guidance.kc", [3.0, 4.0])
    assert out["guidance"]["kc"] == [3.0, 4.0] and base["guidance"]["kc"] == [1.0, 2.0]
    assert set_key(base, "faults.loss", 0.2)["faults"] == {"loss": 0.2}
    assert set_key(base, "phase[0].v", [2.0])["phase"] == [{"v": [2.0]}]
    with pytest.raises(ValueError, match=r"guidance.kc is a list, not a table"):
        set_key(base, "guidance.kc.x", 1)
    with pytest.raises(ValueError, match=r"phase\[3\]: the mission has no such table"):
        set_key(base, "phase[3].v", 1)


def test_cells_are_the_product_with_field_and_seed_aliases(tmp_path: Path) -> None:
    study = load_study(write(tmp_path, """
[study]
name = "s"
base = "sitl_8vtol"
repeat = 2
[axes]
field = ["gvf", "dngvf"]
guidance.kc = [[0.02, 0.01], [0.04, 0.02]]
"""))
    assert study.kind is MissionKind.FLIGHT and study.base == SITL
    assert [a.key for a in study.axes] == ["field", "guidance.kc"]  # an unquoted dotted key is the same
    assert study.columns == ("field", "guidance.kc", "seed")
    assert len(study.cells) == 8 and len({c.id for c in study.cells}) == 8
    c = study.cells[3]  # field gvf, the second kc, its second run
    assert (c.field, c.repeat, c.seed) == ("gvf", 1, 1)
    assert c.tables["guidance"]["field"] == "gvf" and c.tables["guidance"]["kc"] == [0.04, 0.02]
    assert c.tables["sim"]["seed"] == 1  # run r of a cell: its seed + r
    assert [c.field for c in study.cells] == ["gvf"] * 4 + ["dngvf"] * 4


def test_a_kinematic_missions_fields_are_an_implicit_axis(tmp_path: Path) -> None:
    study = load_study(write(tmp_path, '[study]\nname = "k"\nbase = "circle-case1"\n[axes]\nseed = [0, 1]\n'))
    assert study.kind is MissionKind.KINEMATIC
    assert [(c.field, c.seed) for c in study.cells] == [("gvf", 0), ("dgvf", 0), ("gvf", 1), ("dgvf", 1)]
    assert study.cells[1].tables["mission"]["fields"] == ["dgvf"]
    assert study.cells[2].tables["initial"]["seed"] == 1


def test_cell_identity_is_its_resolved_mission(tmp_path: Path) -> None:
    a = load_study(write(tmp_path, '[study]\nname = "a"\nbase = "circle-case1"\n[axes]\nseed = [0, 1]\n'))
    b = load_study(write(tmp_path, '[study]\nname = "b"\nbase = "circle-case1"\n[axes]\nseed = [1]\n',
                         "b.toml"))
    assert b.cells[0].id == a.cells[2].id  # same mission, same cell, whatever the study
    assert a.digest != b.digest
    with pytest.raises(StudyConfigError, match=r"axes: the cells seed=1 and seed=1 are the same mission"):
        load_study(write(tmp_path, '[study]\nname = "c"\nbase = "circle-case1"\n[axes]\nseed = [1, 1]\n'))


def test_an_unknown_axis_key_is_refused_naming_it(tmp_path: Path) -> None:
    p = write(tmp_path, '[study]\nname = "x"\nbase = "sitl_8vtol"\n[axes]\n"guidance.kcc" = [1.0]\n')
    with pytest.raises(StudyConfigError) as exc:
        load_study(p)
    assert str(exc.value) == (
        f"{p}: axes.guidance.kcc: not a key of the flight mission: {SITL}: guidance.kcc: unknown key "
        f"(allowed here: field, k, kc, max_substeps, min_substeps, rate_hz, singular_threshold, tau0, v, vc)")
    p = write(tmp_path, '[study]\nname = "x"\nbase = "circle-case1"\n[axes]\n"nosuch.key" = [1]\n')
    with pytest.raises(StudyConfigError, match=r"axes.nosuch.key: not a key of the kinematic mission: .*"
                                                r"circle-case1.toml: nosuch: unknown key"):
        load_study(p)


def test_a_bad_value_is_refused_with_the_missions_own_message(tmp_path: Path) -> None:
    p = write(tmp_path, '[study]\nname = "x"\nbase = "sitl_8vtol"\n[axes]\n'
                        '"guidance.kc" = [[0.02, 0.01], [-0.04, 0.02]]\n')
    with pytest.raises(StudyConfigError) as exc:
        load_study(p)
    assert str(exc.value) == (f"{p}: axes.guidance.kc: value [-0.04, 0.02] refused by the mission: {SITL}: "
                              f"guidance.kc: entries must be > 0, got [-0.04, 0.02]")
    p = write(tmp_path, '[study]\nname = "x"\nbase = "sitl_8vtol"\n[axes]\nfield = ["gvf", "xgvf"]\n')
    with pytest.raises(StudyConfigError, match=r"axes.field: value \"xgvf\" refused by the mission: .*"
                                                r"guidance.field: unknown value 'xgvf'"):
        load_study(p)
    # keys that hold together are checked per cell: a 30-s flight needs a shorter settle time
    p = write(tmp_path, '[study]\nname = "x"\nbase = "sitl_8vtol"\n[axes]\n"flight.duration_s" = [30.0]\n')
    with pytest.raises(StudyConfigError) as exc:
        load_study(p)
    assert str(exc.value) == (f"{p}: axes: the cell flight.duration_s = 30.0 is refused by the mission: "
                              f"{SITL}: metrics.settle_s: must be < flight.duration_s = 30.0, got 50.0")


@pytest.mark.parametrize(("text", "message"), [
    ('[study]\nname = "x"\n', r"study.base: missing required key"),
    ('[study]\nname = "x"\nbase = "nosuch"\n', r"study.base: no mission 'nosuch'"),
    ('[study]\nname = "x"\nbase = "sitl_8vtol"\nrepeat = 0\n', r"study.repeat: must be >= 1, got 0"),
    ('[study]\nname = "x"\nbase = "sitl_8vtol"\n[axes]\nseed = 3\n',
     r"axes.seed: expected a non-empty list of values, got integer 3"),
    ('[study]\nname = "x"\nbase = "sitl_8vtol"\n[axes]\nseed = [1]\n"sim.seed" = [2]\n',
     r"axes.sim.seed: sets sim.seed, as another axis does"),
    ('[study]\nname = "x"\nbase = "sitl_8vtol"\nfoo = 1\n', r"study.foo: unknown key"),
])
def test_bad_study_files_are_refused(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(StudyConfigError, match=message):
        load_study(write(tmp_path, text))


def test_the_cli_refuses_a_bad_study_before_ray_starts(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    p = write(tmp_path, '[study]\nname = "x"\nbase = "sitl_8vtol"\n[axes]\n"guidance.kcc" = [1.0]\n')
    assert main(["sweep", str(p), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"dngvf sweep: error: {p}: axes.guidance.kcc: not a key of the flight mission")
    assert not (tmp_path / "out").exists()
    assert main(["sweep", str(p), "--out", str(tmp_path / "out"), "--address", "http://x"]) == 1
    assert "--address must be auto or ray://HOST:PORT, got 'http://x'" in capsys.readouterr().err


def _fake_study_dir(tmp_path: Path) -> tuple[Path, dict]:
    """A kinematic study's directory with made-up results (no run): 2 fields x 2 seeds, one failed."""
    study = load_study(write(tmp_path, '[study]\nname = "k"\nbase = "circle-case1"\n[axes]\nseed = [0, 1]\n'))
    man = manifest(study)
    d = StudyDir.open(tmp_path / "out", man)
    for i, c in enumerate(study.cells):
        if i == 3:
            res = CellResult.failed(c.id, "ParameterError: boom")
        else:
            res = CellResult(c.id, CellStatus.COMPLETE, "", 10.0, 0.5,
                             (("avg_es", 1.0 + i), ("avg_ec1", 0.1 * i), ("avg_ec2", None),
                              ("diverged_at_s", None), ("evaluations", 100.0)), (("summary.json", b"{}"),))
        d.write_cell(c.id, cell_record(c, res), res.files)
    d.write_tables()
    return d.path, man


def test_a_study_directory_refuses_another_study(tmp_path: Path) -> None:
    out, man = _fake_study_dir(tmp_path)
    other = load_study(write(tmp_path, '[study]\nname = "k"\nbase = "circle-case1"\n[axes]\nseed = [5]\n',
                             "o.toml"))
    with pytest.raises(StudyDirError) as exc:
        StudyDir.open(out, manifest(other))
    assert str(exc.value) == (f"{out}: holds another study ('k', 4 cells, digest {man['digest'][:12]}); this "
                              f"one is 'k', 2 cells, digest {other.digest[:12]}: choose another --out or "
                              f"remove it")
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "x").write_text("")
    with pytest.raises(StudyDirError, match=r"holds no study \(study.json\)"):
        StudyDir.open(tmp_path / "runs", man)


def test_a_study_directory_reads_back_and_resumes(tmp_path: Path) -> None:
    out, man = _fake_study_dir(tmp_path)
    (out / "cells" / f".{man['cells'][0]['id']}.tmp").mkdir()  # a cell being written when killed
    d = StudyDir.open(out, man)
    assert sorted(d.results) == sorted(c["id"] for c in man["cells"])
    assert not list((out / "cells").glob(".*"))
    rows = load_study_dir(out).rows()
    lines = (out / "results.csv").read_text().splitlines()
    assert lines[0] == ("cell,repeat,seed,field,status,error,sim_time_s,wall_time_s,avg_es,avg_ec1,avg_ec2,"
                        "diverged_at_s,evaluations")
    assert lines[4].endswith(",1,dgvf,failed,ParameterError: boom,,,,,,,")
    assert [r["avg_es"] for r in rows] == [1.0, 2.0, 3.0, None]


def test_compare_groups_a_study_by_field_and_axis(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, _ = _fake_study_dir(tmp_path)
    rec = load_study_dir(out)
    by_field = {g.value: g for g in group_by(rec, "field")}
    s = by_field["gvf"].stat("avg_es")
    assert s is not None and (s.n, s.mean, s.min, s.max) == (2, 2.0, 1.0, 3.0)
    assert s.std == pytest.approx(2 ** 0.5)
    assert by_field["dgvf"].runs == 1  # the failed cell is not in the statistics
    text = format_study(rec)
    assert "avg_ec2" not in text  # no run has it
    assert "failed cells (1; not in the statistics):" in text
    plots, js = tmp_path / "pl", tmp_path / "s.json"
    assert main(["compare", str(out), "--plots", str(plots), "--json", str(js)]) == 0
    assert capsys.readouterr().out.startswith(f"study 'k' (kinematic, base {CIRCLE}): 4 cells, 4 finished "
                                              f"(1 failed)")
    assert sorted(p.name for p in (tmp_path / "pl").iterdir()) == ["box_avg_ec1.png", "box_avg_es.png",
                                                                   "box_evaluations.png"]
    doc = json.loads((tmp_path / "s.json").read_text())
    assert doc["groups"]["seed"]["0"]["avg_es"]["mean"] == 1.5
    assert main(["compare", str(out), "--plots", str(tmp_path / "pl")]) == 1  # figures never overwritten
    assert "already holds box_avg_es.png" in capsys.readouterr().err
    assert main(["compare", str(out), str(out)]) == 1
    assert "a study directory is compared on its own" in capsys.readouterr().err
