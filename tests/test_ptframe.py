import numpy as np
import pytest
from helpers import appendix_a_point, polygon_length
from scipy.integrate import solve_ivp

from guidance.curves import AppendixACurve, C2Profile, Circle, HermiteCurve, Line
from guidance.errors import GuidanceTypeError, NonFiniteError, ParameterError, ShapeError
from guidance.ptframe import PTFrameSurface, appendix_a_surface, appendix_b_surface
from guidance.surfaces import check_surface


class Helix:
    """``[R cos t, R sin t, c t]``: curvature R/L², torsion c/L², L = sqrt(R² + c²)."""

    closed = False

    def __init__(self, radius=2.0, pitch=0.5, domain=(0.0, 4 * np.pi)):
        self.r, self.c, self.domain = radius, pitch, domain

    def __call__(self, t):
        return self.derivatives(t, 0)[0]

    def derivatives(self, t, order=3):
        t = np.asarray(t, dtype=float)
        out = np.zeros((order + 1, t.size, 3))
        cs, sn = np.cos(t), np.sin(t)
        seq = [(cs, sn), (-sn, cs), (-cs, -sn), (sn, -cs)]
        for k in range(order + 1):
            out[k, :, 0], out[k, :, 1] = self.r * seq[k][0], self.r * seq[k][1]
        out[0, :, 2] = self.c * t
        if order >= 1:
            out[1, :, 2] = self.c
        return out


class Trefoil:
    """Closed non-planar curve ``[sin t + 2 sin 2t, cos t - 2 cos 2t, -sin 3t]``."""

    closed = True
    domain = (0.0, 2 * np.pi)

    def __call__(self, t):
        return self.derivatives(t, 0)[0]

    def derivatives(self, t, order=3):
        t = np.asarray(t, dtype=float)
        out = np.zeros((order + 1, t.size, 3))
        for k in range(order + 1):
            ph = k * np.pi / 2
            out[k, :, 0] = np.sin(t + ph) + 2 * 2**k * np.sin(2 * t + ph)
            out[k, :, 1] = np.cos(t + ph) - 2 * 2**k * np.cos(2 * t + ph)
            out[k, :, 2] = -(3**k) * np.sin(3 * t + ph)
        return out


class Inflection:
    """Planar ``[t, t³, 0]`` with zero curvature at t = 0 (the Frenet normal flips there)."""

    closed = False
    domain = (-1.0, 1.0)

    def __call__(self, t):
        return self.derivatives(t, 0)[0]

    def derivatives(self, t, order=3):
        t = np.asarray(t, dtype=float)
        out = np.zeros((order + 1, t.size, 3))
        rows = [(t, t**3), (np.ones_like(t), 3 * t**2), (0 * t, 6 * t), (0 * t, 6 + 0 * t)]
        for k in range(order + 1):
            out[k, :, 0], out[k, :, 1] = rows[k]
        return out


@pytest.fixture(scope="module")
def surf_a():
    return appendix_a_surface()


@pytest.fixture(scope="module")
def surf_b():
    return appendix_b_surface()


@pytest.fixture(scope="module")
def trefoil_hermite():
    pts = Trefoil()(np.linspace(0, 2 * np.pi, 30, endpoint=False))
    return PTFrameSurface(HermiteCurve.fit(pts, closed=True), Circle(0.5))


def _inside_segments(curve: HermiteCurve, rng, per=2, margin=0.05):
    kn = curve.knots
    lo, gap = kn[:-1], np.diff(kn)
    f = rng.uniform(margin, 1 - margin, (per, lo.size))
    return (lo + f * gap).ravel()


def _frenet_normal(curve, t):
    d = curve.derivatives(np.array([t]), 2)
    f1, f2 = d[1, 0], d[2, 0]
    n = f2 - (f2 @ f1) / (f1 @ f1) * f1
    return n / np.linalg.norm(n)


