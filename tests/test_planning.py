"""Remark 5 planner: the planned surface clears d_safe on a much denser sampling than the planner's,
k >= k_min, k and β are C², the obstacles matter, infeasible cases end with a clear report; the
``dngvf plan`` command and its mission files."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from helpers import write_file
from scipy.interpolate import CubicSpline

from guidance.curves import AppendixACurve, Circle, HermiteCurve
from guidance.errors import GuidanceTypeError, ParameterError
from guidance.obstacles import Box, VerticalCylinder
from guidance.planning import PlanSettings, SurfacePlanner, plan_surface, surface_clearance
from guidance.ptframe import PTFrameSurface, appendix_b_surface
from missions.cli import main
from missions.cli.plan import plot_paths
from missions.config.plan import PlanConfigError, load_plan
from missions.data import PLANS_DIR

MISSION = PLANS_DIR / "gap_8vtol_obstacles.toml"
FAST = {"spacing_m": 3.0, "n_tau_f": 48}  # the planner's own sampling in the fast tests


@pytest.fixture(scope="module")
def cfg():
    return load_plan(MISSION)


@pytest.fixture(scope="module")
def planned(cfg):
    st = replace(cfg.settings, **FAST)
    return plan_surface(cfg.build_reference(), cfg.build_formation(), cfg.obstacles, st)


def _interpolation_bound(prof, t, center):
    """Pointwise bound on ``|prof(t) - center|`` from the knots alone.

    A cubic spline is linear in its knot values and reproduces constants: ``prof(t) - center =
    Σ_i (y_i - center) ℓ_i(t)`` with ``ℓ_i`` the cardinal splines of the same knots and end
    conditions (the spline through the unit vector e_i), so ``|prof(t) - center| <= Σ_i |y_i -
    center| |ℓ_i(t)|``. The ``ℓ_i`` come from scipy's CubicSpline on unit data, not from the
    profile's own coefficients."""
    x, y = prof.knots, prof.values
    if prof.periodic:  # the last knot repeats the first
        eye = np.eye(x.size - 1)
        basis, vals = np.vstack([eye, eye[:1]]), y[:-1]
    else:
        basis, vals = np.eye(x.size), y
    card = CubicSpline(x, basis, bc_type="periodic" if prof.periodic else "not-a-knot")(t)
    return np.abs(card) @ np.abs(vals - center)


def _dense(surface, obstacles, n_r, n_f):
    a, b = surface.domain_r
    tr = np.linspace(a, b, n_r)
    tf = np.linspace(0.0, 2 * np.pi, n_f, endpoint=False)
    return surface_clearance(surface, obstacles, tr, tf)


def test_bundled_mission_loads(cfg):
    assert cfg.name == "gap-8vtol-obstacles"
    assert [o.name for o in cfg.obstacles] == ["gate-north", "gate-south", "tower", "hangar", "balloon"]
    assert cfg.settings.d_safe == 5.0 and cfg.settings.k_min == 0.3
    assert math.isclose(cfg.settings.beta_max, math.radians(60.0))
    assert np.allclose(cfg.reference_points, appendix_b_surface().reference.points)
    assert cfg.formation_radius == 30.0


def test_unplanned_strip_collides(cfg, planned):
    base = appendix_b_surface(fitted_formation=False)  # τf in radians, as _dense samples
    d = {o.name: _dense(base, [o], 3000, 96).min() for o in cfg.obstacles}
    # the gate is narrower than the strip, the tower stands inside its width, the hangar under it
    assert d["gate-north"] < 0 and d["gate-south"] < 0 and d["tower"] < 0
    assert 0 < d["hangar"] < cfg.settings.d_safe
    assert d["balloon"] > 2 * cfg.settings.d_safe
    assert planned.initial_min_clearance_m < 0
    assert planned.reference_min_clearance_m > cfg.settings.d_safe


def test_planned_surface_clears_on_a_much_denser_sampling(cfg, planned):
    assert planned.clear and planned.status == "clear" and not planned.collisions
    assert 0 < planned.iterations < 40
    d_safe = cfg.settings.d_safe
    # planner: 3 m × 48 per cross-section; check: ~0.5 m × 192 (6 × 4 denser)
    n_r = 6 * planned.n_tau_r
    dense = _dense(planned.surface, cfg.obstacles, n_r, 4 * planned.n_tau_f)
    assert dense.min() >= d_safe
    assert planned.min_clearance_m >= d_safe
    assert abs(dense.min() - planned.min_clearance_m) < planned.sampling_guard_m


