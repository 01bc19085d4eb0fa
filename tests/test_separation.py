"""guidance.separation on its own: which pairs it layers, that the layers are a proper colouring of
the close pairs, that it leaves a formation in place alone, and — on an independent point-mass
team whose height follows its vertical-speed command with a lag — that crossing aircraft stay
min_separation_m apart with it and do not without it."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from guidance import ParameterError, SeparationParams, ShapeError, VerticalSeparation

P = SeparationParams()  # 8 m kept, layers 12 m apart, pairs watched inside 16 m


def _still(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros_like(x), np.zeros_like(x)


def test_a_takeoff_grid_is_layered_as_a_proper_colouring_with_few_levels() -> None:
    # 2 rows of 4, 15 m apart, all at 80 m: neighbours (15 m) are close, diagonals (21 m) are not
    x = np.array([[15.0 * c, 15.0 * r, 80.0] for r in range(2) for c in range(4)])
    sep = VerticalSeparation()
    v, c = _still(x)
    sep.step(x, v, c)
    assert set(sep.layers) == set(range(8))
    for a, b in itertools.combinations(range(8), 2):
        if np.linalg.norm(x[a] - x[b]) < P.near_m:
            assert abs(sep.layers[a] - sep.layers[b]) >= P.vertical_gap_m - 1e-9, (a, b)
    levels = sorted(set(sep.layers.values()))
    assert len(levels) == 2 and levels[1] - levels[0] == pytest.approx(P.vertical_gap_m)
    assert min(levels) == pytest.approx(80.0)  # the nearest level first: half the team stays


def test_a_formation_spaced_wider_than_near_m_is_left_alone() -> None:
    # eight on a 30-m circle (slots 23 m apart), flying the same velocity
    ang = np.arange(8) * 2 * math.pi / 8
    x = np.stack([30 * np.cos(ang), 30 * np.sin(ang), np.full(8, 80.0)], axis=1)
    v = np.tile([15.0, 0.0, 0.5], (8, 1))
    c = v + 0.1
    out = VerticalSeparation().step(x, v, c)
    assert np.array_equal(out, c)


def test_a_head_on_pair_is_seen_ahead_and_split_vertically() -> None:
    # 100 m apart, closing at 30 m/s: the closest approach (0 m) is 3.3 s ahead, within the horizon
    x = np.array([[0.0, 0.0, 80.0], [100.0, 0.0, 80.0]])
    v = np.array([[15.0, 0.0, 0.0], [-15.0, 0.0, 0.0]])
    sep = VerticalSeparation()
    out = sep.step(x, v, np.zeros_like(v))
    assert abs(sep.layers[0] - sep.layers[1]) == pytest.approx(P.vertical_gap_m)
    assert out[0, 2] * out[1, 2] <= 0.0 and out[:, 2].max() > 0.0  # one climbs (the other holds or sinks)
    # they reach their layers together: speeds in the ratio of the height each has to go
    d = np.array([sep.layers[i] - 80.0 for i in (0, 1)])
    moving = d != 0
    assert np.allclose(out[moving, 2] / d[moving], (out[moving, 2] / d[moving])[0])
    # once past and apart (and opening), they are released and the field has them again
    x2 = np.array([[60.0, 0.0, 80.0], [40.0, 0.0, 92.0]])
    out2 = sep.step(x2, v, np.full_like(v, 0.3))
    assert sep.layers == {} and np.all(out2 == 0.3)


def test_no_layer_below_the_floor() -> None:
    p = SeparationParams(floor_z_m=75.0)
    x = np.array([[0.0, 0.0, 80.0], [10.0, 0.0, 80.0], [20.0, 0.0, 80.0]])
    sep = VerticalSeparation(p)
    sep.step(x, *_still(x))
    assert min(sep.layers.values()) >= 75.0


def _fly(separation: bool, seconds: float = 40.0, dt: float = 0.1) -> float:
    """Four aircraft at one height on courses crossing at one point 150 m ahead (15 m/s each);
    height follows the commanded vertical speed with a 1.5-s lag (a fixed-wing's height loop), the
    field asks level flight. Returns the least distance of any pair."""
    ang = np.radians([0.0, 90.0, 180.0, 270.0])
    x = np.stack([-150 * np.cos(ang), -150 * np.sin(ang), np.full(4, 80.0)], axis=1)
    v = np.stack([15 * np.cos(ang), 15 * np.sin(ang), np.zeros(4)], axis=1)
    sep = VerticalSeparation()
    least = math.inf
    for _ in range(int(seconds / dt)):
        cmd = v.copy()
        cmd[:, 2] = 0.0
        if separation:
            cmd = sep.step(x, v, cmd)
        v[:, 2] += (cmd[:, 2] - v[:, 2]) * dt / 1.5
        x = x + v * dt
        pairs = itertools.combinations(range(4), 2)
        least = min(least, min(float(np.linalg.norm(x[a] - x[b])) for a, b in pairs))
    return least


def test_crossing_aircraft_stay_apart_with_it_and_collide_without() -> None:
    assert _fly(separation=False) < 1.0  # all four meet at the crossing point
    assert _fly(separation=True) >= P.min_separation_m


@pytest.mark.parametrize(("kw", "words"), [
    ({"min_separation_m": 0.0}, "min_separation_m must be finite and > 0"),
    ({"near_m": math.nan}, "near_m must be a number"),
    ({"vertical_gap_m": 7.0}, "need min_separation_m"),
    ({"vertical_gap_m": 20.0}, "need min_separation_m"),
    ({"climb_m_s": True}, "climb_m_s must be a number"),
    ({"floor_z_m": math.inf}, "floor_z_m must be < inf"),
])
def test_bad_parameters_are_refused_by_name(kw: dict, words: str) -> None:
    with pytest.raises(ParameterError, match=words):
        SeparationParams(**kw)


def test_bad_shapes_and_values_are_refused() -> None:
    sep = VerticalSeparation()
    x = np.zeros((3, 3))
    with pytest.raises(ShapeError, match="velocities"):
        sep.step(x, np.zeros((2, 3)), x)
    with pytest.raises(ShapeError, match="ids"):
        sep.step(x, x, x, ids=(0, 1, 1))
    with pytest.raises(ParameterError, match="commands must be finite"):
        sep.step(x, x, np.full((3, 3), math.nan))
