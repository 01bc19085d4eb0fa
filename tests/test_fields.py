import warnings

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from reference_fields import one_robot
from scipy.integrate import solve_ivp

import guidance as g

SURFACES = {
    "cylinder": g.Cylinder(radius=2.0),
    "torus": g.Torus(10.0, 3.0),
    "plane": g.Plane(origin=(1, 2, 3), u=(1, 0.5, 0), w=(0, 1, 1)),
}


def _team(n, seed, m=2):
    rng = np.random.default_rng(seed)
    offsets = [rng.uniform(-1, 1, n) for _ in range(m)]
    return g.Graph.ring(n), g.Formation.from_offsets(*offsets), rng


def _field(name, surf, n, seed, **kw):
    graph, form, rng = _team(n, seed)
    opts = dict(k=(0.3, 0.2, 0.1), kc=(0.5, 0.2), v=(1.0, 0.5), vc=10.0)
    opts.update(kw)
    return g.make_field(name, surface=surf, graph=graph, formation=form, **opts), rng


def _state(surf, n, rng, spread=3.0):
    tau = rng.uniform(-2, 2, (n, 2))
    return np.concatenate([surf.f(tau) + rng.normal(scale=spread, size=(n, 3)), tau], axis=1)


@pytest.mark.parametrize("surf_name", sorted(SURFACES))
@pytest.mark.parametrize("name", g.FIELD_NAMES)
@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=25, deadline=None)
def test_batched_equals_one_robot_reference(surf_name, name, seed):
    surf = SURFACES[surf_name]
    n = 6
    field, rng = _field(name, surf, n, seed, singular_threshold=1e-9)
    xi = _state(surf, n, rng)
    t = field.terms(xi)
    # the reference has no gain adaptation; with ε = 1e-9 such states are measure-zero, and a
    # rejected draw is not counted as a pass (hypothesis fails the test if it rejects too many)
    assume(np.all(t.gain_factor == 1.0))
    out = field(xi)
    adj = field.graph.adjacency
    for i in range(n):
        ref = one_robot(name, surf, adj, field.formation.deltas, xi, i, field.k, field.kc,
                        field.v, field.vc)
        np.testing.assert_allclose(out[i], ref, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("surf_name", sorted(SURFACES))
@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=40, deadline=None)
def test_propagation_orthogonal_to_convergence_and_decoupled_in_tangent_space(surf_name, seed):
    surf = SURFACES[surf_name]
    field, rng = _field("dngvf", surf, 5, seed)
    xi = _state(surf, 5, rng)
    t = field.terms(xi)
    scale = np.linalg.norm(t.chi_t, axis=1) * np.linalg.norm(t.chi_n, axis=1) + 1e-300
    np.testing.assert_array_less(np.abs(np.einsum("nk,nk->n", t.chi_t, t.chi_n)) / scale, 1e-12)
    jac = surf.jacobian(xi[:, 3:])
    for j in range(3):  # χc^d · ∇φ_j = 0 for every j (18a)
        grad = np.zeros((5, 5))
        grad[:, j] = 1.0
        grad[:, 3:] = -jac[:, j, :]
        dots = np.einsum("nk,nk->n", t.chi_c, grad)
        np.testing.assert_array_less(np.abs(dots), 1e-10 * (1 + np.abs(t.chi_c).max()))
    np.testing.assert_allclose(t.r_nc, 1.0, atol=1e-10)


@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=40, deadline=None)
def test_virtual_rates_of_eq27_and_theorem2(seed):
    surf = SURFACES["torus"]
    for name in ("dngvf", "dgvf"):
        field, rng = _field(name, surf, 5, seed)
        xi = _state(surf, 5, rng)
        t = field.terms(xi)
        rate = t.scale[:, None] * t.r[:, None] * (field.w + t.c)  # (27)
        np.testing.assert_allclose(t.xi_dot[:, 3:], rate, rtol=1e-10, atol=1e-12)
    raw, rng = _field("dgvf", surf, 5, seed, normalize=False)
    xi = _state(surf, 5, rng)
    t = raw.terms(xi)
    lap = raw.graph.laplacian()
    # Theorem 2: ė_c = -k_c L e_c for the raw decoupled field
    np.testing.assert_allclose(lap @ t.xi_dot[:, 3:], -raw.kc * (lap @ t.e_c), atol=1e-9)


