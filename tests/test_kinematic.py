"""Kinematic runner: the two 10 Hz schemes, τ integrators, phases, metrics, determinism, and the
Sec. III.A circle cases."""

import dataclasses

import numpy as np
import pytest

import guidance as g
from guidance.kinematic import (
    Consensus,
    KinematicResult,
    Phase,
    Scheme,
    TauIntegrator,
    run,
    scatter_positions,
)
from guidance.ptframe import appendix_a_surface
from missions.config.kinds import FieldKind
from missions.experiments import build_phases, load_bundled, run_mission

# a plane with ‖∂f/∂τ‖ = 0.1, like the Appendix A surface: the consensus part of τ̇ runs at
# k_c λmax(L) v_c / ‖J w‖ ≈ 0.5 · 4 · 10 / 0.112 ≈ 180/s, far beyond 2/h = 20/s
STIFF_PLANE = g.Plane(u=(0.1, 0.0, 0.0), w=(0.0, 0.1, 0.0))


def _team(name, n=8, surface=STIFF_PLANE, seed=0, spread=5.0, **kw):
    form = g.Formation.from_offsets(np.zeros(n), np.arange(n) * 30.0)
    opts = dict(k=0.1, kc=(0.5, 0.2), v=(0.5, 1.0), vc=10.0)
    opts.update(kw)
    fld = g.make_field(name, surface=surface, graph=g.Graph.ring(n), formation=form, **opts)
    xi0 = scatter_positions(surface, np.zeros((n, 2)), np.random.default_rng(seed), spread)
    return fld, xi0


def test_stiffness_estimate_exceeds_explicit_limit():
    fld, xi0 = _team("dngvf")
    t = fld.terms(xi0)
    lam = np.linalg.eigvals(np.diag(t.scale * t.r) @ fld.graph.laplacian()).real.max()
    rate = fld.kc.max() * lam
    assert rate * 0.1 > 2.0  # explicit Euler at 10 Hz cannot be stable


@pytest.mark.parametrize("name", ["gvf", "dgvf"])
def test_hold_field_is_unstable_where_hold_velocity_is_not(name):
    fld, xi0 = _team(name)
    b = run(xi0, [Phase(0, fld)], 30.0, scheme=Scheme.HOLD_VELOCITY, substeps=2)
    ec_b = b.averages(15, 30).ec
    # (b) settles from the scattered start (GVF 0.61 m and 1.37; DGVF ~1e-13; a 1e-12 relative
    # change of the start moves them by < 1e-12: the run never nears the singular set)
    assert b.diverged_at is None and b.averages(15, 30).es < 1.0 and ec_b.max() < 2.0
    assert np.all(b.gain_factor == 1.0)
    # (a) in the linear regime, not (a)'s long-run state (a limit cycle or a divergence, whose
    # averages move by 50 % under a 1e-12 change of the start): on the plane with e_c = 0 but for
    # 1e-8 in τ1 along the ring's top Laplacian mode (-1)^i (λ = 4), the first period is the
    # explicit Euler step of the consensus alone (φ = 0, so χn = 0 and ‖χt^ph + χn^ph‖ = ‖J w‖):
    # e_c1 is multiplied by 1 - h k_c1 λmax(D L) = 1 - 0.1 · 0.5 · 4 · 10/‖J w‖ = -16.89. The
    # decoupled field keeps φ = 0 on the plane (Theorem 3), so that factor repeats every period;
    # GVF's convergence term then couples in (measured 17.62). Linear to ~1e-8 · 17⁵: rtol 1e-6
    n = fld.n
    tau = np.column_stack([1e-8 * (-1.0) ** np.arange(n), np.arange(n) * 30.0])
    on = np.concatenate([STIFF_PLANE.f(tau), tau], axis=1)
    t0 = fld.terms(on)
    lam = np.linalg.eigvals(np.diag(t0.scale * t0.r) @ fld.graph.laplacian()).real.max()
    amplification = abs(1.0 - 0.1 * fld.kc[0] * lam)
    a = run(on, [Phase(0, fld)], 0.5, scheme=Scheme.HOLD_FIELD)
    lin = run(on, [Phase(0, fld)], 0.5, scheme=Scheme.HOLD_VELOCITY)
    growth = np.abs(a.ec[:, :, 0]).max(axis=1)
    growth = growth[1:] / growth[:-1]
    assert growth[0] == pytest.approx(amplification, rel=1e-6)
    if fld.decoupled:
        np.testing.assert_allclose(growth, amplification, rtol=1e-6)
    assert np.all(growth > 10.0)
    # (b) from the same start: the fast mode is integrated exactly and what is left never grows
    ec_lin = np.abs(lin.ec[:, :, 0]).max(axis=1)
    assert np.all(ec_lin[1:] <= ec_lin[0])


