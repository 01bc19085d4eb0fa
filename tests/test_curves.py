import math

import numpy as np
import pytest
from helpers import appendix_a_point, polygon_length
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.interpolate import CubicSpline

from guidance.curves import (
    AppendixACurve,
    C2Profile,
    Circle,
    Curve,
    HermiteCurve,
    Line,
    as_profile,
)
from guidance.errors import GuidanceTypeError, NonFiniteError, ParameterError, ShapeError

RECT = np.array([[0, 40, 10], [0, -40, 10], [0, -40, -10], [0, 40, -10]], dtype=float)


def _random_curve(seed: int, n: int = 6, closed: bool = False) -> HermiteCurve:
    rng = np.random.default_rng(seed)
    pts = rng.normal(scale=10.0, size=(n, 3))
    vel = rng.normal(size=(n, 3))
    params = np.cumsum(rng.uniform(0.5, 3.0, n)) - 1.0
    if closed:
        pts[-1], vel[-1] = pts[0], vel[0]
    return HermiteCurve(pts, vel, params, closed=closed)


def _fd_check(curve: Curve, tau: np.ndarray, h: float = 1e-6, rtol: float = 1e-6) -> None:
    d = curve.derivatives(tau, 3)
    for k in range(3):
        fd = (curve.derivatives(tau + h, 3)[k] - curve.derivatives(tau - h, 3)[k]) / (2 * h)
        scale = np.abs(d[k + 1]).max() + 1.0
        np.testing.assert_allclose(fd, d[k + 1], atol=rtol * scale, err_msg=f"order {k + 1}")


# -- HermiteCurve --------------------------------------------------------------------------------
@given(seed=st.integers(0, 2**32 - 1), closed=st.booleans())
@settings(max_examples=30, deadline=None)
def test_hermite_interpolates_points_and_velocities(seed, closed):
    c = _random_curve(seed, closed=closed)
    d = c.derivatives(c.knots, 1)
    np.testing.assert_allclose(d[0], c.points, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d[1], c.velocities, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c(c.knots), c.points, rtol=0, atol=1e-12)


def test_hermite_is_c1_at_knots_and_f2_jumps():
    c = _random_curve(3)
    inner = c.knots[1:-1]
    # left limits from the previous segment's polynomial at s = Γ
    gaps = np.diff(c.knots)[:-1, None]
    left = np.einsum("nk,nkj->nj", gaps ** np.arange(4), c.coefficients[:-1])
    np.testing.assert_allclose(left, c(inner), atol=1e-9)
    # left limit of F' from the previous segment equals the knot velocity
    c1, c2, c3 = c.coefficients[:-1, 1], c.coefficients[:-1, 2], c.coefficients[:-1, 3]
    left_v = c1 + 2 * c2 * gaps + 3 * c3 * gaps**2
    np.testing.assert_allclose(left_v, c.velocities[1:-1], atol=1e-9)
    np.testing.assert_allclose(c.derivatives(inner, 1)[1], c.velocities[1:-1], atol=1e-12)
    left_a = 2 * c2 + 6 * c3 * gaps
    assert np.abs(left_a - c.derivatives(inner, 2)[2]).max() > 1e-3  # only C¹: F'' jumps


def test_hermite_matches_eq40_literally():
    c = _random_curve(5)
    i = 2
    g = c.knots[i + 1] - c.knots[i]
    h = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [-3 / g**2, -2 / g, 3 / g**2, -1 / g],
                  [2 / g**3, 1 / g**2, -2 / g**3, 1 / g**2]])
    a = h @ np.stack([c.points[i], c.velocities[i], c.points[i + 1], c.velocities[i + 1]])
    tau = c.knots[i] + np.array([0.1, 0.5, 0.9]) * g
    tvec = (tau - c.knots[i])[:, None] ** np.arange(4)
    np.testing.assert_allclose(c(tau), tvec @ a, rtol=1e-12)


