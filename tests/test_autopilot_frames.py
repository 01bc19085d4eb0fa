"""Frames: ENU/NED, quaternion/Euler, geodetic/local NED — round trips and known values."""

import math

import numpy as np
import pytest

from autopilot import (
    LocalTangentPlane,
    NonFiniteError,
    ParameterError,
    body_rates_to_euler_rates,
    enu_to_ned,
    euler_rates_to_body_rates,
    euler_to_quat,
    heading_ned_from_enu_angle,
    ned_to_enu,
    quat_conjugate,
    quat_multiply,
    quat_rotate,
    quat_to_euler,
    wrap_pi,
)

SEED = 7  # each test draws from its own generator: results independent of test order


def test_enu_ned_known_values_and_round_trip():
    rng = np.random.default_rng(SEED)
    assert enu_to_ned((1.0, 2.0, 3.0)) == (2.0, 1.0, -3.0)
    assert ned_to_enu((2.0, 1.0, -3.0)) == (1.0, 2.0, 3.0)
    arr = rng.normal(size=(5, 4, 3))
    np.testing.assert_array_equal(ned_to_enu(enu_to_ned(arr)), arr)
    assert enu_to_ned(arr).shape == arr.shape


@pytest.mark.parametrize(("angle", "want"), [
    (0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi),
    (2 * math.pi + 0.1, 0.1), (-2 * math.pi - 0.1, -0.1), (math.radians(350), math.radians(-10)),
])
def test_wrap_pi(angle, want):
    assert wrap_pi(angle) == pytest.approx(want, abs=1e-12)


def test_wrap_pi_range():
    rng = np.random.default_rng(SEED)
    for a in rng.uniform(-50, 50, 1000):
        w = wrap_pi(a)
        assert -math.pi < w <= math.pi
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)


def test_enu_angle_to_ned_heading():
    # east in ENU (0) is heading 90°; north (π/2) is 0; west (π) is -90°; south (-π/2) is 180°
    assert heading_ned_from_enu_angle(0.0) == pytest.approx(math.pi / 2)
    assert heading_ned_from_enu_angle(math.pi / 2) == pytest.approx(0.0)
    assert heading_ned_from_enu_angle(math.pi) == pytest.approx(-math.pi / 2)
    assert heading_ned_from_enu_angle(-math.pi / 2) == pytest.approx(math.pi)


def test_quaternion_known_values():
    # yaw 90°: body x (forward) points east in NED
    q = euler_to_quat(0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(q, (math.sqrt(0.5), 0, 0, math.sqrt(0.5)), atol=1e-12)
    np.testing.assert_allclose(quat_rotate(q, (1, 0, 0)), (0, 1, 0), atol=1e-12)
    # pitch +30°: nose up, body x has a negative down component
    np.testing.assert_allclose(quat_rotate(euler_to_quat(0, math.radians(30), 0), (1, 0, 0)),
                               (math.cos(math.radians(30)), 0, -0.5), atol=1e-12)
    # roll +90°: body y (right wing) points down
    np.testing.assert_allclose(quat_rotate(euler_to_quat(math.pi / 2, 0, 0), (0, 1, 0)), (0, 0, 1),
                               atol=1e-12)
    assert euler_to_quat(0, 0, 0) == (1.0, 0.0, 0.0, 0.0)


def test_quaternion_euler_round_trip_and_zyx_order():
    rng = np.random.default_rng(SEED)
    for _ in range(500):
        r, y = rng.uniform(-math.pi, math.pi, 2)
        p = rng.uniform(-1.5, 1.5)
        q = euler_to_quat(r, p, y)
        assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-12)
        np.testing.assert_allclose(quat_to_euler(q), (r, p, y), atol=1e-9)
        # ZYX: q = q_yaw ⊗ q_pitch ⊗ q_roll
        qz = quat_multiply(quat_multiply(euler_to_quat(0, 0, y), euler_to_quat(0, p, 0)),
                           euler_to_quat(r, 0, 0))
        np.testing.assert_allclose(qz, q, atol=1e-12)
    # unnormalised and sign-flipped quaternions give the same angles
    q = euler_to_quat(0.3, -0.2, 1.0)
    np.testing.assert_allclose(quat_to_euler(tuple(-3 * c for c in q)), (0.3, -0.2, 1.0), atol=1e-12)
    # conjugate undoes a rotation
    v = (0.3, -1.2, 2.0)
    np.testing.assert_allclose(quat_rotate(quat_conjugate(q), quat_rotate(q, v)), v, atol=1e-12)