def _all_surfaces(surf_a, surf_b, trefoil_hermite):
    return {
        "A": surf_a,
        "B": surf_b,
        "trefoil-hermite": trefoil_hermite,
        "helix": PTFrameSurface(Helix(), Circle(1.0)),
        "trefoil": PTFrameSurface(Trefoil(), Circle(0.3)),
        "inflection": PTFrameSurface(Inflection(), Circle(0.2)),
        "line": PTFrameSurface(Line((1, 2, 3), (1, -2, 0.5), domain=(0, 5)), Circle(1.0)),
    }


# -- the frame ------------------------------------------------------------------------------------
def test_frame_is_orthonormal_right_handed_and_tangent(surf_a, surf_b, trefoil_hermite):
    for name, s in _all_surfaces(surf_a, surf_b, trefoil_hermite).items():
        a, b = s.domain_r
        tr = np.linspace(a, b, 257)
        m = s.frame(tr)
        assert m.shape == (257, 3, 3)
        err = np.abs(np.einsum("nji,njk->nik", m, m) - np.eye(3)).max()
        assert err < 1e-12, name
        np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-12, err_msg=name)
        d1 = s.reference.derivatives(tr, 1)[1]
        t = d1 / np.linalg.norm(d1, axis=1, keepdims=True)
        np.testing.assert_allclose(m[:, :, 0], t, atol=1e-12, err_msg=name)


def test_frame_is_rotation_minimizing(surf_b, trefoil_hermite):
    """``N1'·N2`` (finite differences of N1) vanishes, up to the holonomy twist on closed curves."""
    cases = {
        "B": surf_b,
        "helix": PTFrameSurface(Helix(), Circle(1.0)),
        "inflection": PTFrameSurface(Inflection(), Circle(0.2)),
        "trefoil": PTFrameSurface(Trefoil(), Circle(0.3)),
        "trefoil-hermite": trefoil_hermite,
    }
    rng = np.random.default_rng(0)
    for name, s in cases.items():
        ref = s.reference
        if isinstance(ref, HermiteCurve):
            tr = _inside_segments(ref, rng)
        else:
            tr = rng.uniform(*s.domain_r, 64)
        h = 1e-6 * max(1.0, np.abs(tr).max())
        m, dm = s.frame(tr, derivative=True)
        fd = (s.frame(tr + h) - s.frame(tr - h)) / (2 * h)
        scale = np.abs(dm).max() + 1e-300
        np.testing.assert_allclose(fd, dm, atol=1e-6 * scale + 1e-12, err_msg=name)
        twist = np.einsum("ni,ni->n", fd[:, :, 1], m[:, :, 2])
        np.testing.assert_allclose(twist, s.twist_rate, atol=1e-6 * scale + 1e-12, err_msg=name)
        if not s.closed_r:
            assert s.twist_rate == 0.0


def test_frame_matches_independent_parallel_transport_ode(surf_b):
    """Integrate N' = -(T'·N)T segment by segment with a tight ODE solver; compare N1, N2."""
    s = surf_b
    ref = s.reference

    def rhs(t, y):
        d = ref.derivatives(np.array([t]), 2)
        f1, f2 = d[1, 0], d[2, 0]
        sig = np.linalg.norm(f1)
        tan = f1 / sig
        tp = (f2 - (f2 @ tan) * tan) / sig
        return np.concatenate([-(tp @ y[:3]) * tan, -(tp @ y[3:]) * tan])

    m0 = s.frame(np.array([s.domain_r[0]]))[0]
    y = np.concatenate([m0[:, 1], m0[:, 2]])
    worst = 0.0
    for lo, hi in zip(ref.knots[:-1], ref.knots[1:], strict=True):
        ts = np.linspace(lo, hi, 6)
        sol = solve_ivp(rhs, (lo, hi), y, method="DOP853", rtol=1e-13, atol=1e-14, t_eval=ts)
        m = s.frame(ts[:-1] if hi < ref.knots[-1] else ts)
        k = m.shape[0]
        worst = max(worst, np.abs(m[:, :, 1] - sol.y[:3, :k].T).max(),
                    np.abs(m[:, :, 2] - sol.y[3:, :k].T).max())
        y = sol.y[:, -1]
    assert worst < 1e-10
    assert s.theta_error < 1e-10