def test_hold_field_is_fine_when_the_field_is_not_stiff():
    # torus with ‖J‖ ≈ 10-13: consensus rate ≈ 0.5 · 4 · 10 / 13 ≈ 1.5/s, well inside 20/s
    fld, xi0 = _team("dngvf", n=5, surface=g.Torus(10.0, 3.0), spread=2.0)
    fld = g.make_field("dngvf", surface=g.Torus(10.0, 3.0), graph=g.Graph.ring(5),
                       formation=g.Formation.from_offsets(np.zeros(5), np.arange(5) * 0.3),
                       k=0.1, kc=(0.5, 0.2), v=(0.5, 1.0), vc=10.0)
    a = run(xi0, [Phase(0, fld)], 60.0, scheme=Scheme.HOLD_FIELD)
    b = run(xi0, [Phase(0, fld)], 60.0, scheme=Scheme.HOLD_VELOCITY, substeps=2)
    assert a.diverged_at is None
    np.testing.assert_allclose(a.averages(30, 60).ec, b.averages(30, 60).ec, atol=0.02)


def test_held_velocity_bound_for_the_decoupled_fields():
    # h v_c k (1 + ρ²)/‖J w‖ ≈ 0.1 ρ: the big torus (ρ ≈ 40) is beyond 2, the small one is not
    out = {}
    for radii in ((30.0, 10.0), (10.0, 3.0)):
        surf = g.Torus(*radii)
        fld = g.make_field("dgvf", surface=surf, graph=g.Graph.ring(5),
                           formation=g.Formation.from_offsets(np.zeros(5), np.arange(5) * 1.2),
                           k=0.1, kc=(0.5, 0.2), v=(0.0, 1.0), vc=10.0)
        xi0 = scatter_positions(surf, np.zeros((5, 2)), np.random.default_rng(0), 5.0)
        out[radii] = run(xi0, [Phase(0, fld)], 20.0, substeps=2).averages(10, 20).es
    assert out[(30.0, 10.0)] > 50.0
    assert out[(10.0, 3.0)] < 3.0


def _appendix(name, n=8, **kw):
    surf = appendix_a_surface()
    form = g.Formation.from_offsets(np.zeros(n), np.arange(n) * 2000.0 / n)
    fld = g.make_field(name, surface=surf, graph=g.Graph.ring(n), formation=form, k=0.1,
                       kc=(0.5, 0.2), v=(0.5, 1.0), vc=10.0, **kw)
    xi0 = scatter_positions(surf, np.zeros((n, 2)), np.random.default_rng(3), 20.0)
    return fld, xi0


# Why the coupled fields' long-run averages are not asserted here: GVF and NGVF reach the singular
# set ‖χt^ph + χn^ph‖ = 0 on the Appendix A surface within 2-4 s, and from then on their averages
# are chaotic. A 1e-12 relative change of the start moves NGVF's avg‖e_s‖ over [15, 40] (12 robots)
# from 0.432 to 0.436 and 0.440 and GVF's over [10, 25] at 4 sub-steps from 1.025 to 0.994: as much
# as the step does (0.432 at 2 sub-steps, 0.445 at 4), so a 5 % tolerance sat at the edge and the
# newest numpy/OpenBLAS failed it. The decoupled fields never near the set here and their averages
# move by < 1e-9 under the same change; the coupled ones are checked before they reach it.


def _plain_evaluations(steps, substeps, integrator):
    """Field evaluations of a run without racing sub-steps (one per instant, plus per period:
    ETD2RK 2 per sub-step less the reused first, exponential Euler 1 less the reused first)."""
    per = 2 * substeps - 1 if integrator is TauIntegrator.EXPONENTIAL else substeps - 1
    return steps + 1 + steps * per