@pytest.mark.parametrize("closed", [False, True])
def test_hermite_derivatives_match_finite_differences(closed):
    c = _random_curve(11, n=7, closed=closed)
    kn = c.knots
    mids = 0.5 * (kn[:-1] + kn[1:])
    tau = np.concatenate([mids, mids + 0.2 * np.diff(kn)])
    if not closed:
        tau = np.concatenate([tau, [kn[0] - 2.0, kn[-1] + 3.0]])  # extrapolation is a cubic too
    _fd_check(c, tau)


def test_hermite_open_extrapolates_with_end_cubics():
    c = _random_curve(2)
    tau = np.array([c.knots[0] - 1.5, c.knots[-1] + 2.0])
    s = np.array([-1.5, c.knots[-1] + 2.0 - c.knots[-2]])
    ends = c.coefficients[[0, -1]]
    expect = np.einsum("nk,nkj->nj", s[:, None] ** np.arange(4), ends)
    np.testing.assert_allclose(c(tau), expect, rtol=1e-12)


def test_hermite_closed_is_periodic():
    c = _random_curve(4, n=6, closed=True)
    tau = np.linspace(c.domain[0] - 5, c.domain[1] + 5, 41)
    for shift in (c.period, -2 * c.period):
        np.testing.assert_allclose(
            c.derivatives(tau + shift, 3), c.derivatives(tau, 3), rtol=1e-9, atol=1e-9
        )
    # C¹ across the seam
    eps = 1e-7
    a, b = c.domain
    lo, hi = c.derivatives(np.array([b - eps]), 1), c.derivatives(np.array([a + eps]), 1)
    np.testing.assert_allclose(lo, hi, atol=1e-5)


def test_fit_matches_eq42_on_hand_example():
    pts = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 4.0, 0.0], [3.0, 4.0, 2.0]])
    c = HermiteCurve.fit(pts, speed_factor=0.1, gap_factor=10.0)
    # interior point 1: d_{1,0} = 3, d_{2,1} = 4
    v1 = 3.0 * (pts[2] - pts[1]) + 4.0 * (pts[1] - pts[0])
    v2 = 4.0 * (pts[3] - pts[2]) + 2.0 * (pts[2] - pts[1])
    expect = 0.1 * np.array(
        [[1, 0, 0], v1 / np.linalg.norm(v1), v2 / np.linalg.norm(v2), [0, 0, 1]], dtype=float
    )
    np.testing.assert_allclose(c.velocities, expect, rtol=1e-14)
    np.testing.assert_allclose(c.knots, [0.0, 30.0, 70.0, 90.0])
    np.testing.assert_array_equal(c.points, pts)
    assert not c.closed


def test_fit_closed_rectangle_with_or_without_repeated_point():
    a = HermiteCurve.fit(RECT, closed=True)
    b = HermiteCurve.fit(np.vstack([RECT, RECT[:1]]), closed=True)
    np.testing.assert_array_equal(a.knots, b.knots)
    np.testing.assert_array_equal(a.velocities, b.velocities)
    np.testing.assert_allclose(a.knots, [0, 800, 1000, 1800, 2000])
    s = 0.1 / math.sqrt(2.0)
    # corner (0, 40, 10): previous chord +z, next chord -y -> bisector
    np.testing.assert_allclose(a.velocities[0], [0, -s, s], rtol=1e-14)
    np.testing.assert_allclose(a.velocities[1], [0, -s, -s], rtol=1e-14)
    assert a.closed and a.period == 2000.0


def test_fit_appendix_a_reference_speed():
    n = 100
    c = HermiteCurve.fit(AppendixACurve()(2 * np.pi * np.arange(n) / n), closed=True)
    assert c.points.shape == (n + 1, 3)
    np.testing.assert_allclose(np.linalg.norm(c.velocities, axis=1), 0.1, rtol=1e-14)
    # eq. (42): Γ_i = 10 d_{i+1,i}, so the period is 10 × the length of the closed 100-gon through
    # the samples of the printed formula (math only, no numpy, no fit): ≈ 28496.37. 100 chords
    # summed by fsum: round-off ~1e-15 relative, hence rel=1e-12
    polygon = polygon_length([appendix_a_point(2 * math.pi * i / n) for i in range(n)], closed=True)
    assert c.period == pytest.approx(10.0 * polygon, rel=1e-12)