def test_scale_bounds_and_profiles_are_c2(cfg, planned):
    st = cfg.settings
    a, b = planned.surface.domain_r
    kmin, _ = planned.scale.minimum(a, b)
    assert kmin >= st.k_min
    t = np.linspace(a, b, 20_001)
    assert planned.scale(t).min() >= st.k_min
    # β_max (like k_max) bounds the knots, i.e. the cross-section problem's (k, β); between knots
    # the C² spline can overshoot them, by at most its interpolation bound (no "× 1.3" guess):
    # here max|β| = 19.23° against knots of at most 18.86° and a bound of 19.23° (tight where the
    # neighbouring knots share a sign); |k - 1| reaches 0.677 against a bound of 1.068. The bound
    # and the profile are two evaluations of the same ~40-term sums of O(1) numbers: 1e-12
    assert all(abs(kn.beta) <= st.beta_max + 1e-12 for kn in planned.knots)
    assert all(st.k_lo - 1e-12 <= kn.k <= st.k_max + 1e-12 for kn in planned.knots if kn.kind != "anchor")
    assert np.all(np.abs(planned.rotation(t)) <= _interpolation_bound(planned.rotation, t, 0.0) + 1e-12)
    assert np.all(np.abs(planned.scale(t) - 1.0) <= _interpolation_bound(planned.scale, t, 1.0) + 1e-12)
    for prof in (planned.scale, planned.rotation):
        inner = prof.knots[1:-1]
        inner = inner[(inner > a) & (inner < b)]
        assert inner.size > 5
        eps = 1e-8 * (b - a)
        left, right = prof.evaluate(inner - eps), prof.evaluate(inner + eps)
        on = prof.evaluate(t)
        bound = np.abs(on).max(axis=1)  # max |f|, |f'|, |f''|
        third = np.abs(np.diff(on[2])).max() / (t[1] - t[0])  # max |f'''| (piecewise constant)
        nxt = [bound[1], bound[2], third]
        for order in range(3):
            # a continuous f^(order) moves by at most 2 eps max|f^(order+1)| across the knot
            jump = np.abs(right[order] - left[order])
            assert np.all(jump <= 2.5 * eps * nxt[order] + 1e-9 * bound[order]), order
        # while f''' does jump at the knots: the check can see a discontinuity
        d3_right = (prof.evaluate(inner + 2 * eps)[2] - right[2]) / eps
        d3_left = (left[2] - prof.evaluate(inner - 2 * eps)[2]) / eps
        assert np.abs(d3_right - d3_left).max() > 1e-3 * third


def test_planner_points_are_the_surface(cfg, planned):
    pl = SurfacePlanner(cfg.build_reference(), cfg.build_formation(), cfg.obstacles,
                  replace(cfg.settings, **FAST))
    k = planned.scale.evaluate(pl.tau_r)[0]
    beta = planned.rotation.evaluate(pl.tau_r)[0]
    pts = pl.points(pl.fr, pl.m, k, beta)
    grid = np.stack(np.meshgrid(pl.tau_r, pl.tau_f, indexing="ij"), axis=-1).reshape(-1, 2)
    assert np.allclose(pts.reshape(-1, 3), planned.surface.f(grid), atol=1e-8)


def test_changes_stay_local(cfg, planned):
    # away from the obstacles (more than transition + strip width) the strip is the designed one
    ref = cfg.build_reference()
    a, b = planned.surface.domain_r
    t = np.linspace(a, b, 4000)
    p = ref(t)
    far = np.ones(t.size, bool)
    for o in cfg.obstacles[:4]:
        lo, hi = o.bounds
        c = 0.5 * (lo + hi)
        far &= np.linalg.norm(p[:, :2] - c[:2], axis=1) > 250.0
    assert far.sum() > 1000
    assert np.abs(planned.scale(t[far]) - 1.0).max() < 0.03
    assert np.abs(planned.rotation(t[far])).max() < math.radians(2.0)
    kinds = {kn.kind for kn in planned.knots}
    assert "anchor" in kinds and "planned" in kinds