@pytest.mark.parametrize(("name", "duration"), [("gvf", 1.5), ("dgvf", 3.0), ("dngvf", 3.0)])
def test_exponential_scheme_converges_at_second_order(name, duration):
    # the consensus transient of the Appendix A team (rates ≈ 180/s against h = 0.1 s), up to
    # before any robot nears the singular set (GVF's first gain adaptation is at 1.8 s, NGVF's
    # racing sub-steps start at 3.3 s, so NGVF has no such window). Reference: RK4 at h/32 (it
    # differs from RK4 at h/64 by 8e-6, 3e-5, 6e-5 (GVF, DGVF, DNGVF) in τ, 1e4 times less than the
    # errors below). Measured max |τ - τ_ref| at 2, 4, 8 sub-steps:
    #   ETD2RK     GVF 2.144, 0.5651, 0.1441   DGVF 4.876, 1.715, 0.4480   DNGVF 15.08, 4.455, 1.199
    #   exp-Euler  GVF 8.573, 4.184, 2.066     DGVF 29.03, 17.16, 9.523    DNGVF 68.99, 40.91, 22.72
    # i.e. observed orders (4 -> 8) 1.97, 1.94, 1.89 for ETD2RK, 1.02, 0.85, 0.85 for exponential
    # Euler (pre-asymptotic at 2 -> 4: 1.92, 1.51, 1.76). These are truncation errors: a 1e-12
    # relative change of the start leaves them equal to 6 digits. Asserted: order 2 ± 0.3 and
    # order 1 ± 0.4 at (4, 8) sub-steps: the measured values sit within 0.11 and 0.15 of them,
    # and a first-order scheme (0.85-1.02) falls 0.7 or more below the first band
    fld, xi0 = _appendix(name)
    steps = round(duration / 0.1)
    ref = run(xi0, [Phase(0, fld)], duration, integrator=TauIntegrator.RK4, substeps=32)
    assert np.all(ref.gain_factor == 1.0)

    def error(substeps, integrator):
        res = run(xi0, [Phase(0, fld)], duration, substeps=substeps, integrator=integrator)
        assert res.evaluations == _plain_evaluations(steps, substeps, integrator)  # no racing
        return np.abs(res.states[:, :, 3:] - ref.states[:, :, 3:]).max()

    for integrator, order, band in ((TauIntegrator.EXPONENTIAL, 2.0, 0.3),
                                    (TauIntegrator.EXPONENTIAL_EULER, 1.0, 0.4)):
        observed = np.log2(error(4, integrator) / error(8, integrator))
        assert abs(observed - order) < band, (integrator, observed)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["dgvf", "dngvf"])
def test_exponential_matches_fine_rk4_reference(name):
    # 25 s, averages over [10, 25]; reference RK4 at h/16 (stable: h/16 · 180/s = 1.1 < 2.78; its
    # averages differ from RK4 h/40's by < 1e-4 relative). Measured ETD2RK ×2 against it: DGVF
    # 0.9 %, 0.02 %, 0.03 %; DNGVF 0.3 %, 2.1 %, 2.2 % (avg‖e_s‖, avg|e_c1|, avg|e_c2|), unchanged
    # to 7 digits by a 1e-12 relative change of the start. rtol 0.05: the documented target
    # (docs/kinematic.md, "Against the fine-step reference")
    fld, xi0 = _appendix(name)
    exp = run(xi0, [Phase(0, fld)], 25.0, substeps=2)
    ref = run(xi0, [Phase(0, fld)], 25.0, integrator=TauIntegrator.RK4, substeps=16)
    assert ref.diverged_at is None and np.all(ref.gain_factor == 1.0)
    ex, rf = exp.averages(10, 25), ref.averages(10, 25)
    np.testing.assert_allclose(ex.es, rf.es, rtol=0.05)
    np.testing.assert_allclose(ex.ec, rf.ec, rtol=0.05)


@pytest.mark.parametrize("name", ["dgvf", "dngvf"])
def test_step_independence_of_the_exponential_scheme(name):
    # 25 s, averages over [10, 25]: 2 against 4 sub-steps. Measured differences: DGVF 0.75 %,
    # 0.013 %, 0.014 %; DNGVF 0.23 %, 0.86 %, 0.33 % (avg‖e_s‖, avg|e_c1|, avg|e_c2|); a 1e-12
    # relative change of the start moves them by < 1e-9. rtol 0.05 is the documented step
    # independence of the default (run(): "step-independent to < 5 %"), 6× the largest measured
    fld, xi0 = _appendix(name)
    two = run(xi0, [Phase(0, fld)], 25.0, substeps=2)
    four = run(xi0, [Phase(0, fld)], 25.0, substeps=4)
    for res in (two, four):  # the quantity is well conditioned because the set is never near
        assert np.all(res.gain_factor == 1.0)
    a2, a4 = two.averages(10, 25), four.averages(10, 25)
    np.testing.assert_allclose(a2.es, a4.es, rtol=0.05)
    np.testing.assert_allclose(a2.ec, a4.ec, rtol=0.05)