def test_appendix_a_polygon_is_the_arc_length_less_the_chord_deficit():
    # independent of the polygon sum: a chord of an arc of length s and curvature κ is
    # s (1 - κ² s²/24 + O(s⁴)); with s ≈ |f'| Δω the 100-gon is shorter than the curve by
    # (Δω²/24) ∫ |f' × f''|² / |f'|³ dω. Both integrals by quad of the printed curve's complex form
    # x + iy = 200 e^{2iω} + 50 e^{5iω} + 50 e^{-iω}. Measured: the deficit is 1.32e-3 of the
    # length and the O(Δω⁴) remainder 2.1e-6 (≈ the deficit squared), so rel=1e-5; 99 or 101
    # samples would move the polygon by 2.7e-5
    amp, freq = np.array([200.0, 50.0, 50.0]), np.array([2.0, 5.0, -1.0])

    def deriv(w, k):
        return complex(np.sum(amp * (1j * freq) ** k * np.exp(1j * freq * w)))

    def speed(w):
        return abs(deriv(w, 1))

    def bend(w):
        d1, d2 = deriv(w, 1), deriv(w, 2)
        return (d1.real * d2.imag - d1.imag * d2.real) ** 2 / abs(d1) ** 3

    arc = quad(speed, 0.0, 2 * math.pi, limit=200, epsabs=0.0, epsrel=1e-12)[0]
    deficit = quad(bend, 0.0, 2 * math.pi, limit=200, epsabs=0.0, epsrel=1e-10)[0]
    n = 100
    predicted = 10.0 * (arc - (2 * math.pi / n) ** 2 / 24.0 * deficit)
    c = HermiteCurve.fit(AppendixACurve()(2 * np.pi * np.arange(n) / n), closed=True)
    assert c.period == pytest.approx(predicted, rel=1e-5)
    assert c.period < 10.0 * arc * (1 - 1e-3)  # the chord sum, not the arc length


@pytest.mark.parametrize(
    ("kwargs", "err"),
    [
        ({"points": np.zeros((1, 3)), "velocities": np.zeros((1, 3)), "params": [0.0]}, ShapeError),
        ({"points": np.zeros((3, 2)), "velocities": np.zeros((3, 3)), "params": [0, 1, 2]},
         ShapeError),
        ({"points": np.zeros((3, 3)), "velocities": np.zeros((2, 3)), "params": [0, 1, 2]},
         ShapeError),
        ({"points": np.zeros((3, 3)), "velocities": np.zeros((3, 3)), "params": [0, 1, 1]},
         ParameterError),
        ({"points": np.zeros((3, 3)), "velocities": np.zeros((3, 3)), "params": [0, 2, 1]},
         ParameterError),
        ({"points": [[0, 0, np.nan], [1, 0, 0]], "velocities": np.zeros((2, 3)), "params": [0, 1]},
         NonFiniteError),
        ({"points": "abc", "velocities": np.zeros((2, 3)), "params": [0, 1]}, GuidanceTypeError),
    ],
)
def test_hermite_bad_inputs(kwargs, err):
    with pytest.raises(err):
        HermiteCurve(**kwargs)


def test_hermite_closed_requirements():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    v = np.ones((3, 3))
    with pytest.raises(ShapeError, match="at least 3"):
        HermiteCurve(p[:2], v[:2], [0, 1], closed=True)
    with pytest.raises(ParameterError, match=r"points\[0\] == points\[-1\]"):
        HermiteCurve(p, v, [0, 1, 2], closed=True)
    p2 = np.vstack([p[:2], p[:1]])
    v2 = v.copy()
    v2[-1] = 2.0
    with pytest.raises(ParameterError, match=r"velocities\[0\] == velocities\[-1\]"):
        HermiteCurve(p2, v2, [0, 1, 2], closed=True)


