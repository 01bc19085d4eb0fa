"""The compiled kinematic runner (``run(..., reference=False)``, the default) against the numpy
reference path (``reference=True``): same record to 1e-9 relative on short runs of the four fields,
on the ablation's PT-frame surface, the torus (with phases), the cylinder, a plane and the circle
path, under every integrator and both schemes; same divergence and exceptions; and the fallback to
the reference for what the kernels do not cover.

The runs are short on purpose: GVF's and NGVF's 500-s ablation runs are chaotic (a 1-ulp change of
the start moves their Table I averages by 1e-4 and 4e-3, docs/kinematic.md), so two correct
implementations that round differently agree to 1e-9 only before that amplification sets in.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import guidance as g
from guidance.kinematic import KinematicResult, Phase, Scheme, TauIntegrator, run, scatter_positions
from missions.config.kinds import FieldKind
from missions.experiments import build_phases, initial_state, load_bundled

pytest.importorskip("numba")

FIELDS = ("gvf", "dgvf", "ngvf", "dngvf")
RTOL = 1e-9


def _dev(a: np.ndarray, b: np.ndarray) -> float:
    """Max |a - b| relative to max |a| (NaN where both are NaN counts as equal)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    both = np.isnan(a) & np.isnan(b)
    assert np.array_equal(np.isnan(a), np.isnan(b)), "NaN in one record only"
    diff = np.where(both, 0.0, np.abs(a - b))
    return float(diff.max() / max(np.nanmax(np.abs(a)), 1e-300))


def _assert_same(ref: KinematicResult, fast: KinematicResult, window: tuple[float, float] | None) -> None:
    assert not ref.compiled and fast.compiled
    assert fast.evaluations == ref.evaluations  # same sub-step counts (racing included)
    assert fast.diverged_at == ref.diverged_at
    np.testing.assert_array_equal(fast.times, ref.times)
    np.testing.assert_array_equal(fast.phase, ref.phase)
    for name in ("states", "es", "ec", "gain_factor", "xi_star"):
        assert _dev(getattr(ref, name), getattr(fast, name)) <= RTOL, name
    # r_nc = 1 + χn·χc / ‖χn‖² is ill-conditioned near the surface (‖χn‖ → 0, where it is NaN):
    # a 1e-12 change of the state moves it by up to ~1e-8 there (NGVF, 6 s: 1.4e-9 of its range)
    assert _dev(ref.r_nc, fast.r_nc) <= 1e-7
    if window is not None:
        a, b = ref.averages(*window), fast.averages(*window)
        assert abs(a.es - b.es) <= RTOL * abs(a.es)
        np.testing.assert_allclose(b.ec, a.ec, rtol=RTOL, atol=0)


def _both(xi0, phases, duration, **kw) -> tuple[KinematicResult, KinematicResult]:
    return run(xi0, phases, duration, reference=True, **kw), run(xi0, phases, duration, **kw)


@pytest.fixture(scope="module")
def taes():
    cfg = load_bundled("ablation-taes")
    surface = cfg.surface.build()
    return cfg, surface, initial_state(cfg, surface)


@pytest.mark.parametrize("name", FIELDS)
def test_ablation_surface_each_field(taes, name):
    cfg, surface, xi0 = taes
    phases = build_phases(cfg, FieldKind(name), surface)
    ref, fast = _both(xi0, phases, 6.0, dt=cfg.dt, substeps=cfg.substeps)
    _assert_same(ref, fast, (2.0, 6.0))
    # the states move by metres: a kernel that returned its input would fail
    assert np.abs(fast.states[-1] - fast.states[0]).max() > 1.0
    if name == "ngvf":
        # 60 periods at 2 sub-steps would be 60 · 4 + 1 evaluations: some periods raced (and the
        # equal counts above say the same ones), and the gain adaptation acted
        assert ref.evaluations > 60 * 4 + 1
        assert np.any(ref.gain_factor != 1.0)


# RK4 needs h' · rate < 2.8, and GVF's consensus rate reaches 1150/s on this surface
# (docs/kinematic.md): with fewer sub-steps it is unstable and amplifies rounding exponentially
@pytest.mark.parametrize(("integrator", "substeps"),
                         [(TauIntegrator.EXPONENTIAL_EULER, 3), (TauIntegrator.RK4, 50)])
@pytest.mark.parametrize("name", ["gvf", "dngvf"])
def test_ablation_surface_other_integrators(taes, name, integrator, substeps):
    cfg, surface, xi0 = taes
    phases = build_phases(cfg, FieldKind(name), surface)
    ref, fast = _both(xi0, phases, 2.0, dt=cfg.dt, substeps=substeps, integrator=integrator)
    _assert_same(ref, fast, (1.0, 2.0))