def test_no_obstacles_and_zero_iterations():
    ref = HermiteCurve.fit(appendix_b_surface().reference.points)
    res = plan_surface(ref, Circle(30.0), [], PlanSettings(**FAST))
    assert res.clear and res.iterations == 0 and res.scale.is_constant
    assert res.min_clearance_m == math.inf
    obs = [Box((650, 956, 0), (690, 990, 160), name="gate-north")]
    res = plan_surface(ref, Circle(30.0), obs, PlanSettings(max_iterations=0, **FAST))
    assert not res.clear and res.status == "iteration-limit" and res.iterations == 0
    assert "iteration limit 0" in res.message
    assert [c.obstacle for c in res.collisions] == ["gate-north"]
    assert res.collisions[0].clearance_m < 0


def _window(center, half, depth=20.0):
    """Four boxes leaving a square window of side 2·half around ``center`` (x-normal)."""
    x, y, z = center
    x0, x1 = x - depth, x + depth
    return [
        Box((x0, y + half, 0), (x1, y + 80, 250), name="left"),
        Box((x0, y - 80, 0), (x1, y - half, 250), name="right"),
        Box((x0, y - half, z + half), (x1, y + half, 250), name="top"),
        Box((x0, y - half, 0), (x1, y + half, z - half), name="bottom"),
    ]


def test_infeasible_window_ends_with_a_clear_report():
    ref = HermiteCurve.fit(appendix_b_surface().reference.points)
    p = ref(np.array([16813.0]))[0]
    # a 20 m square window: the strip would need k·30 <= 10 - d_safe, i.e. k <= 0.17 < k_min
    res = plan_surface(ref, Circle(30.0), _window(p, 10.0), PlanSettings(**FAST))
    assert not res.clear and res.status == "infeasible"
    assert res.message.startswith("infeasible at τr =")
    assert "no scale k" in res.message and "rotation" in res.message
    assert res.history[-1].action == "infeasible"
    assert res.collisions and res.wall_s < 10.0
    assert res.iterations <= 5
    # the returned surface is still a valid one (k >= k_min) and is reported as colliding
    assert res.scale.minimum(*res.surface.domain_r)[0] >= res.settings.k_min


def test_obstacle_on_the_reference_asks_for_replanning():
    ref = HermiteCurve.fit(appendix_b_surface().reference.points)
    p = ref(np.array([16813.0]))[0]
    res = plan_surface(ref, Circle(30.0), [VerticalCylinder(p[:2], 3.0, 200.0, name="pylon")],
                       PlanSettings(**FAST))
    assert res.status == "infeasible" and not res.clear
    assert "Remark 5, step 1" in res.message and res.reference_min_clearance_m < 0


def test_closed_reference_gets_periodic_profiles():
    omega = 2 * np.pi * np.arange(100) / 100
    ref = HermiteCurve.fit(AppendixACurve()(omega), closed=True)
    form = HermiteCurve.fit([[0, 40, 10], [0, -40, 10], [0, -40, -10], [0, 40, -10]], closed=True)
    p0 = ref(np.array([0.0]))[0]
    obs = [VerticalCylinder((p0[0] + 22.0, p0[1] + 45.0), 2.0, 100.0, name="mast")]
    st = PlanSettings(d_safe=2.0, **FAST)
    res = plan_surface(ref, form, obs, st)
    assert res.clear and res.initial_min_clearance_m < 0
    assert res.scale.periodic and res.rotation.periodic
    assert math.isclose(res.scale.period, res.surface.period_r)
    a, b = res.surface.domain_r
    tr = np.linspace(a, b, 6000)
    tf = np.linspace(*res.surface.domain_f, 200, endpoint=False)
    assert surface_clearance(res.surface, obs, tr, tf).min() >= st.d_safe
    for prof, center in ((res.rotation, 0.0), (res.scale, 1.0)):  # see test_scale_bounds_...
        assert np.all(np.abs(prof(tr) - center) <= _interpolation_bound(prof, tr, center) + 1e-12)
    # the surface closes: same points at τr and τr + period
    g = np.stack([np.full(5, a + 10.0), np.linspace(0, 1500, 5)], axis=1)
    g2 = g + np.array([res.surface.period_r, 0.0])
    assert np.allclose(res.surface.f(g), res.surface.f(g2), atol=1e-6)


