"""Flight mission files: the bundled 8-VTOL mission is the issue's, bad files are refused with file,
key and reason before anything flies, command-line overrides are validated the same way."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import MINIMAL_FLIGHT as MINIMAL
from helpers import replace_once, write_file

from missions.cli import main
from missions.config.flight import (
    FlightConfigError,
    FormationCurve,
    SpreadKind,
    load_flight,
    parse_flight,
    resolve_mission,
)
from missions.config.kinds import FieldKind, GraphKind


def test_bundled_mission_is_the_papers() -> None:
    m = load_flight(resolve_mission("sitl_8vtol"))
    assert m.vehicles == 8 and m.graph is GraphKind.RING and m.field is FieldKind.DNGVF
    assert m.k == (0.002,) * 3 and m.kc == (0.02, 0.01) and m.v == (0.0, -1.0) and m.vc == 15.0
    assert m.rate_hz == 5.0 and m.altitude_m == 80.0 and m.duration_s == 400.0 and m.tau0 == (0.0, 0.0)
    assert m.reference_name == "appendix-b" and len(m.reference) == 9 and m.formation_radius == 30.0
    assert m.formation_curve is FormationCurve.CIRCLE_FIT and m.spread is SpreadKind.EVEN
    assert m.window() == (50.0, 400.0) and not m.project_tau
    f = m.build_formation()
    period = m.formation_period()
    assert np.all(f.delta1 == 0)
    assert f.delta2[1, 0] == pytest.approx(period / 8) and f.delta2[7, 0] == pytest.approx(7 * period / 8)
    s = m.build_surface()
    pts = s.f(np.zeros((1, 2)))  # τ = 0: on the reference's first point, 30 m ahead along T
    assert np.linalg.norm(pts[0] - np.array([280.0, 80.0, 100.0])) == pytest.approx(30.0, rel=1e-6)


def test_minimal_file_gets_every_default(tmp_path: Path) -> None:
    m = load_flight(write_file(tmp_path, MINIMAL))
    assert m.vehicles == 3 and m.duration_s == 400.0 and m.settle_s == 50.0 and m.log_rate_hz == 5.0
    assert m.spread is SpreadKind.EVEN and m.formation_samples == 100 and not m.closed
    assert parse_flight(m.to_dict()).to_dict() == m.to_dict()  # the summary's copy reads back


@pytest.mark.parametrize(("patch", "key", "reason"), [
    ("[team]\nvehicles = 0\n", "team.vehicles", "must be >= 1"),
    ('[team]\nvehicles = "8"\n', "team.vehicles", "expected an integer"),
    ("[team]\nvehicles = 3\nwings = 2\n", "team.wings", "unknown key"),
    ('[team]\nvehicles = 3\ngraph = "star"\n', "team.graph", "unknown value 'star'"),
    ("[guidance]\nk = [0.002, 0.002]\nkc = [0.02, 0.01]\nv = [0.0, -1.0]\nvc = 15.0\n", "guidance.k",
     "expected 3 numbers"),
    ("[guidance]\nk = [0.002, 0.002, 0.002]\nkc = [0.02, 0.01]\nv = [0.0, 0.0]\nvc = 15.0\n", "guidance.v",
     "must not be all zero"),
    ("[guidance]\nk = [0.002, 0.002, 0.002]\nkc = [0.02, 0.01]\nv = [0.0, -1.0]\n", "guidance.vc",
     "missing required key"),
    ('[guidance]\nk = [0.002, 0.002, 0.002]\nkc = [0.02, 0.01]\nv = [0.0, -1.0]\nvc = 15.0\nfield = "x"\n',
     "guidance.field", "unknown value"),
    ("[guidance]\nk = [0.002, 0.002, 0.002]\nkc = [-0.02, 0.01]\nv = [0.0, -1.0]\nvc = 15.0\n", "guidance.kc",
     "entries must be > 0"),
    ("[guidance]\nk = [0.002, 0.0, 0.002]\nkc = [0.02, 0.01]\nv = [0.0, -1.0]\nvc = 15.0\n", "guidance.k",
     "entries must be > 0"),
    ('[guidance]\nk = [0.002, 0.002, 0.002]\nkc = [0.02, 0.01]\nv = [0.0, -1.0]\nvc = "fast"\n',
     "guidance.vc", "expected a number, got string"),
    ("[guidance]\nk = [0.002, 0.002, 0.002]\nkc = [0.02, 0.01]\nv = [0.0, -1.0]\nvc = 15.0\nratee = 5\n",
     "guidance.ratee", "unknown key"),
    ("[sim]\nseed = 1.5\n", "sim.seed", "expected an integer"),
    ("[flight]\naltitude_m = nan\n", "flight.altitude_m", "must be finite"),
    ('[surface]\nreference = [["0", "0", "0"], [1, 2, 3]]\n', "surface.reference", "(numbers)"),
    ("[surface]\nreference = [[0, 0, 0], [1, 2]]\n", "surface.reference", "list of [x, y, z] points"),
    ("[flight]\nduration_s = -1.0\n", "flight.duration_s", "must be > 0"),
    ("[metrics]\nsettle_s = 500.0\n", "metrics.settle_s", "must be < flight.duration_s"),
    ("[surface]\nreference = [[0, 0, 0]]\n", "surface.reference", "at least two"),
    ("[surface]\nreference = [[0, 0, 0], [0, 0, 0], [1, 0, 0]]\n", "surface.reference",
     "cannot build the surface"),
    ('[surface]\nformation = "square"\n', "surface.formation", "unknown value"),
    ('[formation]\nkind = "offsets"\nd1 = [0, 0]\nd2 = [0, 1, 2]\n', "formation.d1", "expected 3 numbers"),
    ("[sim]\nturbulence_severity = 9\n", "sim.turbulence_severity", "within [0, 7]"),
    ("[sim]\nwind_ned_m_s = [0, 150, 0]\n", "sim.wind_ned_m_s", "within ±100 m/s"),
    ("[log]\nrate_hz = 0\n", "log.rate_hz", "must be > 0"),
])
def test_bad_files_name_file_key_and_reason(tmp_path: Path, patch: str, key: str, reason: str) -> None:
    table = patch.split("]", 1)[0] + "]"
    base = MINIMAL
    if table in base:  # replace the minimal file's table by the patched one
        start = base.index(table)
        nxt = base.find("\n[", start + 1)
        base = base[:start] + (base[nxt + 1:] if nxt >= 0 else "")
    p = write_file(tmp_path, base + "\n" + patch)
    with pytest.raises(FlightConfigError) as ei:
        load_flight(p)
    e = ei.value
    assert e.path == str(p) and e.key == key and reason in e.reason, str(e)
    assert str(e).startswith(f"{p}: {key}: ")


@pytest.mark.parametrize("table", ["mission", "team", "guidance"])
def test_a_missing_required_table_is_named(tmp_path: Path, table: str) -> None:
    start = MINIMAL.index(f"[{table}]")
    nxt = MINIMAL.find("\n[", start + 1)
    p = write_file(tmp_path, MINIMAL[:start] + (MINIMAL[nxt + 1:] if nxt >= 0 else ""))
    with pytest.raises(FlightConfigError) as ei:
        load_flight(p)
    assert ei.value.key == table and ei.value.reason == "missing required table"


def test_unreadable_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(FlightConfigError, match=r"\(file\): cannot read"):
        load_flight(tmp_path / "missing.toml")
    with pytest.raises(FlightConfigError, match=r"\(syntax\)"):
        load_flight(write_file(tmp_path, "[mission\nname = 1"))


def test_wind_override_is_bounded_like_the_world() -> None:
    m = load_flight(resolve_mission("sitl_8vtol"))
    with pytest.raises(FlightConfigError, match=r"--wind: .*at most 100 m/s"):
        m.with_overrides(wind_ned_m_s=(0.0, -100.5, 0.0))
    assert m.with_overrides(wind_ned_m_s=(100.0, -100.0, 0.0)).wind_ned_m_s == (100.0, -100.0, 0.0)


def test_overrides_are_validated() -> None:
    m = load_flight(resolve_mission("sitl_8vtol"))
    for kw, key in (({"vehicles": 9}, "--vehicles"), ({"vehicles": 0}, "--vehicles"),
                    ({"duration_s": 0.0}, "--duration"), ({"duration_s": True}, "--duration"),
                    ({"seed": -1}, "--seed"),
                    ({"wind_ned_m_s": (1.0, float("nan"), 0.0)}, "--wind")):
        with pytest.raises(FlightConfigError, match=key):
            m.with_overrides(**kw)  # type: ignore[arg-type]
    short = m.with_overrides(vehicles=3, duration_s=30.0, field=FieldKind.GVF)
    assert short.vehicles == 3 and short.window() == (15.0, 30.0)  # a short flight keeps half a window
    f = short.build_formation()
    assert f.delta2[1, 0] == pytest.approx(m.formation_period() / 3)  # re-spread over three


def test_cli_refuses_a_bad_file_before_flying(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = write_file(tmp_path, replace_once(MINIMAL, "vc = 15.0", "vc = -1.0"))
    out = tmp_path / "run"
    assert main(["run", str(p), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert f"{p}: guidance.vc: must be > 0" in err
    assert not out.exists()
    assert main(["run", "sitl_8vtol", "--out", str(out), "--vehicles", "12"]) == 1
    assert "--vehicles" in capsys.readouterr().err and not out.exists()