def test_helix_matches_known_rmf():
    hx = Helix(radius=2.0, pitch=0.5)
    s = PTFrameSurface(hx, Circle(1.0))
    tr = np.linspace(0, 4 * np.pi, 101)
    m = s.frame(tr)
    length = np.hypot(hx.r, hx.c)
    torsion = hx.c / length**2
    tan = np.stack([-hx.r * np.sin(tr), hx.r * np.cos(tr), np.full_like(tr, hx.c)], 1) / length
    normal = np.stack([-np.cos(tr), -np.sin(tr), 0 * tr], 1)
    binormal = np.cross(tan, normal)
    theta = -torsion * length * tr  # θ(s) = -∫ torsion ds, linear
    n1 = np.cos(theta)[:, None] * normal + np.sin(theta)[:, None] * binormal
    n2 = np.cross(tan, n1)
    np.testing.assert_allclose(m[:, :, 0], tan, atol=1e-12)
    np.testing.assert_allclose(m[:, :, 1], n1, atol=1e-10)
    np.testing.assert_allclose(m[:, :, 2], n2, atol=1e-10)


def test_theta0_zero_is_frenet_at_a_curved_start(surf_b):
    for s in (surf_b, PTFrameSurface(Helix(), Circle(1.0)), PTFrameSurface(Trefoil(), Circle(1.0))):
        a = s.domain_r[0]
        m = s.frame(np.array([a]))[0]
        np.testing.assert_allclose(m[:, 1], _frenet_normal(s.reference, a), atol=1e-12)
    # theta0 turns N1 about T
    s0 = PTFrameSurface(Helix(), Circle(1.0))
    s1 = PTFrameSurface(Helix(), Circle(1.0), theta0=np.pi / 2)
    tr = np.linspace(0, 4 * np.pi, 9)
    np.testing.assert_allclose(s1.frame(tr)[:, :, 1], s0.frame(tr)[:, :, 2], atol=1e-10)


def test_frame_defined_on_a_line_and_through_an_inflection():
    line = PTFrameSurface(Line((0, 0, 0), (1, 2, 3), domain=(0, 10)), Circle(1.0))
    m = line.frame(np.linspace(-5, 15, 21))
    np.testing.assert_allclose(m, np.broadcast_to(m[0], m.shape), atol=1e-14)
    s = PTFrameSurface(Inflection(), Circle(0.2))
    tr = np.linspace(-1, 1, 201)  # includes t = 0 where the curvature vanishes
    m = s.frame(tr)
    assert np.all(np.isfinite(m))
    # planar curve: N2 is the plane normal everywhere, N1 continuous through the inflection
    np.testing.assert_allclose(np.abs(m[:, 2, 2]), 1.0, atol=1e-12)
    np.testing.assert_allclose(m[:, :, 2], np.broadcast_to(m[0, :, 2], (201, 3)), atol=1e-12)
    assert np.abs(np.diff(m[:, :, 1], axis=0)).max() < 0.05
    # the Frenet normal flips across t = 0, the PT normal does not
    fl, fr = _frenet_normal(s.reference, -0.1), _frenet_normal(s.reference, 0.1)
    n_l, n_r = s.frame(np.array([-0.1, 0.1]))[:, :, 1]
    assert fl @ fr < 0 < n_l @ n_r


# -- the surface ------------------------------------------------------------------------------------
def test_check_surface_appendix_a(surf_a):
    rng = np.random.default_rng(1)
    ref = surf_a.reference
    tr = _inside_segments(ref, rng, per=1, margin=0.02)
    tf = rng.uniform(-500, 2500, tr.size)  # formation knots at 0, 800, 1000, 1800 (mod 2000)
    tf = np.where(np.abs(((tf + 100) % 200) - 100) < 1.0, tf + 3.0, tf)
    res = check_surface(surf_a, np.column_stack([tr, tf]))
    assert res.n_points == tr.size
    # also beyond one period
    check_surface(surf_a, np.column_stack([tr[:20] + ref.period, tf[:20]]))
    check_surface(surf_a, np.column_stack([tr[:20] - 2 * ref.period, tf[:20]]))