def test_fit_bad_inputs():
    with pytest.raises(ParameterError, match="repeated consecutive"):
        HermiteCurve.fit([[0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 1, 0]])
    with pytest.raises(ParameterError, match="reverses"):
        HermiteCurve.fit([[0, 0, 0], [1, 0, 0], [0, 0, 0.0]])
    with pytest.raises(ShapeError, match="at least 3 distinct"):
        HermiteCurve.fit([[0, 0, 0], [1, 0, 0], [0, 0, 0]], closed=True)
    with pytest.raises(ShapeError):
        HermiteCurve.fit([[0, 0, 0]])
    with pytest.raises(ParameterError, match="speed_factor"):
        HermiteCurve.fit(RECT, speed_factor=0.0)
    with pytest.raises(ParameterError, match="gap_factor"):
        HermiteCurve.fit(RECT, gap_factor=-1.0)
    # closing a ring onto a repeated point: the last and first rows coincide
    with pytest.raises(ParameterError, match="repeated consecutive"):
        HermiteCurve.fit(np.vstack([RECT, RECT[0] + np.array([0, 0, 1e-14])]), closed=True)


def test_tau_validation():
    c = _random_curve(0)
    with pytest.raises(ShapeError):
        c(np.zeros((2, 2)))
    with pytest.raises(NonFiniteError):
        c.derivatives([0.0, np.inf])
    with pytest.raises(ParameterError, match="order"):
        c.derivatives([0.0], order=4)
    for curve in (Line(), Circle(2.0), AppendixACurve()):
        with pytest.raises(ShapeError):
            curve(np.zeros((1, 2)))
        with pytest.raises(NonFiniteError):
            curve.derivatives([np.nan])


# -- analytic curves ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "curve",
    [
        Line((1, 2, 3), (0.5, -1, 2)),
        Circle(3.0, (1, 0, -2), rate=0.7),
        Circle(2.0, rate=-1.3, frame=np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0.0]])),
        AppendixACurve(),
    ],
    ids=["line", "circle", "circle-tilted", "appendixA"],
)
def test_analytic_derivatives_match_finite_differences(curve):
    assert isinstance(curve, Curve)
    tau = np.linspace(-4.0, 9.0, 37)
    _fd_check(curve, tau, h=1e-5, rtol=1e-7)
    np.testing.assert_allclose(curve(tau), curve.derivatives(tau, 0)[0])
    if curve.closed:
        p = curve.domain[1] - curve.domain[0]
        np.testing.assert_allclose(curve.derivatives(tau + p), curve.derivatives(tau), atol=1e-9)


def test_appendix_a_formula():
    w = np.linspace(0, 2 * np.pi, 13)
    expect = np.stack(
        [100 * np.cos(2 * w) * (np.cos(3 * w) + 2), 100 * np.sin(2 * w) * (np.cos(3 * w) + 2),
         np.full_like(w, 10.0)], axis=1
    )
    np.testing.assert_allclose(AppendixACurve()(w), expect, atol=1e-12)


def test_circle_geometry_and_errors():
    c = Circle(30.0)
    w = np.linspace(0, 6, 7)
    np.testing.assert_allclose(c(w), np.stack([30 * np.cos(w), 30 * np.sin(w), 0 * w], 1), atol=1e-12)
    assert c.closed and c.domain == (0.0, 2 * np.pi)
    assert Circle(1.0, rate=2.0).domain[1] == pytest.approx(np.pi)
    with pytest.raises(ParameterError):
        Circle(0.0)
    with pytest.raises(ParameterError, match="rate"):
        Circle(1.0, rate=0.0)
    with pytest.raises(ParameterError, match="frame"):
        Circle(1.0, frame=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ParameterError, match="direction"):
        Line(direction=(0, 0, 0))
    with pytest.raises(ParameterError, match="domain"):
        Line(domain=(1.0, 1.0))