def test_quat_to_euler_gimbal_lock_stays_finite():
    r, p, y = quat_to_euler(euler_to_quat(0.2, math.pi / 2, 0.1))
    assert p == pytest.approx(math.pi / 2, abs=1e-6)
    assert all(math.isfinite(a) for a in (r, p, y))
    with pytest.raises(NonFiniteError, match=r"q must be a finite non-zero quaternion"):
        quat_to_euler((0.0, 0.0, 0.0, 0.0))
    with pytest.raises(NonFiniteError):
        quat_to_euler((math.nan, 0.0, 0.0, 1.0))


def test_euler_and_body_rates_round_trip():
    rng = np.random.default_rng(SEED)
    for _ in range(200):
        r, p = rng.uniform(-1.2, 1.2, 2)
        rates = tuple(rng.normal(size=3))
        back = body_rates_to_euler_rates(r, p, *euler_rates_to_body_rates(r, p, *rates))
        np.testing.assert_allclose(back, rates, atol=1e-9)
    # level: body rates equal Euler rates
    assert euler_rates_to_body_rates(0, 0, 0.1, 0.2, 0.3) == pytest.approx((0.1, 0.2, 0.3))


@pytest.mark.parametrize(("lat", "m_per_deg_lat", "m_per_deg_lon"), [
    (0.0, 110574.0, 111320.0),  # WGS-84 reference values at the equator
    (45.0, 111132.0, 78847.0),
    (60.0, 111412.0, 55800.0),
])
def test_geodetic_known_values(lat, m_per_deg_lat, m_per_deg_lon):
    ltp = LocalTangentPlane(lat, 10.0, 0.0)
    n, e, d = ltp.to_ned(lat + 1e-3, 10.0 + 1e-3, 5.0)
    assert n == pytest.approx(m_per_deg_lat * 1e-3, rel=2e-4)
    assert e == pytest.approx(m_per_deg_lon * 1e-3, rel=2e-4)
    assert d == -5.0


def test_geodetic_round_trip_and_arrays():
    rng = np.random.default_rng(SEED)
    ltp = LocalTangentPlane(47.397742, 8.545594, 488.0)  # PX4 SITL default home
    pts = rng.uniform(-3000, 3000, size=(100, 3))
    lat, lon, alt = ltp.to_geodetic(pts[:, 0], pts[:, 1], pts[:, 2])
    n, e, d = ltp.to_ned(lat, lon, alt)
    np.testing.assert_allclose(np.stack((n, e, d), axis=1), pts, atol=1e-6)
    assert ltp.to_ned(47.397742, 8.545594, 488.0) == (0.0, 0.0, 0.0)


def test_geodetic_antimeridian():
    ltp = LocalTangentPlane(0.0, 179.9999)
    _n, e, _ = ltp.to_ned(0.0, -179.9999, 0.0)
    assert e == pytest.approx(0.0002 * 111320.0, rel=1e-3)
    assert ltp.to_geodetic(0.0, e, 0.0)[1] == pytest.approx(-179.9999, abs=1e-9)


def _ecef(lat, lon, h):
    a, e2 = 6378137.0, 6.69437999014e-3
    la, lo = math.radians(lat), math.radians(lon)
    n = a / math.sqrt(1 - e2 * math.sin(la) ** 2)
    return np.array([(n + h) * math.cos(la) * math.cos(lo), (n + h) * math.cos(la) * math.sin(lo),
                     (n * (1 - e2) + h) * math.sin(la)])


def test_geodetic_accuracy_against_exact_ecef_within_2km():
    rng = np.random.default_rng(SEED)
    lat0, lon0 = 45.0, 8.0
    ltp = LocalTangentPlane(lat0, lon0, 0.0)
    la, lo = math.radians(lat0), math.radians(lon0)
    rot = np.array([[-math.sin(la) * math.cos(lo), -math.sin(la) * math.sin(lo), math.cos(la)],
                    [-math.sin(lo), math.cos(lo), 0.0]])  # ECEF → (north, east)
    worst = 0.0
    for n_t, e_t in rng.uniform(-2000, 2000, size=(50, 2)):
        lat, lon, _ = ltp.to_geodetic(n_t, e_t, 0.0)
        exact = rot @ (_ecef(lat, lon, 0.0) - _ecef(lat0, lon0, 0.0))
        worst = max(worst, float(np.hypot(*(exact - (n_t, e_t)))))
    assert worst < 1.0  # documented: ≈ d² tan(lat) / R, ~0.2 m at 1 km


def test_local_tangent_plane_rejects_bad_reference():
    with pytest.raises(ParameterError, match=r"ref_lat_deg"):
        LocalTangentPlane(90.0, 0.0)
    with pytest.raises(ParameterError, match=r"ref_lon_deg must be finite"):
        LocalTangentPlane(0.0, math.nan)