@pytest.mark.parametrize("name", FIELDS)
def test_torus_with_phases(name):
    cfg = load_bundled("torus")
    cfg = dataclasses.replace(cfg, phases=tuple(
        dataclasses.replace(p, start=p.start / 10.0) for p in cfg.phases))
    surface = cfg.surface.build()
    phases = build_phases(cfg, FieldKind(name), surface)
    assert len(phases) == 3
    ref, fast = _both(initial_state(cfg, surface), phases, 30.0, dt=cfg.dt, substeps=cfg.substeps)
    _assert_same(ref, fast, (10.0, 30.0))
    assert set(fast.phase.tolist()) == {0, 1, 2}


@pytest.mark.parametrize("name", FIELDS)
def test_cylinder_and_plane(name):
    n = 6
    form = g.Formation.from_offsets(np.zeros(n), np.arange(n) * 0.7)
    for surface in (g.Cylinder(radius=2.0), g.Plane(origin=(1.0, -2.0, 0.5), u=(0.3, 0.1, 0.0),
                                                    w=(0.0, 0.2, 0.1))):
        fld = g.make_field(name, surface=surface, graph=g.Graph.complete(n), formation=form,
                           k=(0.5, 0.4, 0.3), kc=(0.5, 0.2), v=(0.5, 1.0), vc=2.0)
        xi0 = scatter_positions(surface, np.random.default_rng(3).uniform(-1, 1, (n, 2)),
                                np.random.default_rng(4), 1.5)
        ref, fast = _both(xi0, [Phase(0.0, fld)], 8.0, dt=0.1, substeps=2)
        _assert_same(ref, fast, (4.0, 8.0))


@pytest.mark.parametrize("mission", ["circle-case1", "circle-case2"])
def test_circle_path_raw_field(mission):
    cfg = load_bundled(mission)
    surface = cfg.surface.build()
    xi0 = initial_state(cfg, surface)
    for kind in cfg.fields:
        phases = build_phases(cfg, kind, surface)
        ref, fast = _both(xi0, phases, 2.0, dt=cfg.dt, scheme=cfg.scheme,
                          integrator=cfg.integrator, substeps=cfg.substeps)
        _assert_same(ref, fast, (1.0, 2.0))


@pytest.mark.parametrize("name", ["dgvf", "dngvf"])
def test_hold_field_divergence_is_the_references(name):
    # the decoupled fields diverge within a second under scheme (a) on this plane (docs/kinematic.md)
    plane = g.Plane(u=(0.1, 0.0, 0.0), w=(0.0, 0.1, 0.0))
    n = 8
    form = g.Formation.from_offsets(np.zeros(n), np.arange(n) * 30.0)
    fld = g.make_field(name, surface=plane, graph=g.Graph.ring(n), formation=form, k=0.1,
                       kc=(0.5, 0.2), v=(0.5, 1.0), vc=10.0)
    xi0 = scatter_positions(plane, np.zeros((n, 2)), np.random.default_rng(0), 5.0)
    ref, fast = _both(xi0, [Phase(0, fld)], 30.0, scheme=Scheme.HOLD_FIELD)
    assert ref.diverged_at is not None and ref.diverged_at < 30.0
    assert fast.diverged_at == ref.diverged_at
    np.testing.assert_array_equal(fast.times, ref.times)
    # the first periods are the linear regime: same numbers there
    k = min(5, ref.times.size)
    assert _dev(ref.states[:k], fast.states[:k]) <= RTOL


class _Flat:
    """A user surface the kernels do not know (the plane z = 0)."""

    def f(self, tau):
        return np.column_stack([tau[:, 0], tau[:, 1], np.zeros(len(tau))])

    def jacobian(self, tau):
        j = np.zeros((len(tau), 3, 2))
        j[:, 0, 0] = j[:, 1, 1] = 1.0
        return j


def test_unknown_surface_and_directed_graph_fall_back_to_the_reference():
    n = 4
    form = g.Formation.zeros(n)
    xi0 = scatter_positions(_Flat(), np.zeros((n, 2)), np.random.default_rng(0), 1.0)
    fld = g.make_field("dngvf", surface=_Flat(), graph=g.Graph.ring(n), formation=form)
    res = run(xi0, [Phase(0, fld)], 1.0)
    assert not res.compiled
    np.testing.assert_array_equal(res.states, run(xi0, [Phase(0, fld)], 1.0, reference=True).states)
    # a directed ring: the exponential step needs the augmented expm of the reference
    plane = g.Plane()
    fld = g.make_field("dngvf", surface=plane, graph=g.Graph.ring(n, directed=True), formation=form)
    assert not run(xi0, [Phase(0, fld)], 1.0).compiled
    # ... while RK4 needs no flow: compiled, and the reference's numbers
    ref, fast = _both(xi0, [Phase(0, fld)], 1.0, integrator=TauIntegrator.RK4, substeps=2)
    _assert_same(ref, fast, None)


