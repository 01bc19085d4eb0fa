"""Obstacle missions flown: gap_8vtol plans its strip before flying and the summary reports each
vehicle's least distance to every obstacle; bad [planning]/[[obstacle]] tables in a flight file are
refused with file, key and reason; a plan that is not clear is never flown."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from missions.cli import main
from missions.flight_config import FlightConfigError, load_flight, parse_flight, resolve_mission
from missions.logs import SUMMARY_KEYS, RunStatus, _MetricsAccumulator
from missions.runner import PlanNotClearError, fly

# 3 vehicles, formation long enough to pass the tower (≈ 37 s), the balloon and the gate (≈ 127 s)
N, DURATION = 3, 135.0

MINIMAL = """
[mission]
name = "t"

[team]
vehicles = 3

[guidance]
k = [0.002, 0.002, 0.002]
kc = [0.02, 0.01]
v = [0.0, -1.0]
vc = 15.0
"""
PLANNING = """
[planning]
spacing_m = 3.0
n_tau_f = 48
"""
TOWER = """
[[obstacle]]
kind = "cylinder"
name = "pylon"
center = [605.0, -43.0]
radius = 4.0
z_max = 160.0
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "m.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def summary(tmp_path_factory: pytest.TempPathFactory) -> dict:
    m = load_flight(resolve_mission("gap_8vtol")).with_overrides(vehicles=N, duration_s=DURATION)
    res = fly(m, tmp_path_factory.mktemp("gap") / "dngvf")
    assert res.status is RunStatus.COMPLETE
    return json.loads((res.out_dir / "summary.json").read_text())


def test_gap_mission_loads_and_plans_the_strip_it_flies() -> None:
    m = load_flight(resolve_mission("gap_8vtol"))
    assert m.vehicles == 8 and m.closed and m.plan is not None and m.plan.closed
    assert [o.name for o in m.obstacles] == ["gate-north", "gate-south", "tower", "hangar", "balloon"]
    p = m.planned()
    assert p is not None and p.result.clear and p.result.initial_min_clearance_m < 0  # the obstacles matter
    assert p.flown_min_clearance_m > m.plan.settings.d_safe  # the fitted-circle strip clears too
    assert p.surface.domain_r == m.build_surface().domain_r and p.surface.closed_r
    d = m.to_dict()
    assert parse_flight(d).to_dict() == d  # the summary's copy reads back, obstacles included


def test_flight_clears_every_obstacle(summary: dict) -> None:
    assert set(SUMMARY_KEYS) <= set(summary) and summary["complete"]
    assert summary["plan"]["clear"] is True and summary["plan"]["flown_min_clearance_m"] > 8.0
    m = summary["metrics"]
    per = m["obstacle_distances_m"]
    assert len(per) == N and all(set(d) == {"gate-north", "gate-south", "tower", "hangar", "balloon"}
                                 for d in per)
    assert m["min_obstacle_distance_m"] == pytest.approx(min(min(d.values()) for d in per))
    assert m["min_obstacle_distance_m"] > 0, m  # positive under DNGVF
    assert m["min_obstacle_vehicle"] in range(N) and math.isfinite(m["min_obstacle_time_s"])
    # the team did pass the tower and the gate (the planned strip is 24-26 m wide in the 40 m gap)
    assert min(d["tower"] for d in per) < 15.0
    assert min(min(d["gate-north"], d["gate-south"]) for d in per) < 15.0


def test_no_obstacles_no_obstacle_metrics() -> None:
    acc = _MetricsAccumulator(2)
    assert not {k for k in acc.result((0.0, 1.0)).to_dict((0.0, 1.0)) if "obstacle" in k}


@pytest.mark.parametrize(("patch", "key", "reason"), [
    (PLANNING + '[[obstacle]]\nkind = "pyramid"\n', "obstacle[0].kind", "unknown obstacle kind"),
    (PLANNING + '[[obstacle]]\nkind = "sphere"\ncenter = [0.0, 0.0, 0.0]\n', "obstacle[0].radius",
     "missing required key"),
    (PLANNING + '[[obstacle]]\nkind = "sphere"\ncenter = [0.0, 0.0]\nradius = 1.0\n', "obstacle[0].center",
     "expected 3 numbers"),
    (PLANNING + '[[obstacle]]\nkind = "box"\nlo = [0.0, 0.0, 5.0]\nhi = [1.0, 1.0, 1.0]\n', "obstacle[0].hi",
     "must be > lo"),
    (PLANNING + TOWER + TOWER, "obstacle[1].name", "duplicate obstacle name"),
    (PLANNING + "[obstacle]\nkind = 1\n", "obstacle", "expected an array of tables"),
    (TOWER, "planning", "missing required table"),
    (PLANNING + "d_safe = -1.0\n", "planning.d_safe", "must be >= 0"),
    (PLANNING + "wings = 2\n", "planning.wings", "unknown key"),
    (PLANNING + "formation_radius = 20.0\n", "planning.formation_radius",
     "must equal surface.formation_radius"),
    ("[planning]\nreference = [[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]]\n", "planning.reference",
     "must be surface.reference's points"),
])
def test_bad_obstacle_tables_name_file_key_and_reason(tmp_path: Path, patch: str, key: str,
                                                      reason: str) -> None:
    p = _write(tmp_path, MINIMAL + patch)
    with pytest.raises(FlightConfigError) as ei:
        load_flight(p)
    e = ei.value
    assert e.path == str(p) and e.key == key and reason in e.reason, str(e)
    assert str(e).startswith(f"{p}: {key}: ")


def test_planned_closure_must_be_the_flown_one(tmp_path: Path) -> None:
    p = _write(tmp_path, MINIMAL + "[surface]\nclosed = true\n" + PLANNING)  # appendix-b: open in [planning]
    with pytest.raises(FlightConfigError, match=r"planning\.closed: must equal surface\.closed = true"):
        load_flight(p)


def test_a_plan_that_is_not_clear_is_not_flown(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # a pylon on the reference: no k >= k_min, β can clear it (Remark 5 step 1)
    on_route = TOWER.replace("[605.0, -43.0]", "[440.0, -40.0]")
    p = _write(tmp_path, MINIMAL + PLANNING + "max_iterations = 10\n" + on_route)
    m = load_flight(p)
    out = tmp_path / "run"
    with pytest.raises(PlanNotClearError, match=r"does not clear the obstacles.*not flying"):
        fly(m, out)
    assert not out.exists()
    assert main(["run", str(p), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "dngvf run: error:" in err and "infeasible" in err and "pylon" in err
    assert not out.exists()
