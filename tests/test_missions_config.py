"""Mission files: the bundled ones load; malformed ones are refused naming file, key and reason,
before anything runs."""

import tomllib

import numpy as np
import pytest
from helpers import replace_once, write_file

import missions.cli as cli
from guidance.kinematic import Scheme, TauIntegrator
from missions.config.kinds import FieldKind
from missions.config.kinematic import (
    FormationKind,
    MissionConfigError,
    SurfaceKind,
    glyph_offsets,
    load_mission,
)
from missions.experiments import MISSIONS_DIR, initial_state, mission_path

# flight missions (a [flight] table, missions/config/flight.py) are not kinematic experiments
BUNDLED = sorted(p.stem for p in MISSIONS_DIR.glob("*.toml") if "\n[flight]" not in p.read_text())

MINIMAL = """
[mission]
name = "t"
duration = 2.0
window = [1.0, 2.0]
fields = ["gvf", "dngvf"]

[surface]
kind = "torus"
major_radius = 10.0
minor_radius = 3.0

[team]
robots = 3

[gains]
k = [0.1, 0.1, 0.1]
kc = [0.5, 0.2]
vc = 10.0

[[phase]]
v = [0.0, 1.0]
[phase.formation]
kind = "uniform"
coordinate = 2
span = 6.0
"""


def test_every_bundled_mission_loads():
    assert {"ablation-taes", "ablation-uniform", "circle-case1", "circle-case2",
            "cylinder-straight", "cylinder-helix", "torus"} <= set(BUNDLED)
    for name in BUNDLED:
        cfg = load_mission(mission_path(name))
        assert cfg.name == name
        assert cfg.phases[0].start == 0


def test_ablation_missions_match_the_paper_setup():
    for name in ("ablation-taes", "ablation-uniform"):
        cfg = load_mission(mission_path(name))
        assert cfg.robots == 51 and cfg.duration == 500.0 and cfg.window == (150.0, 500.0)
        assert cfg.dt == 0.1 and cfg.scheme is Scheme.HOLD_VELOCITY
        assert cfg.gains.k == (0.1, 0.1, 0.1) and cfg.gains.kc == (0.5, 0.2)
        assert cfg.gains.vc == 10.0 and cfg.phases[0].v == (0.5, 1.0)
        assert cfg.surface.kind is SurfaceKind.APPENDIX_A
        assert cfg.fields == tuple(FieldKind)
        assert cfg.initial.tau == (0.0, 0.0)
        lap = cfg.build_graph().laplacian()
        assert np.all(np.diag(lap) == 2)  # ring
    taes = load_mission(mission_path("ablation-taes")).phases[0]
    assert taes.formation_kind is FormationKind.GLYPH and taes.formation.n == 51
    uni = load_mission(mission_path("ablation-uniform")).phases[0]
    np.testing.assert_allclose(np.diff(uni.formation.offsets()[1]), 2000.0 / 51)
    np.testing.assert_allclose(uni.formation.offsets()[0], 0.0)


def test_glyph_offsets_layout():
    d1, d2 = glyph_offsets(["#.#", ".#."], (10.0, 5.0))
    # column-major order, first column leads (largest τ1), first row on top (largest τ2)
    np.testing.assert_allclose(d1, [10.0, 0.0, -10.0])
    np.testing.assert_allclose(d2, [2.5, -2.5, 2.5])


def test_minimal_mission_defaults(tmp_path):
    cfg = load_mission(write_file(tmp_path, MINIMAL))
    assert cfg.scheme is Scheme.HOLD_VELOCITY and cfg.integrator is TauIntegrator.EXPONENTIAL
    assert cfg.dt == 0.1 and cfg.substeps == 2 and cfg.gains.singular_threshold == 0.1
    assert cfg.fields == (FieldKind.GVF, FieldKind.DNGVF)
    xi0 = initial_state(cfg)
    np.testing.assert_array_equal(xi0, initial_state(cfg))  # seeded
    assert xi0.shape == (3, 5)


@pytest.mark.parametrize(
    ("old", "new", "key", "reason"),
    [
        ("robots = 3", "robots = 3\ncolour = 1", "team.colour", "unknown key"),
        ('name = "t"', 'name = "t"\nspeed = 3', "mission.speed", "unknown key"),
        ("robots = 3", 'robots = "three"', "team.robots", "expected an integer, got string"),
        ("vc = 10.0", 'vc = "fast"', "gains.vc", "expected a number, got string"),
        ("duration = 2.0", "duration = true", "mission.duration", "expected a number, got boolean"),
        ("k = [0.1, 0.1, 0.1]", "k = [0.1, -0.1, 0.1]", "gains.k", "entries must be > 0"),
        ("kc = [0.5, 0.2]", "kc = [0.5, 0.0]", "gains.kc", "entries must be > 0"),
        ("vc = 10.0", "vc = -10.0", "gains.vc", "must be > 0"),
        ("kc = [0.5, 0.2]", "kc = [0.5]", "gains.kc", "expected 2 numbers"),
        ('fields = ["gvf", "dngvf"]', 'fields = ["gvf", "xgvf"]', "mission.fields[1]",
         "unknown field 'xgvf'"),
        ('kind = "torus"', 'kind = "sphere"', "surface.kind", "unknown value 'sphere'"),
        ("minor_radius = 3.0", "minor_radius = 30.0", "surface.kind", "invalid torus surface"),
        ("window = [1.0, 2.0]", "window = [1.0, 3.0]", "mission.window", "0 <= a < b <= duration"),
        ("v = [0.0, 1.0]", "v = [0.0, 0.0]", "phase[0].v", "must not be all zero"),
        ("span = 6.0", "span = 6.0\nextra = 2", "phase[0].formation.extra", "unknown key"),
        ("coordinate = 2", "coordinate = 3", "phase[0].formation.coordinate", "must be 1..2"),
        ("[gains]", '[guidance]\nscheme = "zoh"\n\n[gains]', "guidance.scheme",
         "unknown value 'zoh'"),
        ("[gains]", "[guidance]\ndt = 0.3\n\n[gains]", "mission.duration", "not a multiple"),
    ],
)
def test_errors_name_file_key_and_reason(tmp_path, old, new, key, reason):
    path = write_file(tmp_path, replace_once(MINIMAL, old, new))
    with pytest.raises(MissionConfigError) as info:
        load_mission(path)
    err = info.value
    assert isinstance(err, ValueError)
    assert err.key == key and reason in err.reason
    assert str(path) in str(err) and key in str(err)


