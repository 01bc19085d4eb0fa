"""Issue 17's mission (missions/data/taes_51vtol.toml) and the flight-file keys it added: the Appendix A
reference and its similarity transform, a formation curve from points, a glyph formation, the glyph
laid on the ground. The derivation's numbers of docs/taes.md are checked on the built surface; bad
input is refused with the exact file: key: reason."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from guidance.ptframe import appendix_a_surface
from missions.config.flight import (
    FlightConfigError,
    FormationCurve,
    LayoutKind,
    SpreadKind,
    load_flight,
    parse_flight,
    resolve_mission,
)
from missions.config.kinematic import glyph_offsets, load_mission

TAES = resolve_mission("taes_51vtol")


@pytest.fixture(scope="module")
def taes() -> Any:
    return load_flight(TAES)


def _doc(m: Any) -> dict[str, Any]:
    return copy.deepcopy(m.to_dict())


def test_the_bundled_mission_flies_the_ablations_glyph(taes: Any) -> None:
    m = taes
    assert m.vehicles == 51 and m.spread is SpreadKind.GLYPH and m.layout is LayoutKind.FORMATION
    abl = load_mission(resolve_mission("ablation-taes")).phases[0].formation
    d1, d2 = glyph_offsets(list(m.glyph_rows), m.glyph_spacing)
    np.testing.assert_allclose(m.d1, d1)
    np.testing.assert_allclose(m.d2, d2)
    # the ablation's Δ (spacing 40, 40) scaled by 5.5 along τ1 and 5 along τ2
    np.testing.assert_allclose(np.asarray(m.build_formation().deltas[0]), 5.5 * np.asarray(abl.deltas[0]),
                               atol=1e-9)
    np.testing.assert_allclose(np.asarray(m.build_formation().deltas[1]), 5.0 * np.asarray(abl.deltas[1]),
                               atol=1e-9)
    assert m.reference_name == "appendix-a" and m.closed and m.formation_curve is FormationCurve.POINTS
    assert m.v == (0.0, 1.0) and m.k == (0.002,) * 3 and m.kc == (0.02, 0.01) and m.vc == 15.0
    assert parse_flight(m.to_dict(), m.path) == m  # the summary's mission_config reads back


def test_the_surface_is_appendix_a_scaled(taes: Any) -> None:
    s = taes.build_surface()
    a = appendix_a_surface()
    assert s.period_r == pytest.approx(8.0 * a.period_r, rel=1e-12)  # (42): τ runs at 10 × length
    assert s.domain_f == (0.0, 10000.0)  # 10 × the 1000-m perimeter of the ×5 rectangle
    # start: above the ground glyph's centre, the top face's middle at 120 m, T south, N1 east, N2 up
    np.testing.assert_allclose(s.f(np.array([[0.0, 2000.0]]))[0], [37.5, 142.5, 120.0], atol=1e-9)
    frame = s.frame(np.array([0.0]))[0]
    np.testing.assert_allclose(frame, [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-12)
    # the glyph's rows (τf 1500..2500) lie on the flat top face at 0.1 m per unit τf
    tf = np.linspace(1000.0, 3000.0, 41)
    x, jac = s.f_and_jacobian(np.column_stack([np.zeros_like(tf), tf]))
    np.testing.assert_allclose(x[:, 2], 120.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(jac[:, :, 1], axis=1), 0.1, atol=1e-12)


def test_slots_and_speeds_along_the_whole_circuit(taes: Any) -> None:
    """docs/taes.md: over the circuit every pair of slots is ≥ 19.9 m apart (near_m = 16) and the
    DNGVF speed ratio r = ‖J(τ) w‖ / ‖J(τ*) w‖ keeps 15 r within [13.5, 16.5] m/s."""
    s = taes.build_surface()
    d1, d2 = np.asarray(taes.d1), np.asarray(taes.d2)
    w = np.array([-taes.v[1], taes.v[0]])
    least, lo, hi = math.inf, math.inf, 0.0
    for t in np.linspace(0.0, s.period_r, 600, endpoint=False):
        x, jac = s.f_and_jacobian(np.column_stack([t + d1 - d1.mean(), 2000.0 + d2]))
        dist = np.linalg.norm(x[:, None] - x[None], axis=2) + np.diag(np.full(51, np.inf))
        least = min(least, float(dist.min()))
        ref = s.jacobian(np.array([[t, 2000.0]]))[0] @ w
        r = np.linalg.norm(jac @ w, axis=1) / np.linalg.norm(ref)
        lo, hi = min(lo, float(r.min())), max(hi, float(r.max()))
    assert least >= 19.9
    assert 15.0 * lo >= 13.5 and 15.0 * hi <= 16.5


def test_the_glyph_stands_on_the_ground_as_it_flies(taes: Any) -> None:
    g = np.asarray(taes.ground_positions())  # (north, east)
    assert g.shape == (51, 2)
    # vehicle 0 is the T's top-left cell (column 0, row 0): the origin; the S's last cell 19 columns ahead
    np.testing.assert_allclose(g[0], [0.0, 0.0])
    np.testing.assert_allclose(g.max(axis=0), [19 * 15.0, 5 * 15.0])
    dist = np.linalg.norm(g[:, None] - g[None], axis=2) + np.diag(np.full(51, np.inf))
    assert dist.min() == pytest.approx(15.0)  # one cell: < near_m, so the take-off is layered
    # a heading turns the picture: 90° puts the columns along east and the first row north
    east = np.asarray(parse_flight(_with(taes, team={"heading_deg": 90.0})).ground_positions())
    np.testing.assert_allclose(east[:, 1], g[:, 0], atol=1e-9)
    np.testing.assert_allclose(east[:, 0], -g[:, 1], atol=1e-9)


def test_the_grid_layout_is_unchanged() -> None:
    m = load_flight(resolve_mission("sitl_8vtol"))
    assert m.layout is LayoutKind.GRID
    assert m.ground_positions() == tuple((15.0 * (i // 4), 15.0 * (i % 4)) for i in range(8))
    assert "layout" not in m.to_dict()["team"]


def test_the_first_vehicles_of_a_glyph_read_back_as_offsets(taes: Any) -> None:
    m = taes.with_overrides(vehicles=10)
    doc = m.to_dict()
    assert doc["formation"]["kind"] == "offsets" and len(doc["formation"]["d1"]) == 10
    back = parse_flight({**doc, "team": {**doc["team"], "layout": "grid"}})
    np.testing.assert_allclose(np.asarray(back.build_formation().deltas),
                               np.asarray(m.build_formation().deltas), atol=1e-12)


def test_a_transformed_point_list_is_written_as_flown() -> None:
    doc = load_flight(resolve_mission("sitl_8vtol")).to_dict()
    doc["surface"]["reference"] = [[0.0, 0.0, 50.0], [100.0, 0.0, 50.0], [100.0, 100.0, 60.0]]
    doc["surface"].update(reference_scale=2.0, reference_rotation_deg=90.0,
                          reference_offset_m=[1.0, 2.0, 3.0])
    doc["surface"]["closed"] = False
    m = parse_flight(doc)
    np.testing.assert_allclose(m.reference[1], [1.0, 202.0, 103.0], atol=1e-9)  # 2 · Rz(90°) · p + offset
    back = parse_flight(m.to_dict())
    assert back.reference == m.reference and back.reference_scale == 1.0


def _with(m: Any, **tables: dict[str, Any]) -> dict[str, Any]:
    doc = _doc(m)
    for name, patch in tables.items():
        doc.setdefault(name, {}).update(patch)
    return doc


def _drop(doc: dict[str, Any], table: str, *keys: str) -> dict[str, Any]:
    for k in keys:
        doc[table].pop(k, None)
    return doc


def _error(doc: dict[str, Any]) -> str:
    with pytest.raises(FlightConfigError) as ei:
        parse_flight(doc, "m.toml")
    return str(ei.value)


def test_bad_keys_are_refused_with_the_exact_message(taes: Any) -> None:
    assert _error(_with(taes, surface={"closed": False})) == (
        'm.toml: surface.closed: must be true with reference = "appendix-a" (a closed curve: its 100 '
        'samples ring the origin)')
    assert _error(_with(taes, surface={"reference_scale": 0.0})) == (
        "m.toml: surface.reference_scale: must be > 0, got 0.0")
    assert _error(_with(taes, surface={"reference_offset_m": [1.0, 2.0]})) == (
        "m.toml: surface.reference_offset_m: expected 3 numbers, got 2")
    assert _error(_with(taes, surface={"reference": "appendix-c"})) == (
        "m.toml: surface.reference: expected \"appendix-b\", \"appendix-a\" or a list of [x, y, z] points "
        "(numbers), got 'appendix-c'")
    assert _error(_with(taes, surface={"formation_radius": 30.0})) == (
        'm.toml: surface.formation_radius: only with formation = "circle-fit" or "circle" ("points" fits '
        'surface.formation_points)')
    assert _error(_with(taes, surface={"formation": "circle-fit"})) == (
        "m.toml: surface.formation_points: only with formation = \"points\", got formation = 'circle-fit'")
    assert _error(_with(taes, surface={"formation_points": [[0, 1, 0], [0, 0, 1]]})) == (
        "m.toml: surface.formation_points: expected a list of at least three finite [f1, f2, f3] points "
        "(m, in the frame's T, N1, N2), got [[0, 1, 0], [0, 0, 1]]")
    msg = _error(_with(taes, surface={"formation_points": [[0, 1, 0], [0, 1, 0], [0, 0, 1]]}))
    assert msg.startswith("m.toml: surface.formation_points: cannot fit the closed formation curve: ")
    assert _error(_with(taes, formation={"rows": ["#.#"]})) == (
        "m.toml: formation.rows: the glyph has 2 '#' cells but team.vehicles = 51")
    assert _error(_with(taes, formation={"rows": "#####"})) == (
        "m.toml: formation.rows: expected a non-empty list of strings ('#' = a vehicle), got '#####'")
    assert _error(_with(taes, formation={"spacing": [220.0, -1.0]})) == (
        "m.toml: formation.spacing: entries must be > 0, got [220.0, -1.0]")
    even = _drop(_with(taes, formation={"kind": "even"}), "formation", "rows", "spacing")
    assert _error(even) == 'm.toml: team.layout: "formation" needs formation.kind = "glyph", got \'even\''
    assert _error(_with(taes, team={"layout": "circle"})) == (
        "m.toml: team.layout: unknown value 'circle'; expected one of 'grid', 'formation'")
    planning = _with(taes, planning={"reference": [list(p) for p in taes.reference], "closed": True,
                                      "formation_radius": 30.0})
    assert _error(planning) == ('m.toml: planning: needs surface.formation = "circle-fit" or "circle" '
                                "(the planner sweeps the circle of surface.formation_radius)")


def test_the_file_on_disk_is_the_one_documented() -> None:
    text = Path(TAES).read_text(encoding="utf-8")
    assert 'reference = "appendix-a"' in text and 'layout = "formation"' in text