def test_settings_and_arguments_are_checked():
    for kw, word in [({"k_min": 0.0}, "k_min"), ({"k_max": 0.3}, "k_max"), ({"n_tau_f": 3}, "n_tau_f"),
                     ({"beta_max": 4.0}, "beta_max"), ({"d_safe": -1.0}, "d_safe"),
                     ({"max_iterations": -1}, "max_iterations"), ({"spacing_m": math.nan}, "spacing_m")]:
        with pytest.raises(ParameterError, match=word):
            PlanSettings(**kw)
    ref = HermiteCurve.fit(appendix_b_surface().reference.points)
    with pytest.raises(GuidanceTypeError, match="obstacles"):
        plan_surface(ref, Circle(30.0), ["not an obstacle"])
    with pytest.raises(GuidanceTypeError, match="settings"):
        plan_surface(ref, Circle(30.0), [], settings={"d_safe": 1.0})


# -- the command ---------------------------------------------------------------------------------

SMALL = """
[mission]
name = "t-plan"

[planning]
d_safe = 5.0
spacing_m = 3.0
n_tau_f = 48

[[obstacle]]
kind = "cylinder"
name = "tower"
center = [605.0, -43.0]
radius = 4.0
z_max = 160.0
"""


def test_cli_json_and_report(tmp_path, capsys):
    out = tmp_path / "out" / "plan.json"
    rc = main(["plan", str(write_file(tmp_path, SMALL, "p.toml")), "--json", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "CLEAR" in text and "insert" in text and "tower" in text
    doc = json.loads(out.read_text())
    for key in ("clear", "min_clearance_m", "d_safe", "iterations", "initial_min_clearance_m"):
        assert key in doc
    assert doc["clear"] is True and doc["d_safe"] == 5.0 and doc["iterations"] >= 1
    assert doc["initial_min_clearance_m"] < 0 < doc["d_safe"] <= doc["min_clearance_m"]
    assert doc["mission"] == "t-plan" and doc["collisions"] == []
    assert any(k["kind"] == "planned" for k in doc["knots"])


@pytest.mark.slow
def test_cli_plots(tmp_path):
    rc = main(["plan", str(write_file(tmp_path, SMALL, "p.toml")), "--plots", str(tmp_path / "fig")])
    assert rc == 0
    names = sorted(p.name for p in (tmp_path / "fig").glob("*.png"))
    assert names == ["t-plan-3d.png", "t-plan-clearance.png", "t-plan-profiles.png", "t-plan-top.png"]
    # what the command refuses to overwrite is what it writes
    cfg = load_plan(tmp_path / "p.toml")
    assert sorted(q.name for q in plot_paths(tmp_path / "fig", cfg)) == names


def test_cli_never_overwrites_its_outputs(tmp_path, capsys):
    path = write_file(tmp_path, SMALL, "p.toml")
    (tmp_path / "plan.json").write_text("mine")
    assert main(["plan", str(path), "--json", str(tmp_path / "plan.json")]) == 1
    cap = capsys.readouterr()
    assert "plan.json: exists; it is never overwritten" in cap.err and cap.out == ""  # before planning
    assert (tmp_path / "plan.json").read_text() == "mine"
    fig = tmp_path / "fig"
    fig.mkdir()
    (fig / "t-plan-top.png").write_bytes(b"mine")
    assert main(["plan", str(path), "--plots", str(fig)]) == 1
    assert "already holds t-plan-top.png" in capsys.readouterr().err
    assert [q.name for q in fig.iterdir()] == ["t-plan-top.png"]
    assert (fig / "t-plan-top.png").read_bytes() == b"mine"


def test_cli_infeasible_exits_3_with_report(tmp_path, capsys):
    ref = HermiteCurve.fit(appendix_b_surface().reference.points)
    p = ref(np.array([16813.0]))[0]
    boxes = "".join(
        f'\n[[obstacle]]\nkind = "box"\nname = "{b.name}"\nlo = {list(b.lo)}\nhi = {list(b.hi)}\n'
        for b in _window(p, 10.0)
    )
    path = write_file(tmp_path, SMALL.split("[[obstacle]]")[0] + boxes, "p.toml")
    out = tmp_path / "x.json"
    assert main(["plan", str(path), "--json", str(out)]) == 3
    text = capsys.readouterr().out
    assert "NOT CLEAR (infeasible)" in text and "still colliding" in text
    doc = json.loads(out.read_text())
    assert doc["clear"] is False and doc["status"] == "infeasible" and doc["collisions"]


@pytest.mark.parametrize(
    "text, key, reason",
    [
        ("[mission]\nname = 'x'\n", "planning", "missing required table"),
        ("[planning]\nd_save = 5.0\n", "planning.d_save", "unknown key"),
        ("[planning]\nd_safe = -1.0\n", "planning.d_safe", "must be >= 0"),
        ("[planning]\nk_min = 'low'\n", "planning.k_min", "expected a number"),
        ("[planning]\nn_tau_f = 4\n", "planning.n_tau_f", "must be >= 8"),
        ("[planning]\nk_min = 0.98\n", "planning.k_max", "k_min + k_slack"),
        ("[planning]\nbeta_max_deg = 200.0\n", "planning.beta_max_deg", "<= 180"),
        ("[planning]\nreference = 'appendix-c'\n", "planning.reference", "appendix-b"),
        ("[planning]\nreference = [[0, 0, 0], [1, 0]]\n", "planning.reference[1]", "[x, y, z]"),
        ("[planning]\nreference = [[0, 0, 0], [0, 0, 0], [5, 0, 0]]\n", "planning.reference",
         "repeated consecutive points"),
        ("[planning]\nclosed = true\n", "planning.closed", "open"),
        ("[planning]\n[[obstacle]]\nkind = 'cone'\n", "obstacle[0].kind", "unknown obstacle kind"),
        ("[planning]\n[[obstacle]]\nradius = 1.0\n", "obstacle[0].kind", "missing required key"),
        ("[planning]\n[[obstacle]]\nkind = 'sphere'\ncenter = [0, 0]\nradius = 1.0\n",
         "obstacle[0].center", "expected 3 numbers"),
        ("[planning]\n[[obstacle]]\nkind = 'sphere'\ncenter = [0, 0, 0]\nradius = 0\n",
         "obstacle[0].radius", "must be > 0"),
        ("[planning]\n[[obstacle]]\nkind = 'cylinder'\ncenter = [0, 0]\nradius = 1\nz_max = 5\n"
         "z_min = 5\n", "obstacle[0].z_max", "must be > z_min"),
        ("[planning]\n[[obstacle]]\nkind = 'box'\nlo = [0, 0, 0]\nhi = [1, 0, 1]\n", "obstacle[0].hi",
         "axis y"),
        ("[planning]\n[[obstacle]]\nkind = 'box'\nlo = [0, 0, 0]\nhi = [1, 1, 1]\nheight = 3\n",
         "obstacle[0].height", "unknown key"),
        ("[planning]\n[[obstacle]]\nkind = 'sphere'\nname = 'a'\ncenter = [0, 0, 0]\nradius = 1\n"
         "[[obstacle]]\nkind = 'sphere'\nname = 'a'\ncenter = [9, 0, 0]\nradius = 1\n",
         "obstacle[1].name", "duplicate"),
        ("[planning]\nobstacle = 3\n", "planning.obstacle", "unknown key"),
        ("obstacle = 3\n[planning]\n", "obstacle", "array of tables"),
        ("[planning\n", "(syntax)", ""),
    ],
)
def test_bad_files_name_file_key_and_reason(tmp_path, text, key, reason):
    path = write_file(tmp_path, text, "p.toml")
    with pytest.raises(PlanConfigError) as info:
        load_plan(path)
    err = info.value
    assert err.key == key and reason in err.reason and str(path) in str(err)


def test_cli_bad_file_is_one_line(tmp_path, capsys):
    assert main(["plan", str(tmp_path / "missing.toml")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("dngvf plan: error:") and "cannot read" in err[0]
    path = write_file(tmp_path, "[planning]\nk_max = 2\nk_min = 3\n", "p.toml")
    assert main(["plan", str(path)]) == 1
    assert "planning.k_max" in capsys.readouterr().err


@pytest.mark.slow
def test_bundled_mission_at_its_own_sampling(cfg):
    res = plan_surface(cfg.build_reference(), cfg.build_formation(), cfg.obstacles, cfg.settings)
    assert res.clear
    dense = _dense(res.surface, cfg.obstacles, 4 * res.n_tau_r, 4 * res.n_tau_f)
    assert dense.min() >= cfg.settings.d_safe
    assert isinstance(res.surface, PTFrameSurface)