def test_phi_functions_agree_between_eigh_and_expm_paths():
    fld, _ = _team("gvf", n=6)
    cons = Consensus(fld)
    rng = np.random.default_rng(0)
    d = rng.uniform(1, 80, 6)
    rhs = rng.normal(size=(6, 2))
    for h in (1e-7, 0.05, 0.1):
        flow = cons.flow(d, h)
        sym = (flow.phi(rhs), flow.phi(rhs, order=2))
        cons.symmetric = False
        flow = cons.flow(d, h)
        gen = (flow.phi(rhs), flow.phi(rhs, order=2))
        cons.symmetric = True
        for s, e in zip(sym, gen, strict=True):
            np.testing.assert_allclose(s, e, rtol=1e-9, atol=1e-12 * h)
    # small h: h φ1 → h I, h φ2 → h/2 I
    flow = cons.flow(d, 1e-9)
    np.testing.assert_allclose(flow.phi(rhs), 1e-9 * rhs, rtol=1e-6)
    np.testing.assert_allclose(flow.phi(rhs, order=2), 0.5e-9 * rhs, rtol=1e-6)


def test_directed_graph_runs_through_the_general_path():
    n = 4
    fld = g.make_field("dngvf", surface=STIFF_PLANE, graph=g.Graph.ring(n, directed=True),
                       formation=g.Formation.from_offsets(np.zeros(n), np.arange(n) * 30.0),
                       k=0.1, kc=(0.5, 0.2), v=(0.5, 1.0), vc=10.0)
    xi0 = scatter_positions(STIFF_PLANE, np.zeros((n, 2)), np.random.default_rng(1), 5.0)
    res = run(xi0, [Phase(0, fld)], 6.0, substeps=1)
    assert res.diverged_at is None
    assert res.averages(3, 6).ec.max() < 0.05


def test_determinism_and_seed_dependence():
    a_fld, a0 = _team("ngvf", seed=5)
    _, b0 = _team("ngvf", seed=5)
    _, c0 = _team("ngvf", seed=6)
    np.testing.assert_array_equal(a0, b0)
    assert not np.array_equal(a0, c0)
    ra = run(a0, [Phase(0, a_fld)], 5.0)
    rb = run(b0, [Phase(0, a_fld)], 5.0)
    np.testing.assert_array_equal(ra.states, rb.states)
    np.testing.assert_array_equal(ra.ec, rb.ec)


def test_phases_switch_v_and_formation_at_their_start():
    n = 4
    surf = g.Cylinder(1.0)
    mk = lambda v, off: g.make_field(  # noqa: E731
        "dngvf", surface=surf, graph=g.Graph.ring(n),
        formation=g.Formation.from_offsets(np.zeros(n), off), k=1.0, kc=0.5, v=v, vc=1.0)
    f1 = mk((1.0, 0.0), np.zeros(n))
    f2 = mk((0.0, 1.0), np.arange(n) * 0.5)
    xi0 = scatter_positions(surf, np.zeros((n, 2)), np.random.default_rng(0), 0.0)
    res = run(xi0, [Phase(0, f1, "a"), Phase(10.0, f2, "b")], 20.0)
    assert res.labels == ("a", "b")
    assert np.all(res.phase[res.times < 10 - 1e-9] == 0)
    assert np.all(res.phase[res.times >= 10 - 1e-9] == 1)
    tau = res.states[:, :, 3:]
    k10 = round(10 / 0.1)
    # phase 1: τ2 advances (v4 = 1), τ1 stays; phase 2: τ1 decreases (v5 = 1)
    assert np.all(tau[k10, :, 1] > 5.0) and np.allclose(tau[k10, :, 0], 0.0, atol=1e-9)
    assert np.all(tau[-1, :, 0] < tau[k10, :, 0] - 5.0)
    # the new Δ is reached in phase 2: e_c at the end is small, at the switch it is not
    assert np.abs(res.ec[k10]).max() > 0.4 and np.abs(res.ec[-1]).max() < 1e-3