def test_path_example_of_section_3a_matches_printed_terms():
    path = g.CirclePath(radius=1.0, rate=2.0)
    graph = g.Graph.ring(2)
    form = g.Formation.zeros(2, m=1)
    f = g.make_field("dgvf", surface=path, graph=graph, formation=form, k=10.0, kc=10.0,
                     v=1.0, vc=1.0, normalize=False)
    xi = np.array([[1.3, -0.2, 0.4], [0.1, 0.9, -0.3]])
    t = f.terms(xi)
    for i in range(2):
        x, y, tau = xi[i]
        p1, p2 = x - np.cos(2 * tau), y - np.sin(2 * tau)
        np.testing.assert_allclose(t.chi_t[i], [-2 * np.sin(2 * tau), 2 * np.cos(2 * tau), 1])
        chi_n = -10 * p1 * np.array([1, 0, 2 * np.sin(2 * tau)]) - 10 * p2 * np.array(
            [0, 1, -2 * np.cos(2 * tau)])
        np.testing.assert_allclose(t.chi_n[i], chi_n)
        c = -10 * (tau - xi[1 - i, 2])
        s = np.array([-2 * np.sin(2 * tau), 2 * np.cos(2 * tau), 1])
        np.testing.assert_allclose(t.chi_c[i], (c - chi_n[2]) * s)  # (20); see docs on (21)


def _integrate(field, xi0, t_end, rtol=1e-11, atol=1e-12):
    shape = xi0.shape
    sol = solve_ivp(lambda t, y: field(y.reshape(shape)).ravel(), (0, t_end), xi0.ravel(),
                    method="DOP853", rtol=rtol, atol=atol)
    assert sol.success
    return sol.y[:, -1].reshape(shape)


def test_theorem3_surface_invariance_decoupled_vs_baseline():
    surf = SURFACES["torus"]
    n = 5
    graph, form, rng = _team(n, 3)
    tau = rng.uniform(-1, 1, (n, 2))  # coordination errors far from zero
    xi0 = np.concatenate([surf.f(tau), tau], axis=1)
    es = {}
    for name in g.FIELD_NAMES:
        field = g.make_field(name, surface=surf, graph=graph, formation=form, k=0.1,
                             kc=(0.5, 0.2), v=(0.0, 1.0), vc=10.0)
        end = _integrate(field, xi0, 20.0)
        es[name] = np.linalg.norm(end[:, :3] - surf.f(end[:, 3:]), axis=1).max()
    assert es["dgvf"] < 1e-6 and es["dngvf"] < 1e-6
    assert es["gvf"] > 1e-2 and es["ngvf"] > 1e-2


def test_theorem3_zero_coordination_error_stays_zero():
    surf = SURFACES["torus"]
    n = 5
    graph, form, rng = _team(n, 4)
    tau = 0.3 + form.offsets().T  # e_c = 0
    off = rng.normal(scale=2.0, size=(n, 3))
    xi_off = np.concatenate([surf.f(tau) + off, tau], axis=1)
    xi_on = np.concatenate([surf.f(tau), tau], axis=1)

    def ec(name, xi0, **kw):
        f = g.make_field(name, surface=surf, graph=graph, formation=form, k=0.1,
                         kc=(0.5, 0.2), v=(0.0, 1.0), vc=10.0, **kw)
        end = _integrate(f, xi0, 10.0)
        return np.abs(f.coordination_error(end[:, 3:])).max()

    # raw field of Theorem 3 from off the surface: decoupled keeps e_c = 0, baseline does not
    assert ec("dgvf", xi_off, normalize=False) < 1e-7
    assert ec("gvf", xi_off, normalize=False) > 1e-2
    # normalized on the surface: non-uniform speeds keep e_c = 0 (Lemma 2), uniform ones drift
    assert ec("dngvf", xi_on) < 1e-7
    assert ec("dgvf", xi_on) > 1e-2


def _alpha_bound(eps):
    """Largest |α - 1| of the adapted gain (docs/fields.md, item 4): with a = J w, b = K φ and
    ‖a - b‖ = δ < ε‖a‖, the chord {α b} of the disc ‖a - α b‖ <= ε‖a‖ through b is split by b
    into two parts whose product is (ε‖a‖)² - δ² (intersecting chords); the shorter one is at most
    the square root of that, and it is |α - 1| ‖b‖ with ‖b‖ >= ‖a‖ - δ. So
    |α - 1| <= sqrt(ε² - s²) / (1 - s), s = δ/‖a‖, whose largest value (at s = ε²) is
    ε / sqrt(1 - ε²). The other root can be 2ε/(1 - ε) away."""
    return eps / np.sqrt(1.0 - eps * eps)


