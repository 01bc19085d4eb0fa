"""Obstacles: exact signed distances (known values and brute force over the boundary), inflation,
vectorization and input checks."""

import math

import numpy as np
import pytest

from guidance.errors import GuidanceTypeError, NonFiniteError, ParameterError, ShapeError
from guidance.obstacles import Box, Sphere, VerticalCylinder, min_signed_distance, signed_distances


def _grid2(n: int) -> tuple[np.ndarray, np.ndarray]:
    u, v = np.meshgrid(np.linspace(0.0, 1.0, n), np.linspace(0.0, 1.0, n), indexing="ij")
    return u.ravel(), v.ravel()


def _box_boundary(lo, hi, n=121) -> np.ndarray:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    u, v = _grid2(n)
    faces = []
    for axis in range(3):
        a, b = [i for i in range(3) if i != axis]
        for side in (lo[axis], hi[axis]):
            p = np.empty((u.size, 3))
            p[:, axis] = side
            p[:, a] = lo[a] + u * (hi[a] - lo[a])
            p[:, b] = lo[b] + v * (hi[b] - lo[b])
            faces.append(p)
    return np.vstack(faces)


def _cylinder_boundary(c, r, z0, z1, n=241) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    z = np.linspace(z0, z1, n)
    tt, zz = np.meshgrid(t, z, indexing="ij")
    side = np.stack([c[0] + r * np.cos(tt.ravel()), c[1] + r * np.sin(tt.ravel()), zz.ravel()], axis=1)
    rr, tt = np.meshgrid(np.linspace(0, r, n // 2), t, indexing="ij")
    disk = np.stack([c[0] + rr.ravel() * np.cos(tt.ravel()), c[1] + rr.ravel() * np.sin(tt.ravel())], axis=1)
    caps = [np.column_stack([disk, np.full(disk.shape[0], zc)]) for zc in (z0, z1)]
    return np.vstack([side, *caps])


def _brute(boundary: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest boundary sample (in chunks: bounded memory)."""
    out = np.empty(pts.shape[0])
    for i in range(0, pts.shape[0], 20):
        q = pts[i : i + 20]
        out[i : i + 20] = np.sqrt(((q[:, None, :] - boundary[None, :, :]) ** 2).sum(axis=-1)).min(axis=1)
    return out


def test_sphere_known_values():
    s = Sphere((1.0, 2.0, 3.0), 2.0)
    p = np.array([[1.0, 2.0, 3.0], [4.0, 2.0, 3.0], [1.0, 2.0, 1.0], [1.0, 2.0, 3.5]])
    assert np.allclose(s.signed_distance(p), [-2.0, 1.0, 0.0, -1.5])


def test_box_known_values():
    b = Box((0.0, 0.0, 0.0), (2.0, 4.0, 6.0))
    p = np.array([
        [1.0, 2.0, 3.0],      # centre: depth 1 (nearest face x)
        [3.0, 2.0, 3.0],      # 1 beyond the x = 2 face
        [3.0, 5.0, 3.0],      # beyond an edge: (1, 1)
        [-1.0, -2.0, 8.0],    # beyond a corner: (1, 2, 2)
        [0.5, 2.0, 3.0],      # inside, 0.5 from x = 0
        [2.0, 4.0, 6.0],      # a corner
    ])
    assert np.allclose(b.signed_distance(p), [-1.0, 1.0, math.sqrt(2), 3.0, -0.5, 0.0])


def test_cylinder_known_values():
    c = VerticalCylinder((10.0, 0.0), 2.0, z_max=10.0)  # on the ground
    p = np.array([
        [10.0, 0.0, 5.0],    # axis, mid-height: depth 2 (side) vs 5 (caps)
        [15.0, 0.0, 5.0],    # 3 beyond the side
        [10.0, 0.0, 13.0],   # 3 above the top
        [15.0, 0.0, 14.0],   # beyond the rim: (3, 4)
        [10.0, 0.0, 0.5],    # inside near the ground cap
    ])
    assert np.allclose(c.signed_distance(p), [-2.0, 3.0, 3.0, 5.0, -0.5])
    hung = VerticalCylinder((0.0, 0.0), 1.0, z_max=50.0, z_min=40.0)
    assert np.allclose(hung.signed_distance([[0.0, 0.0, 30.0], [0.0, 0.0, 45.0]]), [10.0, -1.0])


@pytest.mark.parametrize("shape", ["box", "cylinder", "sphere"])
def test_signed_distance_matches_brute_force(shape):
    # a generator per test (not one per module): the draws must not depend on which tests ran
    # before, in this process or another xdist worker
    rng = np.random.default_rng(7)
    # res >= the boundary sampling's covering radius: box 121² per face, largest cells 0.067 ×
    # 0.033 m (half-diagonal 0.037); cylinder 241 × 241 side and 120 × 241 caps (0.078 × 0.025 m,
    # 0.041); sphere 60 000 random points on 78.5 m² (mean spacing 0.036 m, largest gap ≈ 0.07).
    # Measured largest excess over seeds 0-5: 0.023, 0.022, 0.032
    if shape == "box":
        lo, hi = (-3.0, -1.0, 0.0), (5.0, 2.0, 4.0)
        ob, boundary, res = Box(lo, hi), _box_boundary(lo, hi), 0.06
    elif shape == "cylinder":
        ob = VerticalCylinder((1.0, -2.0), 3.0, z_max=5.0, z_min=-1.0)
        boundary, res = _cylinder_boundary((1.0, -2.0), 3.0, -1.0, 5.0), 0.08
    else:
        ob = Sphere((0.5, 0.0, -1.0), 2.5)
        z = rng.normal(size=(60_000, 3))
        boundary = np.asarray(ob.center) + 2.5 * z / np.linalg.norm(z, axis=1, keepdims=True)
        res = 0.15
    lo, hi = ob.bounds
    pts = np.vstack([rng.uniform(lo - 4.0, hi + 4.0, size=(150, 3)), rng.uniform(lo, hi, size=(50, 3))])
    sd = ob.signed_distance(pts)
    brute = _brute(boundary, pts)
    assert sd.shape == (200,)
    # |sd| is the distance to the boundary: the nearest boundary sample is no nearer, and at most
    # the sampling resolution farther
    assert np.all(brute >= np.abs(sd) - 1e-9)
    assert np.max(brute - np.abs(sd)) < res
    # sign: negative exactly inside (the shape's own inequalities)
    if shape == "box":
        inside = np.all((pts > np.asarray(ob.lo)) & (pts < np.asarray(ob.hi)), axis=1)
    elif shape == "cylinder":
        inside = (np.hypot(pts[:, 0] - 1.0, pts[:, 1] + 2.0) < 3.0) & (pts[:, 2] > -1.0) & (pts[:, 2] < 5.0)
    else:
        inside = np.linalg.norm(pts - np.asarray(ob.center), axis=1) < 2.5
    assert np.array_equal(inside, sd < 0)
    assert np.sum(inside) > 20  # the test points probe both sides


def test_signed_distance_is_1_lipschitz_and_zero_on_the_boundary():
    ob = Box((0, 0, 0), (10, 20, 30))
    bd = _box_boundary(ob.lo, ob.hi, 11)
    assert np.allclose(ob.signed_distance(bd), 0.0)
    p, q = np.random.default_rng(8).uniform(-20, 40, (2, 2000, 3))
    lip = np.abs(ob.signed_distance(p) - ob.signed_distance(q)) / np.linalg.norm(p - q, axis=1)
    assert lip.max() <= 1.0 + 1e-12


def test_inflation_is_the_exact_offset():
    b = Box((0, 0, 0), (1, 1, 1))
    g = b.inflated(2.0)
    assert g.inflation == 2.0 and g.lo == b.lo and isinstance(g, Box)
    corner = np.array([[1.0 + 3.0 / math.sqrt(3)] * 3])  # 3 m from the corner along the diagonal
    assert np.allclose(g.signed_distance(corner), 1.0)  # rounded corner: 3 - 2, not a bigger box
    assert np.allclose(b.inflated(0.5).inflated(1.5).signed_distance(corner), g.signed_distance(corner))
    s = Sphere((0, 0, 0), 1.0).inflated(1.0)
    assert np.allclose(s.signed_distance([[0, 0, 5.0], [0, 0, 0]]), [3.0, -2.0])
    c = VerticalCylinder((0, 0), 1.0, 10.0).inflated(2.0)
    assert np.allclose(c.signed_distance([[0, 0, 13.0], [4, 0, 5]]), [1.0, 1.0])


@pytest.mark.parametrize("shape", [Box((0, 0, 0), (1, 2, 3)), Sphere((1, -2, 3), 1.5),
                                   VerticalCylinder((4, 5), 1.0, z_max=10.0, z_min=2.0)])
def test_bounds_are_the_tight_box_of_the_inflated_shape(shape):
    for d in (0.0, 2.0):
        o = shape.inflated(d)
        lo, hi = o.bounds
        mid = 0.5 * (lo + hi)
        for axis in range(3):
            for side, out in ((lo, -1.0), (hi, 1.0)):
                p = mid.copy()
                p[axis] = side[axis]
                q = p.copy()
                q[axis] += out * 0.01
                # each face of the bounding box touches the inflated shape, and just past it is outside
                assert o.signed_distance(p[None])[0] == pytest.approx(0.0, abs=1e-12), (d, axis)
                assert o.signed_distance(q[None])[0] == pytest.approx(0.01, abs=1e-12), (d, axis)
        inside = np.random.default_rng(9).uniform(lo - 3.0, hi + 3.0, size=(4000, 3))
        inside = inside[o.signed_distance(inside) <= 0]
        assert inside.size and np.all((inside >= lo) & (inside <= hi))


def test_many_obstacles():
    obs = [Sphere((0, 0, 0), 1.0, name="a"), Box((5, -1, -1), (7, 1, 1), name="b")]
    p = np.array([[3.0, 0, 0], [0, 0, 0]])
    d = signed_distances(obs, p)
    assert d.shape == (2, 2)
    assert np.allclose(min_signed_distance(obs, p), [2.0, -1.0])
    assert np.all(np.isinf(min_signed_distance([], p)))


def test_input_checks_name_the_argument():
    cases = [
        (lambda: Sphere((0, 0, 0), 0.0), ParameterError, "radius"),
        (lambda: Sphere((0, 0), 1.0), ShapeError, "center"),
        (lambda: Sphere((0, 0, math.nan), 1.0), NonFiniteError, "center"),
        (lambda: Sphere((0, 0, 0), "big"), GuidanceTypeError, "radius"),
        (lambda: VerticalCylinder((0, 0), 1.0, z_max=0.0), ParameterError, "z_max"),
        (lambda: VerticalCylinder((0, 0, 0), 1.0, z_max=5.0), ShapeError, "center_xy"),
        (lambda: VerticalCylinder((0, 0), -1.0, z_max=5.0), ParameterError, "radius"),
        (lambda: Box((0, 0, 0), (1, 0, 1)), ParameterError, "hi"),
        (lambda: Box((0, 0, 0), (1, 1, 1), name=3), GuidanceTypeError, "name"),
        (lambda: Box((0, 0, 0), (1, 1, 1)).inflated(-1.0), ParameterError, "d"),
        (lambda: Sphere((0, 0, 0), 1.0, inflation=-0.1), ParameterError, "inflation"),
        (lambda: Sphere((0, 0, 0), 1.0).signed_distance([1.0, 2.0, 3.0]), ShapeError, "points"),
        (lambda: signed_distances([object()], [[0.0, 0, 0]]), GuidanceTypeError, "obstacles[0]"),
    ]
    for fn, exc, word in cases:
        with pytest.raises(exc, match=word.replace("[", r"\[").replace("]", r"\]")):
            fn()
        assert issubclass(exc, ValueError | TypeError)
