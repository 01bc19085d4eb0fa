"""The Sec. IV.A ablation: the paper's robust claims on both formations, and `dngvf ablation`."""

import dataclasses
import json
import sys

import numpy as np
import pytest
from helpers import replace_once

import missions.cli as cli
from guidance.ptframe import appendix_a_surface
from missions.config.kinds import FieldKind
from missions.experiments import load_bundled, mission_path, run_fields

GVF, DGVF, NGVF, DNGVF = FieldKind.GVF, FieldKind.DGVF, FieldKind.NGVF, FieldKind.DNGVF


def _assert_robust_claims(runs):
    av = {k: r.averages for k, r in runs.items()}
    for k, r in runs.items():
        assert r.result.diverged_at is None, k
    # DGVF and DNGVF follow the surface better than GVF and NGVF
    for dec in (DGVF, DNGVF):
        for coupled in (GVF, NGVF):
            assert av[dec].es < av[coupled].es, (dec, coupled)
    # DNGVF coordinates best of the four, in both virtual coordinates
    for other in (GVF, DGVF, NGVF):
        assert np.all(av[DNGVF].ec < av[other].ec), other
    return av


@pytest.mark.parametrize("name", ["ablation-taes", "ablation-uniform"])
def test_reduced_ablation_claims(name):
    # 51 robots on the Appendix A surface, the first 120 s (averages over [50, 120] s)
    cfg = dataclasses.replace(load_bundled(name), duration=120.0, window=(50.0, 120.0))
    _assert_robust_claims(run_fields(cfg, jobs=2, show_progress=False))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ablation-taes", "ablation-uniform"])
def test_full_ablation_claims(name):
    cfg = load_bundled(name)
    av = _assert_robust_claims(run_fields(cfg, jobs=2, show_progress=False))
    if name == "ablation-taes":
        # NGVF coordinates better than GVF on the TAES formation (by ~35 % in our runs); on the
        # uniform formation the two are within a few per cent, so nothing is asserted there
        assert np.all(av[NGVF].ec < av[GVF].ec)


def _small_mission(tmp_path):
    text = mission_path("ablation-uniform").read_text()
    text = replace_once(text, "robots = 51", "robots = 9")
    text = replace_once(text, "duration = 500.0", "duration = 10.0")
    text = replace_once(text, "window = [150.0, 500.0]", "window = [5.0, 10.0]")
    path = tmp_path / "small.toml"
    path.write_text(text)
    return path


def test_patched_mission_text_fails_loudly_when_the_text_is_not_there():
    # _small_mission patches the bundled file; if its wording changes, the patch must not silently
    # leave the 51-robot, 500-s mission in place
    assert replace_once("robots = 51\nduration = 5.0\n", "robots = 51", "robots = 9") == (
        "robots = 9\nduration = 5.0\n")
    with pytest.raises(AssertionError, match=r"'robots = 51'.*found 0"):
        replace_once("robots = 50\n", "robots = 51", "robots = 9")
    with pytest.raises(AssertionError, match=r"'x = 1'.*found 2"):
        replace_once("x = 1\nx = 1\n", "x = 1", "x = 2")


def test_cli_ablation_json_layout_and_determinism(tmp_path, capsys, monkeypatch):
    path = _small_mission(tmp_path)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # progress bars are drawn on a terminal only
    outs = []
    for i in range(2):
        out = tmp_path / f"a{i}.json"
        assert cli.main(["ablation", "--mission", str(path), "--seed", "3", "--jobs", "1",
                         "--json", str(out)]) == 0
        outs.append(json.loads(out.read_text()))
    doc = outs[0]
    assert doc["window"] == [5.0, 10.0]
    assert list(doc["methods"]) == ["gvf", "dgvf", "ngvf", "dngvf"]
    for row in doc["methods"].values():
        assert {"avg_es", "avg_ec1", "avg_ec2", "wall_s"} <= set(row)
    for k in doc["methods"]:
        for key in ("avg_es", "avg_ec1", "avg_ec2"):
            assert outs[0]["methods"][k][key] == outs[1]["methods"][k][key]
    captured = capsys.readouterr()
    assert "avg‖e_s‖" in captured.out and "DNGVF" in captured.out
    assert "%" in captured.err  # progress goes to stderr
    # a different seed draws different initial positions, hence different numbers; --quiet: no bars
    out = tmp_path / "b.json"
    assert cli.main(["ablation", "--mission", str(path), "--seed", "4", "--jobs", "1",
                     "--json", str(out), "--quiet"]) == 0
    assert "%" not in capsys.readouterr().err
    other = json.loads(out.read_text())
    assert other["methods"]["gvf"]["avg_es"] != doc["methods"]["gvf"]["avg_es"]


def test_cli_ablation_plots(tmp_path):
    path = _small_mission(tmp_path)
    plots = tmp_path / "png"
    assert cli.main(["ablation", "--mission", str(path), "--jobs", "1", "--plots", str(plots)]) == 0
    names = sorted(p.name for p in plots.glob("*.png"))
    assert "ablation-uniform-errors.png" in names
    assert "ablation-uniform-dngvf-formation.png" in names
    assert "ablation-uniform-reference-points-physical.png" in names  # Fig. 13
    assert "ablation-uniform-reference-points.png" in names  # Fig. 14
    assert all((plots / n).stat().st_size > 1000 for n in names)


def test_cli_ablation_rejects_bad_arguments(tmp_path, capsys):
    with pytest.raises(SystemExit):
        cli.main(["ablation", "--formation", "square"])
    assert cli.main(["ablation", "--mission", str(_small_mission(tmp_path)), "--jobs", "0"]) == 1
    assert "--jobs" in capsys.readouterr().err


@pytest.mark.parametrize("tau_f", [400.0, 900.0, 1400.0, 1900.0])
def test_formation_snapshots_read_as_designed_not_mirrored(tau_f):
    # the TAES lettering on each face of the Appendix A rectangle tube (τf corners at 0, 800,
    # 1000, 1800): on screen the glyph's columns must run left to right and its rows top to
    # bottom; seen from the other side of the surface the letters are mirrored
    import matplotlib.pyplot as plt

    from missions.plots import kinematic as plots

    offsets = load_bundled("ablation-taes").phases[0].formation.offsets()
    offsets -= offsets.mean(axis=1, keepdims=True)
    surface = appendix_a_surface()
    tau = np.column_stack([-2500.0 + offsets[0], tau_f + offsets[1]])
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    plots.draw_formation(ax, surface, tau, surface.f(tau), "k")
    screen = plots.screen_points(ax, surface.f(tau))
    plt.close(fig)
    # glyph_offsets: column c at τ1 = -c · spacing, row r at τ2 = -r · spacing
    assert np.corrcoef(screen[:, 0], -offsets[0])[0, 1] > 0.95
    assert np.corrcoef(screen[:, 1], offsets[1])[0, 1] > 0.95