def test_gain_adaptation_near_singular_set():
    surf = g.Cylinder(radius=5.0)
    graph, form = g.Graph.ring(2), g.Formation.zeros(2)
    field = g.make_field("gvf", surface=surf, graph=graph, formation=form, k=0.5, kc=0.1,
                         v=(1.0, 0.0), vc=10.0, singular_threshold=0.1)
    tau = np.array([[0.2, 0.0], [0.2, 0.0]])
    jw = surf.jacobian(tau)[:, :, 1]
    x = surf.f(tau) + jw / 0.5  # exactly where χt^ph + χn^ph = 0
    x[1] += [0.0, 0.02, 0.0]  # and just beside it
    t = field.terms(np.concatenate([x, tau], axis=1))
    assert np.all(np.isfinite(t.xi_dot))
    np.testing.assert_allclose(t.denominator, 0.1 * np.linalg.norm(jw, axis=1), rtol=1e-9)
    # exactly on the set (K φ = J w) the roots are 1 ± ε, equally near 1: the lower one is taken
    assert t.gain_factor[0] == pytest.approx(0.9, abs=1e-12)
    assert 0 < abs(t.gain_factor[1] - 1) <= _alpha_bound(0.1) + 1e-12


@pytest.mark.parametrize("eps", [0.1, 0.3])
def test_gain_factor_stays_within_its_derived_bound(eps):
    # plane with J = [e_x, e_y] (J w = e_y for v = (1, 0)) and k = 0.5: K φ = b is placed
    # uniformly in the ball ‖b - J w‖ < ε, i.e. every robot is inside the adaptation set. The
    # 1e-12 covers the round-off of the quadratic's roots (O(1) numbers, a few operations)
    n = 500
    surf = g.Plane(u=(1.0, 0.0, 0.0), w=(0.0, 1.0, 0.0))
    field = g.make_field("gvf", surface=surf, graph=g.Graph.ring(n), formation=g.Formation.zeros(n),
                         k=0.5, kc=0.1, v=(1.0, 0.0), vc=10.0, singular_threshold=eps)
    rng = np.random.default_rng(0)
    d = rng.normal(size=(n, 3))
    d *= eps * rng.uniform(0, 1, (n, 1)) ** (1 / 3) / np.linalg.norm(d, axis=1, keepdims=True)
    d[0] = 0.0  # exactly on the set: roots 1 ± ε
    tau = np.zeros((n, 2))
    b = np.array([0.0, 1.0, 0.0]) + d
    t = field.terms(np.concatenate([surf.f(tau) + b / 0.5, tau], axis=1))
    assert np.all(t.gain_factor != 1.0)
    np.testing.assert_allclose(t.denominator, eps, rtol=1e-9)  # ‖J w - α K φ‖ = ε ‖J w‖
    dev = np.abs(t.gain_factor - 1.0)
    assert dev.max() <= _alpha_bound(eps) + 1e-12
    # the bound is nearly reached: on the set itself |α - 1| = ε. Picking the far root instead
    # would exceed it (for b = (1 + ε/2) J w the far root is 1 - 3ε/(2 + ε), the near one
    # 1 + ε/(2 + ε)), as would an α that leaves the denominator anywhere but at ε ‖J w‖
    assert dev[0] == pytest.approx(eps, abs=1e-12)


def test_make_field_errors():
    surf = g.Cylinder()
    graph, form = g.Graph.ring(3), g.Formation.zeros(3)
    base = dict(surface=surf, graph=graph, formation=form)
    with pytest.raises(g.UnknownFieldError, match="'gfv'"):
        g.make_field("gfv", **base)
    with pytest.raises(g.ParameterError, match="k must be > 0"):
        g.make_field("gvf", k=(0.1, 0.0, 0.1), **base)
    with pytest.raises(g.ParameterError, match="kc"):
        g.make_field("gvf", kc=-1.0, **base)
    with pytest.raises(g.ParameterError, match="vc"):
        g.make_field("gvf", vc=0.0, **base)
    with pytest.raises(g.ShapeError, match="k must have shape"):
        g.make_field("gvf", k=(0.1, 0.1), **base)
    with pytest.raises(g.ParameterError, match="v must not be all zero"):
        g.make_field("gvf", v=(0.0, 0.0), **base)
    with pytest.raises(g.FormationError, match="4 robots"):
        g.make_field("gvf", surface=surf, graph=graph, formation=g.Formation.zeros(4))
    with pytest.raises(g.FormationError, match="virtual coordinates"):
        g.make_field("gvf", surface=surf, graph=graph, formation=g.Formation.zeros(3, m=1))
    with pytest.raises(g.GuidanceTypeError, match="jacobian"):
        g.make_field("gvf", surface=object(), graph=graph, formation=form)
    with pytest.raises(g.ParameterError, match="normalize=False"):
        g.make_field("dngvf", normalize=False, **base)
    lonely = g.Graph(np.zeros((3, 3)))
    with pytest.raises(g.GraphError, match="spanning tree"):
        g.make_field("gvf", surface=surf, graph=lonely, formation=form)
    with pytest.warns(g.SpanningTreeWarning):
        g.make_field("gvf", surface=surf, graph=lonely, formation=form,
                     allow_no_spanning_tree=True)