# -- C2Profile ------------------------------------------------------------------------------------
@pytest.mark.parametrize("periodic", [False, True])
def test_profile_matches_cubic_spline(periodic):
    x = np.array([0.0, 1.0, 2.5, 3.0, 4.0])
    y = np.array([1.0, 2.0, 0.5, 0.8, 1.0])
    p = C2Profile(x, y, periodic=periodic)
    ref = CubicSpline(x, y, bc_type="periodic" if periodic else "not-a-knot")
    t = np.linspace(-3, 7, 101)
    for nu in range(3):
        np.testing.assert_allclose(p(t, nu), ref(t, nu), atol=1e-12)


def test_profile_minimum_is_exact():
    x = np.array([0.0, 1.0, 2.0, 3.0])
    y = np.array([1.0, 0.2, 0.9, 1.0])
    p = C2Profile(x, y)
    val, where = p.minimum()
    dense = np.linspace(0, 3, 300001)
    assert val == pytest.approx(p(dense).min(), abs=1e-10)
    assert abs(p(np.array([where]), 1)[0]) < 1e-10
    # outside the knots the end cubics count (not-a-knot continues the last cubic)
    v2, w2 = p.minimum(-1.0, 4.0)
    dense2 = np.linspace(-1, 4, 500001)
    assert v2 == pytest.approx(p(dense2).min(), abs=1e-9)
    assert -1.0 <= w2 <= 4.0
    q = C2Profile([0, 1, 2, 3.0], [1.0, 0.3, 1.4, 1.0], periodic=True)
    vq, _ = q.minimum(10.0, 20.0)
    assert vq == pytest.approx(q(np.linspace(0, 3, 300001)).min(), abs=1e-10)


def test_constant_profile_and_as_profile():
    c = as_profile("scale", 2.5)
    assert c.is_constant and c.constant_value == 2.5
    t = np.array([0.0, 1.0, 1e6])
    np.testing.assert_array_equal(c(t), [2.5, 2.5, 2.5])
    np.testing.assert_array_equal(c(t, 1), 0.0)
    np.testing.assert_array_equal(c(t, 2), 0.0)
    assert c.minimum(0.0, 1.0) == (2.5, 0.0)
    p = C2Profile([0, 1.0], [1.0, 2.0])
    assert as_profile("scale", p) is p
    with pytest.raises(GuidanceTypeError, match="scale"):
        as_profile("scale", "big")
    with pytest.raises(GuidanceTypeError, match="rotation"):
        as_profile("rotation", True)
    with pytest.raises(ParameterError, match="scale"):
        as_profile("scale", math.nan)


def test_profile_bad_inputs():
    with pytest.raises(ShapeError):
        C2Profile([0.0], [1.0])
    with pytest.raises(ShapeError):
        C2Profile([0.0, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(ParameterError, match="strictly increasing"):
        C2Profile([0.0, 1.0, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(ParameterError, match="periodic"):
        C2Profile([0.0, 1.0, 2.0], [1.0, 2.0, 3.0], periodic=True)
    with pytest.raises(ParameterError, match="nu"):
        C2Profile([0.0, 1.0], [1.0, 2.0])(np.zeros(2), nu=3)
    with pytest.raises(NonFiniteError):
        C2Profile([0.0, np.nan], [1.0, 2.0])


def test_fitted_circle_passes_through_its_samples_and_closes():
    from guidance.curves import fitted_circle

    c = fitted_circle(30.0, 100)
    knots_pts = c(c.knots[:-1])
    np.testing.assert_allclose(np.linalg.norm(knots_pts, axis=1), 30.0, rtol=1e-12)
    np.testing.assert_allclose(knots_pts[:, 2], 0.0, atol=1e-12)
    per = c.domain[1] - c.domain[0]
    t = np.linspace(0, per, 37)
    np.testing.assert_allclose(c(t), c(t + per), atol=1e-9)
    # between samples the cubic stays within a small fraction of the radius
    assert np.abs(np.linalg.norm(c(np.linspace(0, per, 2001)), axis=1) - 30.0).max() < 0.01
    with pytest.raises(ParameterError, match="samples"):
        fitted_circle(30.0, 2)
    with pytest.raises(ParameterError, match="radius"):
        fitted_circle(-1.0)