def test_a_state_beyond_finite_arithmetic_diverges_at_once_as_in_the_reference():
    # |x - f(τ)| = 1e200: (k φ)² overflows in the first evaluation; the reference's NonFiniteError
    # there ends the run at 0 with an empty record, and the kernel's error code must do the same
    n = 3
    fld = g.make_field("gvf", surface=g.Cylinder(), graph=g.Graph.ring(n), formation=g.Formation.zeros(n))
    xi0 = scatter_positions(g.Cylinder(), np.zeros((n, 2)), np.random.default_rng(0), 0.5)
    xi0[1, 2] = 1e200
    ref, fast = _both(xi0, [Phase(0, fld)], 1.0)
    assert ref.diverged_at == 0.0 and fast.diverged_at == 0.0
    assert fast.compiled and fast.states.shape[0] == ref.states.shape[0] == 0


def test_equal_inputs_give_bit_identical_fast_runs(taes):
    cfg, surface, xi0 = taes
    phases = build_phases(cfg, FieldKind.NGVF, surface)
    a = run(xi0, phases, 2.0)
    b = run(xi0.copy(), phases, 2.0)
    assert a.compiled and b.compiled
    np.testing.assert_array_equal(a.states, b.states)


def test_cli_reference_flag_gives_the_same_table(tmp_path, monkeypatch):
    import json

    from guidance import kinematic
    from missions import cli
    from missions.experiments import mission_path

    paths: list[bool] = []
    real = kinematic._run_reference

    def spy(*args, **kw):
        paths.append(True)
        return real(*args, **kw)

    monkeypatch.setattr(kinematic, "_run_reference", spy)
    docs = []
    for flag in ([], ["--reference"]):
        out = tmp_path / f"helix{len(flag)}.json"
        assert cli.main(["kinematic", str(mission_path("cylinder-helix")), "--field", "dngvf",
                         "--field", "gvf", "--json", str(out), "--quiet", *flag]) == 0
        docs.append(json.loads(out.read_text()))
        # the default run took the compiled path, --reference the reference path (both fields)
        assert len(paths) == (2 if flag else 0)
    fast, ref = docs
    for kind in ("gvf", "dngvf"):
        for key in ("avg_es", "avg_ec1", "avg_ec2"):
            assert fast["methods"][kind][key] == pytest.approx(ref["methods"][kind][key], rel=RTOL, abs=0)


@pytest.mark.parametrize("name", ["gvf", "dngvf"])
def test_open_reference_surface_beyond_its_ends(name):
    # Appendix B: an open reference, τ_r ∈ [0, ≈ 23618]; v4 = -1 runs τ_r down through 0, where the
    # surface continues as the straight extrusion of the end cross-section (the kernel's `ext` path)
    surface = g.appendix_b_surface()
    n = 5
    form = g.Formation.from_offsets(np.arange(n) * 15.0, np.arange(n) * 60.0)
    fld = g.make_field(name, surface=surface, graph=g.Graph.ring(n), formation=form, k=0.1,
                       kc=(0.5, 0.2), v=(-1.0, 0.5), vc=10.0)
    tau0 = np.column_stack([np.linspace(-30.0, 60.0, n), np.linspace(0.0, 400.0, n)])
    xi0 = scatter_positions(surface, tau0, np.random.default_rng(1), 5.0)
    ref, fast = _both(xi0, [Phase(0, fld)], 5.0)
    _assert_same(ref, fast, (2.0, 5.0))
    tr = ref.states[:, :, 3]
    assert tr.min() < 0.0 < tr.max()  # robots on both sides of the reference's start


def test_without_numba_the_runner_is_the_reference(taes, monkeypatch):
    from guidance import _kernels

    cfg, surface, xi0 = taes
    phases = build_phases(cfg, FieldKind.DNGVF, surface)
    monkeypatch.setattr(_kernels, "available", lambda: False)
    res = run(xi0, phases, 1.0)
    assert not res.compiled
    np.testing.assert_array_equal(res.states, run(xi0, phases, 1.0, reference=True).states)