def test_check_surface_appendix_b_including_extension(surf_b):
    rng = np.random.default_rng(2)
    ref = surf_b.reference
    a, b = surf_b.domain_r
    tr = np.concatenate([_inside_segments(ref, rng, per=4), [a - 500.0, a - 20.0, b + 20.0, b + 900.0]])
    tf = rng.uniform(-7, 14, tr.size)
    check_surface(surf_b, np.column_stack([tr, tf]))


def test_check_surface_analytic_with_profiles():
    per = 2 * np.pi
    scale = C2Profile(np.linspace(0, per, 6), [1.0, 1.4, 0.8, 1.2, 0.9, 1.0], periodic=True)
    rotation = C2Profile(np.linspace(0, per, 5), [0.0, 0.6, -0.4, 0.3, 0.0], periodic=True)
    s = PTFrameSurface(Trefoil(), Circle(0.3, rate=2.0), scale=scale, rotation=rotation)
    rng = np.random.default_rng(3)
    tau = np.column_stack([rng.uniform(-per, 2 * per, 64), rng.uniform(-4, 4, 64)])
    check_surface(s, tau)
    s2 = PTFrameSurface(
        AppendixACurve(), HermiteCurve.fit([[0, 40, 10], [0, -40, 10], [0, -40, -10], [0, 40, -10]],
                                           closed=True),
        scale=scale, rotation=rotation,
    )
    tau2 = np.column_stack([rng.uniform(0, per, 64), rng.uniform(1, 799, 64)])
    check_surface(s2, tau2)
    # open helix with non-periodic profiles, inside and beyond the domain
    hs = PTFrameSurface(Helix(), Circle(1.0), scale=C2Profile([0, 4, 8, 12.6], [1.0, 1.5, 0.8, 1.2]),
                        rotation=C2Profile([0, 6, 12.6], [0.0, 1.0, -0.5]))
    tau3 = np.column_stack([rng.uniform(-2, 15, 64), rng.uniform(0, 7, 64)])
    tau3 = tau3[np.abs(tau3[:, 0] - 0.0) > 1e-3]
    tau3 = tau3[np.abs(tau3[:, 0] - 4 * np.pi) > 1e-3]
    check_surface(hs, tau3)


def test_surface_formula_eq35():
    hx = Helix()
    form = Circle(1.5, rate=1.0)
    k = C2Profile([0, 6, 12.6], [1.0, 2.0, 1.5])
    beta = C2Profile([0, 6, 12.6], [0.0, 0.8, -0.2])
    s = PTFrameSurface(hx, form, scale=k, rotation=beta)
    rng = np.random.default_rng(4)
    tau = np.column_stack([rng.uniform(0, 12.5, 20), rng.uniform(0, 7, 20)])
    m = s.frame(tau[:, 0])
    bt = beta(tau[:, 0])
    rx = np.zeros((20, 3, 3))
    rx[:, 0, 0] = 1
    rx[:, 1, 1], rx[:, 1, 2] = np.cos(bt), -np.sin(bt)
    rx[:, 2, 1], rx[:, 2, 2] = np.sin(bt), np.cos(bt)
    expect = hx(tau[:, 0]) + k(tau[:, 0])[:, None] * np.einsum(
        "nij,njk,nk->ni", m, rx, form(tau[:, 1])
    )
    np.testing.assert_allclose(s.f(tau), expect, atol=1e-12)
    v, j = s.f_and_jacobian(tau)
    np.testing.assert_array_equal(v, s.f(tau))
    np.testing.assert_array_equal(j, s.jacobian(tau))