def test_averages_are_the_trapezoidal_time_mean():
    fld, xi0 = _team("gvf", n=3, surface=g.Torus(10.0, 3.0))
    res = run(xi0, [Phase(0, fld)], 2.0)
    es = np.linalg.norm(res.es, axis=2).mean(axis=1)
    sel = (res.times >= 0.5 - 1e-9) & (res.times <= 1.5 + 1e-9)
    t, y = res.times[sel], es[sel]
    want = np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)) / (t[-1] - t[0])
    assert res.averages(0.5, 1.5).es == pytest.approx(want, rel=1e-12)
    np.testing.assert_allclose(res.mean_ec, np.abs(res.ec).mean(axis=1))
    with pytest.raises(g.ParameterError, match="outside the run"):
        res.averages(1.0, 3.0)
    with pytest.raises(g.ParameterError, match="stop > start"):
        res.averages(1.0, 1.0)


def test_divergence_ends_the_run_and_averages_are_nan():
    # raw (unnormalized) field with k_c = 100: explicit Euler at h = 0.1 multiplies e_c by ~ -39
    n = 4
    surf = g.Torus(10.0, 3.0)
    fld = g.make_field("gvf", surface=surf, graph=g.Graph.ring(n),
                       formation=g.Formation.from_offsets(np.zeros(n), np.arange(n) * 0.2),
                       k=0.1, kc=100.0, v=(0.0, 1.0), vc=1.0, normalize=False)
    xi0 = scatter_positions(surf, np.zeros((n, 2)), np.random.default_rng(0), 1.0)
    res = run(xi0, [Phase(0, fld)], 10.0, scheme=Scheme.HOLD_FIELD)
    assert isinstance(res, KinematicResult)
    assert res.diverged_at is not None and res.diverged_at < 10.0
    assert np.all(np.isfinite(res.states))
    assert np.isnan(res.averages(0.0, 10.0).es)


