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


def test_the_lattice_is_fixed_to_the_home_heights_not_to_where_the_pair_is() -> None:
    # a pair 10 m apart on its way down from earlier layers (at 90 and 100 m), the field's surface at
    # 80 m: the lower one is layered on the surface, the higher one a gap above it, order kept
    x = np.array([[0.0, 0.0, 90.0], [10.0, 0.0, 100.0]])
    sep = VerticalSeparation()
    sep.step(x, *_still(x), home_z=np.array([80.0, 80.0]))
    assert sep.layers == {0: pytest.approx(80.0), 1: pytest.approx(80.0 + P.vertical_gap_m)}
    # without the home heights, the current ones stand in: the lattice sits on the pair's mean
    sep2 = VerticalSeparation()
    sep2.step(x, *_still(x))
    assert sep2.layers[0] == pytest.approx(95.0)


def _oscillating_pair(home: bool, seconds: float = 600.0, dt: float = 0.2) -> float:
    """Two aircraft whose along-track spacing swings between 6 and 30 m (period 40 s, as slots do in
    gusts), the field holding both at 80 m (vertical speed (80 − z)/3 s, height lagging its command
    by 1.5 s). Returns the highest height either reaches."""
    x = np.array([[0.0, 0.0, 80.0], [18.0, 0.0, 80.0]])
    vz = np.zeros(2)
    sep = VerticalSeparation()
    top = 80.0
    for k in range(int(seconds / dt)):
        t = k * dt
        x[1, 0] = 18.0 + 12.0 * math.sin(2 * math.pi * t / 40.0)
        v = np.zeros((2, 3))
        v[1, 0] = 12.0 * 2 * math.pi / 40.0 * math.cos(2 * math.pi * t / 40.0)
        v[:, 2] = vz
        cmd = np.zeros((2, 3))
        cmd[:, 2] = np.clip((80.0 - x[:, 2]) / 3.0, -2.0, 3.0)
        cmd = sep.step(x, v, cmd, home_z=np.full(2, 80.0) if home else None)
        vz += (cmd[:, 2] - vz) * dt / 1.5
        x[:, 2] += vz * dt
        top = max(top, float(x[:, 2].max()))
    return top


def test_a_pair_caught_again_and_again_is_not_ratcheted_upwards() -> None:
    # each time the pair closes in it is layered about the surface: the upper one at most a gap
    # above it (+ the height loop's overshoot, < 1 m here); layered about its current mean height
    # instead, a pair caught before it is back down is lifted above that (97 m in this model: the
    # first encounter's layer plus half a gap)
    assert _oscillating_pair(home=True) <= 80.0 + P.vertical_gap_m + 1.0
    assert _oscillating_pair(home=False) > 80.0 + P.vertical_gap_m + 3.0


def test_home_heights_of_the_wrong_shape_are_refused() -> None:
    x = np.zeros((3, 3))
    with pytest.raises(ShapeError, match="home_z must be"):
        VerticalSeparation().step(x, x, x, home_z=np.zeros(2))
    with pytest.raises(ParameterError, match="home_z must be finite"):
        VerticalSeparation().step(x, x, x, home_z=np.array([0.0, math.nan, 0.0]))


def test_layers_move_with_the_surface_and_keep_their_gap() -> None:
    # a pair side by side flying up a strip that climbs 1 m per step: the layers climb with it
    x = np.array([[0.0, 0.0, 80.0], [10.0, 0.0, 80.0]])
    sep = VerticalSeparation()
    sep.step(x, *_still(x), home_z=np.array([80.0, 80.0]))
    first = dict(sep.layers)
    for k in range(1, 6):
        xk = x + np.array([0.0, 0.0, float(k)])
        sep.step(xk, *_still(xk), home_z=np.array([80.0, 80.5]) + k)
    # each home moved by 5 m (and vehicle 1's by 0.5 m more, once): the pair's mean by 5.25 m
    assert sep.layers[0] - first[0] == pytest.approx(5.25)
    assert sep.layers[1] - sep.layers[0] == pytest.approx(first[1] - first[0])


def test_a_vehicle_above_a_layered_partner_is_layered_above_it() -> None:
    # vehicle 0 holds a layer at 100 m; vehicle 1 comes in 10 m above it whose surface is at 90 m:
    # the level nearest its home (88 m) would have it sink through 0's height; it goes above instead
    sep = VerticalSeparation()
    sep.layers = {0: 100.0}
    x = np.array([[0.0, 0.0, 100.0], [10.0, 0.0, 110.0]])
    sep.step(x, *_still(x), home_z=np.array([100.0, 90.0]))
    assert sep.layers == {0: 100.0, 1: pytest.approx(100.0 + P.vertical_gap_m)}


def test_on_a_climbing_surface_the_gap_opens_first_on_top_of_the_common_climb() -> None:
    # a pair side by side at 80 m under a surface climbing 2 m/s (0.1-s steps), climb limit 3 m/s,
    # sink 2: fed forward, the layers climb at 2 m/s, which leaves the gap 1 m/s up for the upper one
    # and 4 m/s down for the lower: the gap opens at 2 m/s (upper at 3, lower at 1) from the first
    # fed-forward step, and the lower one never climbs slower than that
    x = np.array([[0.0, 0.0, 80.0], [10.0, 0.0, 80.0]])
    sep = VerticalSeparation()
    dt = 0.1
    for k in range(40):
        out = sep.step(x, *_still(x), home_z=np.full(2, 80.0 + 2.0 * k * dt), dt=dt)
        if k > 0:
            assert out[1, 2] == pytest.approx(P.climb_m_s) and out[0, 2] >= 1.0 - 1e-9
        x[:, 2] += out[:, 2] * dt
    # 3.9 s fed forward: at least 2 m/s × 3 s (the gap's share of the limits, then its approach)
    assert x[1, 2] - x[0, 2] >= 6.0 + 2 * 0.1
    assert x[0, 2] >= 80.0 + 3.9


def test_a_bad_dt_is_refused() -> None:
    x = np.zeros((2, 3))
    with pytest.raises(ParameterError, match="dt must be a finite number > 0"):
        VerticalSeparation().step(x, x, x, home_z=np.zeros(2), dt=0.0)