def test_appendix_surfaces_ranges(surf_a, surf_b):
    assert surf_a.closed_r and surf_a.closed_f
    # eq. (42): Γ_i = 10 d_{i+1,i}, so a fitted curve's parameter range is 10 × its polygon's
    # length: the closed 100-gon of Appendix A's printed formula (≈ 28496.37), the open 9-point
    # polygon of Appendix B's printed table (≈ 23617.98), the 80 + 20 + 80 + 20 m rectangle (2000);
    # summed in math.fsum from the paper's numbers (no fit): rel=1e-12 covers the round-off
    ring = [appendix_a_point(2 * np.pi * i / 100) for i in range(100)]
    assert surf_a.period_r == pytest.approx(10.0 * polygon_length(ring, closed=True), rel=1e-12)
    assert surf_a.domain_f == (0.0, 2000.0)
    assert surf_a.holonomy == 0.0  # planar reference
    assert not surf_b.closed_r and surf_b.closed_f
    table_b = [(280, 80, 100), (440, -40, 100), (800, 80, 100), (910, 180, 140), (1000, 560, 140),
               (880, 880, 100), (440, 880, 100), (320, 720, 100), (240, 480, 80)]
    assert surf_b.domain_r[0] == 0.0
    assert surf_b.domain_r[1] == pytest.approx(10.0 * polygon_length(table_b, closed=False), rel=1e-12)
    # formation "obtained by fitting a circle": Γ = 10 × the chords of the 100-gon of radius 30
    assert surf_b.domain_f == pytest.approx((0.0, 10 * 100 * 60 * np.sin(np.pi / 100)))
    # Appendix A: N2 = ±z, the rectangle's 80 m side lies horizontally along N1
    tr = np.linspace(0, surf_a.period_r, 50)
    m = surf_a.frame(tr)
    np.testing.assert_allclose(np.abs(m[:, 2, 2]), 1.0, atol=1e-12)
    pts = surf_a.f(np.column_stack([tr, np.zeros(50)]))
    np.testing.assert_allclose(pts[:, 2], 10.0 + 10.0 * m[:, 2, 2], atol=1e-9)
    # Appendix B: the formation circle lies in the (T, N1) plane
    tb = np.linspace(0, surf_b.domain_r[1], 20)
    mb = surf_b.frame(tb)
    knot = surf_b.formation.knots[3]  # on a knot the fit passes through the circle exactly
    off = surf_b.f(np.column_stack([tb, np.full(20, knot)])) - surf_b.reference(tb)
    np.testing.assert_allclose(np.einsum("ni,ni->n", off, mb[:, :, 2]), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(off, axis=1), 30.0, rtol=1e-12)


def test_closed_surfaces_close(surf_a, trefoil_hermite):
    rng = np.random.default_rng(5)
    cases = [surf_a, trefoil_hermite, PTFrameSurface(Trefoil(), Circle(0.3))]
    for s in cases:
        per = s.period_r
        tau = np.column_stack([rng.uniform(-per, 2 * per, 40), rng.uniform(0, 7, 40)])
        for shift in (per, -per, 3 * per):
            np.testing.assert_allclose(s.f(tau + np.array([shift, 0.0])), s.f(tau), atol=1e-9)
        # the seam: a first-order step from either side meets
        eps = 1e-6
        a, b = s.domain_r
        t = np.array([[a + eps, 1.0], [b - eps, 1.0]])
        f, j = s.f_and_jacobian(t)
        np.testing.assert_allclose(f[0] - eps * j[0, :, 0], f[1] + eps * j[1, :, 0], atol=1e-9)
        m_a, m_b = s.frame(np.array([a + 1e-9, b - 1e-9]))
        np.testing.assert_allclose(m_a, m_b, atol=1e-7)
    # non-planar closed curves have holonomy; the linear twist removes it
    assert abs(trefoil_hermite.holonomy) > 0.1
    assert trefoil_hermite.twist_rate == pytest.approx(
        -trefoil_hermite.holonomy / trefoil_hermite.period_r
    )