def test_state_errors():
    field = g.make_field("dngvf", surface=g.Cylinder(), graph=g.Graph.ring(3),
                         formation=g.Formation.zeros(3))
    with pytest.raises(g.ShapeError, match=r"xi must have shape \(3, 5\), got \(3, 4\)"):
        field(np.zeros((3, 4)))
    bad = np.zeros((3, 5))
    bad[1, 2] = np.nan
    with pytest.raises(g.NonFiniteError, match=r"xi holds non-finite values at index \(1, 2\)"):
        field(bad)


class _Cone:
    """User surface (no base class) whose propagation direction vanishes at τ1 = 0."""

    def f(self, tau):
        return np.stack([tau[:, 0] * np.cos(tau[:, 1]), tau[:, 0] * np.sin(tau[:, 1]),
                         tau[:, 0]], axis=1)

    def jacobian(self, tau):
        c, s = np.cos(tau[:, 1]), np.sin(tau[:, 1])
        j = np.zeros((tau.shape[0], 3, 2))
        j[:, 0, 0], j[:, 1, 0], j[:, 2, 0] = c, s, 1.0
        j[:, 0, 1], j[:, 1, 1] = -tau[:, 0] * s, tau[:, 0] * c
        return j


def test_user_surface_protocol_and_assumption1():
    cone = _Cone()
    assert isinstance(cone, g.Surface)
    g.check_surface(cone)
    field = g.make_field("dngvf", surface=cone, graph=g.Graph.ring(2),
                         formation=g.Formation.zeros(2), v=(1.0, 0.0))
    xi = np.array([[1.0, 0.0, 1.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(g.AssumptionViolation, match=r"robot\(s\) \[1\]"):
            field(xi)


@pytest.mark.parametrize("name", g.FIELD_NAMES)
def test_robot_uses_only_its_state_and_the_tau_it_receives(name):
    # directed ring: robot i receives from i - 1 only
    n = 5
    surf = SURFACES["torus"]
    graph = g.Graph.ring(n, directed=True)
    form = g.Formation.from_offsets(np.linspace(0, 1, n), np.linspace(0, 2, n))
    field = g.make_field(name, surface=surf, graph=graph, formation=form, k=0.2,
                         kc=(0.5, 0.2), v=(1.0, 0.5), vc=10.0)
    xi = _state(surf, n, np.random.default_rng(7))
    base = field(xi)
    j = 2
    moved = xi.copy()
    moved[j, :3] += [0.3, -0.2, 0.1]  # robot j's position: only its own row may change
    changed = np.flatnonzero(np.any(field(moved) != base, axis=1))
    assert changed.tolist() == [j]
    moved = xi.copy()
    moved[j, 3:] += [0.05, -0.04]  # robot j's τ: its own row and its receiver's (j + 1)
    changed = np.flatnonzero(np.any(field(moved) != base, axis=1))
    assert changed.tolist() == [j, j + 1]


def test_state_too_far_for_finite_arithmetic_is_refused():
    field = g.make_field("gvf", surface=g.Cylinder(), graph=g.Graph.ring(3),
                         formation=g.Formation.zeros(3))
    xi = np.zeros((3, 5))
    xi[1, 0] = 1e200  # ‖K φ‖² overflows; the field would silently return 0 for this robot
    with pytest.raises(g.NonFiniteError, match=r"xi of robot\(s\) \[1\].*1e\+200"):
        field(xi)
    xi[1, 0] = 1e150  # large but representable: a finite field pointing back to the surface
    out = field(xi)
    assert np.all(np.isfinite(out)) and out[1, 0] == pytest.approx(-10.0)


@pytest.mark.parametrize("bad", [None, "0.1", (0.1, None, 0.1), (0.1, 0.2j, 0.1), (True, True, True)])
def test_gains_of_the_wrong_type_are_refused_by_name(bad):
    with pytest.raises(g.GuidanceTypeError, match=r"^k must be a real numeric array"):
        g.make_field("gvf", surface=g.Cylinder(), graph=g.Graph.ring(2),
                     formation=g.Formation.zeros(2), k=bad)
