"""Obstacle missions flown: gap_8vtol plans its strip before flying and the summary reports each
vehicle's least distance to every obstacle; bad [planning]/[[obstacle]] tables in a flight file are
refused with file, key and reason; a plan that is not clear is never flown."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from helpers import MINIMAL_FLIGHT as MINIMAL
from helpers import replace_once, write_file

from guidance.obstacles import Box, Sphere, VerticalCylinder, signed_distances
from guidance.planning import surface_clearance
from missions.cli import main
from missions.compare import format_table, load_run
from missions.config.flight import FlightConfigError, load_flight, parse_flight, resolve_mission
from missions.logs import SUMMARY_KEYS, MetricsAccumulator, RunStatus
from missions.plots.flight import write_plots
from missions.plots.obstacles import draw_obstacles_3d, draw_obstacles_top
from missions.runner import PlanNotClearError, fly

# 3 vehicles, formation long enough to pass every obstacle once: the tower (≈ 37 s), the balloon,
# the gate (≈ 127 s) and the hangar (≈ 159 s)
N, DURATION = 3, 170.0
OBSTACLES = {"gate-north", "gate-south", "tower", "hangar", "balloon"}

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


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    m = load_flight(resolve_mission("gap_8vtol")).with_overrides(vehicles=N, duration_s=DURATION)
    res = fly(m, tmp_path_factory.mktemp("gap") / "dngvf")
    assert res.status is RunStatus.COMPLETE
    return res.out_dir


@pytest.fixture(scope="module")
def summary(run_dir: Path) -> dict:
    return json.loads((run_dir / "summary.json").read_text())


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


def test_flight_clears_every_obstacle(run_dir: Path, summary: dict) -> None:
    assert set(SUMMARY_KEYS) <= set(summary) and summary["complete"]
    d_safe = summary["plan"]["d_safe"]
    assert summary["plan"]["clear"] is True and summary["plan"]["flown_min_clearance_m"] > d_safe
    m = summary["metrics"]
    per = m["obstacle_distances_m"]
    assert len(per) == N and all(set(d) == OBSTACLES for d in per)
    assert m["min_obstacle_distance_m"] == pytest.approx(min(min(d.values()) for d in per))
    assert m["min_obstacle_distance_m"] > 0, m  # positive under DNGVF
    # at every guidance tick: the point the field steers each vehicle to, f(τ), is on the planned strip,
    # which clears every obstacle by d_safe (checked below on a 4× denser grid than the planner's,
    # whose cells are at most 1.11 m × 0.57 m: any point of the strip is within half a diagonal,
    # 0.62 m, of a grid point, and the distance is 1-Lipschitz); and the vehicle, ‖e_s‖ from f(τ), is
    # at least that clearance less ‖e_s‖ away (triangle inequality; CSV rounding 1 cm)
    mission = load_flight(resolve_mission("gap_8vtol")).with_overrides(vehicles=N, duration_s=DURATION)
    with (run_dir / "log.csv").open(newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["t_formation_s"]]
    x = np.array([[float(r[k]) for k in ("x_m", "y_m", "z_m")] for r in rows])
    tau = np.array([[float(r["tau1"]), float(r["tau2"])] for r in rows])
    es = np.array([float(r["es_m"]) for r in rows])
    d_f = signed_distances(mission.obstacles, mission.flown_surface().f(tau)).min(axis=0)
    d_x = signed_distances(mission.obstacles, x).min(axis=0)
    assert len(rows) == N * round(DURATION * 5) and d_f.min() >= d_safe - 0.65, d_f.min()
    assert np.all(d_x >= d_f - es - 0.01), (d_x - d_f + es).min()
    assert m["min_obstacle_distance_m"] <= d_x.min() + 1e-3  # the summary's covers every sample and chord
    assert m["min_obstacle_vehicle"] in range(N) and math.isfinite(m["min_obstacle_time_s"])
    # the team did pass every obstacle (the planned strip is 24-26 m wide in the 40 m gap; the
    # balloon floats 37 m above the route, 27 m from it)
    assert min(d["tower"] for d in per) < 15.0
    assert min(min(d["gate-north"], d["gate-south"]) for d in per) < 15.0
    assert min(d["hangar"] for d in per) < 15.0
    assert min(d["balloon"] for d in per) < 35.0


def test_flown_strip_clears_d_safe_on_a_much_denser_grid() -> None:
    m = load_flight(resolve_mission("gap_8vtol"))
    p = m.planned()
    assert p is not None and m.plan is not None
    st, s = m.plan.settings, p.surface
    (a, b), (fa, fb) = s.domain_r, s.domain_f
    # 4 × 4 the planner's sampling, on the surface flown (the fitted circle, τf in its own units)
    tr = np.linspace(a, b, 4 * p.result.n_tau_r, endpoint=False)
    tf = np.linspace(fa, fb, 4 * p.result.n_tau_f, endpoint=False)
    assert surface_clearance(s, m.obstacles, tr, tf).min() >= st.d_safe
    assert s.scale(tr).min() >= st.k_min
    # closed circuit: k, β and their first two derivatives meet across the seam τr = a ≡ b
    eps = 1e-7 * (b - a)
    for prof in (s.scale, s.rotation):
        assert prof.periodic
        lo, hi = prof.evaluate(np.array([a + eps])), prof.evaluate(np.array([b - eps]))
        scale = np.abs(prof.evaluate(tr)).max(axis=1) + 1e-12
        assert np.all(np.abs(lo - hi)[:, 0] <= 1e-4 * scale), prof


def test_compare_of_an_obstacle_run_draws_and_tables_them(run_dir: Path, summary: dict,
                                                          tmp_path: Path) -> None:
    run = load_run(run_dir)
    mission = run.mission()
    assert mission is not None and {o.name for o in mission.obstacles} == OBSTACLES
    table = format_table([run])
    assert "obst m" in table and f"{summary['metrics']['min_obstacle_distance_m']:.2f}" in table
    paths = write_plots(tmp_path / "plots", [run])
    assert [q.name for q in paths] == ["trajectories_top.png", "trajectories_3d.png", "errors_es.png",
                                       "errors_ec.png"]

    import matplotlib.pyplot as plt

    fig = plt.figure()
    ax = fig.add_subplot(1, 2, 1)
    patches = draw_obstacles_top(ax, mission.obstacles)
    assert len(patches) == len(mission.obstacles) and list(ax.patches) == patches
    for o, patch in zip(mission.obstacles, patches, strict=True):
        # the footprint drawn is the obstacle's: box rectangle, cylinder disc, sphere great circle
        ext = patch.get_path().get_extents(patch.get_patch_transform())
        lo, hi = o.bounds
        assert isinstance(o, Box | VerticalCylinder | Sphere)
        assert (ext.x0, ext.y0, ext.x1, ext.y1) == pytest.approx((lo[0], lo[1], hi[0], hi[1]), abs=1e-6)
    assert {t.get_text() for t in ax.texts} == OBSTACLES
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    assert len(draw_obstacles_3d(ax3, mission.obstacles)) == len(mission.obstacles)
    plt.close(fig)


def test_no_obstacles_no_obstacle_metrics() -> None:
    acc = MetricsAccumulator(2)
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
    p = write_file(tmp_path, MINIMAL + patch)
    with pytest.raises(FlightConfigError) as ei:
        load_flight(p)
    e = ei.value
    assert e.path == str(p) and e.key == key and reason in e.reason, str(e)
    assert str(e).startswith(f"{p}: {key}: ")


def test_planned_closure_must_be_the_flown_one(tmp_path: Path) -> None:
    # appendix-b: open in [planning]
    p = write_file(tmp_path, MINIMAL + "[surface]\nclosed = true\n" + PLANNING)
    with pytest.raises(FlightConfigError, match=r"planning\.closed: must equal surface\.closed = true"):
        load_flight(p)


def test_a_plan_that_is_not_clear_is_not_flown(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # a pylon on the reference: no k >= k_min, β can clear it (Remark 5 step 1)
    on_route = replace_once(TOWER, "[605.0, -43.0]", "[440.0, -40.0]")
    p = write_file(tmp_path, MINIMAL + PLANNING + "max_iterations = 10\n" + on_route)
    m = load_flight(p)
    out = tmp_path / "run"
    with pytest.raises(PlanNotClearError, match=r"does not clear the obstacles.*not flying"):
        fly(m, out)
    assert not out.exists()
    assert main(["run", str(p), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "dngvf run: error:" in err and "infeasible" in err and "pylon" in err
    assert not out.exists()


def test_a_mission_is_planned_once_and_the_plan_passed_on(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    # nothing is cached: each caller that has the plan passes it on, so `dngvf run` and fly() plan once
    import missions.config.flight as flight_config
    from missions.runner import make_plan

    calls: list[int] = []
    real = flight_config.plan_surface

    def counting(*args: object, **kwargs: object) -> object:
        calls.append(1)
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(flight_config, "plan_surface", counting)
    on_route = replace_once(TOWER, "[605.0, -43.0]", "[440.0, -40.0]")
    p = write_file(tmp_path, MINIMAL + PLANNING + "max_iterations = 2\n" + on_route)
    m = load_flight(p)
    with pytest.raises(PlanNotClearError):
        fly(m, tmp_path / "run")
    assert len(calls) == 1
    assert main(["run", str(p), "--out", str(tmp_path / "run"), "--quiet"]) == 1
    assert len(calls) == 2
    planned = m.planned()
    assert len(calls) == 3 and planned is not None
    assert m.flown_surface(planned) is planned.surface and len(calls) == 3  # given: not planned again
    assert make_plan(m, planned).guidance.surface is planned.surface and len(calls) == 3
    assert m.planned() is not planned and len(calls) == 4  # no hidden cache: each call plans anew