def test_inconsistent_delta_is_refused(tmp_path):
    bad = replace_once(
        MINIMAL,
        'kind = "uniform"\ncoordinate = 2\nspan = 6.0',
        'kind = "matrices"\n'
        "delta1 = [[0, 1, 2], [-1, 0, 1], [-2, -1, 0]]\n"
        "delta2 = [[0, 1, 2], [-1, 0, 5], [-2, -5, 0]]\n",
    )
    with pytest.raises(MissionConfigError) as info:
        load_mission(write_file(tmp_path, bad))
    assert info.value.key == "phase[0].formation.delta2"
    assert "Δ inconsistent" in info.value.reason and "(4c)" in info.value.reason
    ok = replace_once(bad, "[-1, 0, 5], [-2, -5, 0]", "[-1, 0, 1], [-2, -1, 0]")
    cfg = load_mission(write_file(tmp_path, ok, "ok.toml"))
    assert cfg.phases[0].formation_kind is FormationKind.MATRICES


def test_glyph_count_must_match_the_team(tmp_path):
    bad = replace_once(MINIMAL, 'kind = "uniform"\ncoordinate = 2\nspan = 6.0',
                       'kind = "glyph"\nrows = ["##", "#."]\nspacing = [1.0, 1.0]')
    cfg = load_mission(write_file(tmp_path, bad))
    assert cfg.phases[0].formation.n == 3
    with pytest.raises(MissionConfigError, match=r"phase\[0\]\.formation\.rows: the glyph has 4"):
        load_mission(write_file(tmp_path, replace_once(bad, '"#."', '"##"'), "b.toml"))


def test_syntax_error_and_missing_file(tmp_path):
    with pytest.raises(MissionConfigError, match=r"\(syntax\)"):
        load_mission(write_file(tmp_path, "[mission\nname = 1"))
    with pytest.raises(MissionConfigError, match=r"\(file\): cannot read"):
        load_mission(tmp_path / "nope.toml")
    with pytest.raises(MissionConfigError, match="phase: missing required key"):
        load_mission(write_file(tmp_path, MINIMAL.split("[[phase]]")[0], "nophase.toml"))


def test_cli_refuses_a_bad_mission_before_running(tmp_path, capsys):
    path = write_file(tmp_path, replace_once(MINIMAL, "vc = 10.0", "vc = -1.0"))
    assert cli.main(["kinematic", str(path), "--json", str(tmp_path / "out.json")]) == 1
    err = capsys.readouterr().err
    assert f"{path}: gains.vc: must be > 0" in err
    assert not (tmp_path / "out.json").exists()
    assert cli.main(["ablation", "--mission", str(path)]) == 1


def test_cli_kinematic_runs_a_mission(tmp_path, capsys):
    path = write_file(tmp_path, MINIMAL)
    out = tmp_path / "res.json"
    assert cli.main(["kinematic", str(path), "--field", "dngvf", "--json", str(out)]) == 0
    import json

    doc = json.loads(out.read_text())
    assert doc["window"] == [1.0, 2.0] and list(doc["methods"]) == ["dngvf"]
    assert set(doc["methods"]["dngvf"]) >= {"avg_es", "avg_ec1", "avg_ec2", "wall_s"}
    assert "DNGVF" in capsys.readouterr().out
    assert cli.main(["kinematic", str(path), "--field", "bogus"]) == 1


def test_toml_files_are_plain_toml():
    for name in BUNDLED:
        with mission_path(name).open("rb") as fh:
            assert "mission" in tomllib.load(fh)


def test_non_finite_delta_names_the_matrix(tmp_path):
    bad = replace_once(
        MINIMAL,
        'kind = "uniform"\ncoordinate = 2\nspan = 6.0',
        'kind = "matrices"\n'
        "delta1 = [[0, nan, 0], [0, 0, 0], [0, 0, 0]]\n"
        "delta2 = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]\n",
    )
    with pytest.raises(MissionConfigError) as info:
        load_mission(write_file(tmp_path, bad))
    assert info.value.key == "phase[0].formation.delta1"
    assert "non-finite" in info.value.reason


def test_a_run_too_large_to_record_is_refused_before_running(tmp_path, capsys):
    path = write_file(tmp_path, replace_once(MINIMAL, "[gains]", "[guidance]\ndt = 1e-9\n\n[gains]"))
    with pytest.raises(MissionConfigError) as info:
        load_mission(path)
    assert info.value.key == "guidance.dt" and "GB" in info.value.reason
    assert cli.main(["kinematic", str(path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"dngvf kinematic: error: {path}: guidance.dt:")