def test_result_is_frozen_and_run_validates_its_arguments():
    fld, xi0 = _team("gvf", n=3)
    res = run(xi0, [Phase(0, fld)], 1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.dt = 0.2  # type: ignore[misc]
    with pytest.raises(g.ParameterError, match="multiple of dt"):
        run(xi0, [Phase(0, fld)], 1.05)
    with pytest.raises(g.ParameterError, match="first phase must start at 0"):
        run(xi0, [Phase(1.0, fld)], 2.0)
    with pytest.raises(g.ParameterError, match="not a multiple of dt"):
        run(xi0, [Phase(0, fld), Phase(0.55, fld)], 2.0)
    with pytest.raises(g.ParameterError, match="increase"):
        run(xi0, [Phase(0, fld), Phase(0.5, fld), Phase(0.5, fld)], 2.0)
    other, _ = _team("gvf", n=4)
    with pytest.raises(g.ShapeError, match=r"phases\[1\]"):
        run(xi0, [Phase(0, fld), Phase(0.5, other)], 2.0)
    with pytest.raises(g.ParameterError, match="unknown scheme"):
        run(xi0, [Phase(0, fld)], 1.0, scheme="zoh")  # type: ignore[arg-type]
    with pytest.raises(g.ParameterError, match="substeps"):
        run(xi0, [Phase(0, fld)], 1.0, substeps=0)
    with pytest.raises(g.ShapeError):
        run(xi0[:, :4], [Phase(0, fld)], 1.0)
    assert Scheme.parse("hold-field") is Scheme.HOLD_FIELD
    assert TauIntegrator.parse("rk4") is TauIntegrator.RK4


# -- Sec. III.A: the circle, baseline χc° versus decoupled χc^d ---------------------------------


def _circle(case, duration=3.0, **kw):
    cfg = dataclasses.replace(load_bundled(f"circle-case{case}"), duration=duration,
                              window=(0.0, duration))
    return {k: run_mission(cfg, k, **kw).result for k in (FieldKind.GVF, FieldKind.DGVF)}


def test_circle_case1_decoupled_keeps_ec_zero_and_rnc_one():
    res = _circle(1)
    base, dec = res[FieldKind.GVF], res[FieldKind.DGVF]
    assert np.all(base.ec[0] == 0) and np.all(dec.ec[0] == 0)
    assert np.abs(dec.ec).max() < 1e-12
    assert np.abs(base.ec).max() > 1e-2  # the convergence term pulls τ apart
    rnc = dec.r_nc[np.isfinite(dec.r_nc)]
    np.testing.assert_allclose(rnc, 1.0, atol=1e-9)
    assert np.nanmin(base.r_nc) < 0.5  # reinforcing turns antagonistic


def test_circle_case2_decoupled_keeps_es_zero_up_to_the_hold_error():
    coarse = _circle(2, dt=0.01)
    fine = _circle(2, dt=0.002)
    for res in (coarse, fine):
        assert np.all(res[FieldKind.GVF].mean_es[0] == 0)
        assert res[FieldKind.GVF].mean_es.max() > 0.3  # the baseline leaves the path
    # the decoupled term's excursion is the O(dt) held-velocity chord error, not dynamics
    c, f = coarse[FieldKind.DGVF].mean_es.max(), fine[FieldKind.DGVF].mean_es.max()
    assert f < 0.05 * fine[FieldKind.GVF].mean_es.max()
    assert 3.5 < c / f < 6.5


def test_racing_substeps_only_near_the_singular_set():
    from guidance.kinematic import racing_substeps

    fld, _ = _team("ngvf", n=3)
    tau = np.zeros((3, 2))
    on = np.concatenate([STIFF_PLANE.f(tau), tau], axis=1)
    assert racing_substeps(fld, fld.terms(on), 0.1) == 1
    # robot 1 sits ‖J w‖/k ahead of its virtual point along J w: ‖χt^ph + χn^ph‖ = 0
    jw = STIFF_PLANE.jacobian(tau)[1] @ fld.w
    ahead = on.copy()
    ahead[1, :3] += jw / fld.k
    t = fld.terms(ahead)
    assert t.gain_factor[1] != 1.0
    assert 1 < racing_substeps(fld, t, 0.1) <= 16


# -- Sec. II.D (Fig. 3) and the torus of Sec. IV.A (Figs. 9-11) --------------------------------


@pytest.mark.parametrize(("name", "slope"), [("cylinder-straight", 0.0), ("cylinder-helix", -0.5)])
def test_cylinder_paths_of_fig3(name, slope):
    # on x = cos τ1, y = τ2, z = sin τ1 the angle around the axis is τ1, and w = (-v5, v4):
    # v5 = 0 gives lines parallel to y, v5 = 0.5 helices with dθ/dy = -v5 / v4
    res = run_mission(load_bundled(name), FieldKind.DNGVF).result
    x = res.states[res.times >= 10.0]
    theta = np.unwrap(np.arctan2(x[:, :, 2], x[:, :, 0]), axis=0)
    y = x[:, :, 1]
    for i in range(x.shape[1]):
        assert np.ptp(y[:, i]) > 15.0  # the robots travel along the axis
        assert np.polyfit(y[:, i], theta[:, i], 1)[0] == pytest.approx(slope, abs=1e-3)
    np.testing.assert_allclose(np.hypot(x[:, :, 0], x[:, :, 2]), 1.0, atol=0.02)


def test_torus_phases_switch_v_and_formation():
    # the torus mission's three phases, compressed to 50 s each
    cfg = load_bundled("torus")
    phases = tuple(dataclasses.replace(p, start=50.0 * i) for i, p in enumerate(cfg.phases))
    cfg = dataclasses.replace(cfg, duration=150.0, window=(25.0, 150.0), phases=phases)
    res = {k: run_mission(cfg, k).result for k in (FieldKind.GVF, FieldKind.DGVF, FieldKind.DNGVF)}
    k50, k100 = round(49.9 / cfg.dt), round(100.0 / cfg.dt)
    for kind, r in res.items():
        assert r.diverged_at is None
        assert r.labels == ("uniform along the tube", "v4 = 0.5", "circular formation")
        # from its start the third phase's Δ defines e_c (16), and the switch raises it sharply:
        # the circular offsets differ from the uniform ones by radians on every ring link
        third = build_phases(cfg, kind)[2].field
        np.testing.assert_allclose(r.ec[k100], third.coordination_error(r.states[k100, :, 3:]),
                                   atol=1e-12)
        assert r.mean_ec[k100, 1] > r.mean_ec[k100 - 1, 1] + 2.0
    # phase 1: τ2 does not propagate (v4 = 0) and the decoupled fields' τ̇2 is v_c r c2 / den,
    # so their e_c2 decays exponentially from the ring's closing link (≈ 2.5 at the start), while
    # the baseline's convergence term keeps it O(1)
    for kind in (FieldKind.DGVF, FieldKind.DNGVF):
        assert res[kind].mean_ec[0, 1] > 1.0 and res[kind].mean_ec[k50, 1] < 1e-4
    assert res[FieldKind.GVF].mean_ec[k50, 1] > 0.1
    # only DNGVF reaches the new (circular) formation again
    assert res[FieldKind.DNGVF].mean_ec[-1].max() < 1e-2
    assert res[FieldKind.GVF].mean_ec[-1].max() > 0.1