def test_open_extension_is_continuous(surf_b):
    a, b = surf_b.domain_r
    eps = 1e-7
    for end, sign in ((a, -1.0), (b, 1.0)):
        t = np.array([[end - sign * eps, 0.7], [end + sign * eps, 0.7]])
        f = surf_b.f(t)
        assert np.linalg.norm(f[1] - f[0]) < 1e-5
        far = np.array([[end + sign * 100.0, 0.7]])
        m_end, m_far = surf_b.frame(np.array([end, end + sign * 100.0]))
        np.testing.assert_allclose(m_end, m_far, atol=1e-14)
        d = surf_b.f(far)[0] - surf_b.f(t[1:])[0]
        np.testing.assert_allclose(np.cross(d, m_end[:, 0]), 0.0, atol=1e-6)


def test_jacobian_jumps_only_in_tau_r_at_knots(surf_a):
    kn = surf_a.reference.knots[1:-1]
    eps = 1e-7
    tf = np.full(kn.size, 123.0)
    lo = surf_a.f_and_jacobian(np.column_stack([kn - eps, tf]))
    hi = surf_a.f_and_jacobian(np.column_stack([kn + eps, tf]))
    np.testing.assert_allclose(lo[0], hi[0], atol=1e-6)
    np.testing.assert_allclose(lo[1][:, :, 1], hi[1][:, :, 1], atol=1e-8)
    jump = np.linalg.norm(lo[1][:, :, 0] - hi[1][:, :, 0], axis=1)
    assert 1e-4 < jump.max() < 0.05  # documented in docs/ptframe.md


# -- errors -----------------------------------------------------------------------------------------
def test_scale_below_k_min_names_scale():
    with pytest.raises(ParameterError, match=r"scale.*k_min = 0.1.*0.05"):
        PTFrameSurface(Helix(), Circle(1.0), scale=0.05)
    dip = C2Profile([0, 4, 8, 12.6], [1.0, 0.05, 1.0, 1.0])
    with pytest.raises(ParameterError, match=r"scale.*at τ_r = "):
        PTFrameSurface(Helix(), Circle(1.0), scale=dip)
    PTFrameSurface(Helix(), Circle(1.0), scale=dip, k_min=0.001)  # the spline dips to 0.0031
    with pytest.raises(ParameterError, match="k_min"):
        PTFrameSurface(Helix(), Circle(1.0), k_min=0.0)


def test_surface_bad_inputs(surf_a):
    with pytest.raises(ParameterError, match="scale must be constant or periodic"):
        PTFrameSurface(Trefoil(), Circle(1.0), scale=C2Profile([0, 1, 2 * np.pi], [1, 2, 1.0]))
    with pytest.raises(ParameterError, match="rotation must be constant or periodic"):
        PTFrameSurface(Trefoil(), Circle(1.0), rotation=C2Profile([0, 1, 2], [0, 1, 0.0], periodic=True))
    with pytest.raises(GuidanceTypeError, match="reference"):
        PTFrameSurface(object(), Circle(1.0))  # type: ignore[arg-type]
    with pytest.raises(GuidanceTypeError, match="scale"):
        PTFrameSurface(Helix(), Circle(1.0), scale="1")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="domain"):
        PTFrameSurface(Helix(domain=(0.0, np.inf)), Circle(1.0))
    with pytest.raises(ParameterError, match="theta0"):
        PTFrameSurface(Helix(), Circle(1.0), theta0=np.nan)

    class Cusp(Inflection):
        def derivatives(self, t, order=3):  # [t³, t², 0]: F' = 0 at t = 0
            t = np.asarray(t, dtype=float)
            out = np.zeros((order + 1, t.size, 3))
            rows = [(t**3, t**2), (3 * t**2, 2 * t), (6 * t, 2 + 0 * t), (6 + 0 * t, 0 * t)]
            for k in range(order + 1):
                out[k, :, 0], out[k, :, 1] = rows[k]
            return out

    with pytest.raises(ParameterError, match="zero speed"):
        PTFrameSurface(Cusp(), Circle(1.0), pieces=4)
    with pytest.raises(ShapeError):
        surf_a.f(np.zeros((3, 3)))
    with pytest.raises(NonFiniteError):
        surf_a.jacobian([[np.nan, 0.0]])
    with pytest.raises(ShapeError):
        surf_a.frame(np.zeros((2, 2)))
