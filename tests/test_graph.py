import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import guidance as g


def test_ring_laplacian_and_rows_sum_to_zero():
    lap = g.Graph.ring(5).laplacian()
    assert lap[0].tolist() == [2.0, -1.0, 0.0, 0.0, -1.0]
    np.testing.assert_array_equal(lap.sum(axis=1), 0.0)


@given(st.integers(0, 2**32 - 1), st.integers(1, 12))
@settings(max_examples=60, deadline=None)
def test_laplacian_properties_eq6(seed, n):
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 2, (n, n)) * (rng.uniform(size=(n, n)) < 0.4)
    np.fill_diagonal(a, 0.0)
    lap = g.Graph(a).laplacian()
    np.testing.assert_allclose(lap.sum(axis=1), 0.0, atol=1e-12)
    off = lap[~np.eye(n, dtype=bool)]
    assert np.all(off <= 0)


def _brute_spanning_tree(a):
    n = a.shape[0]
    for root in range(n):
        seen = {root}
        frontier = [root]
        while frontier:
            j = frontier.pop()
            for i in range(n):
                if a[i, j] > 0 and i not in seen:  # info flows j -> i
                    seen.add(i)
                    frontier.append(i)
        if len(seen) == n:
            return True
    return False


@given(st.integers(0, 2**32 - 1), st.integers(1, 9), st.floats(0.05, 0.6))
@settings(max_examples=150, deadline=None)
def test_spanning_tree_matches_brute_force(seed, n, p):
    rng = np.random.default_rng(seed)
    a = (rng.uniform(size=(n, n)) < p).astype(float)
    np.fill_diagonal(a, 0.0)
    assert g.Graph(a).has_spanning_tree() == _brute_spanning_tree(a)


def test_spanning_tree_hand_made():
    assert g.Graph.ring(6).has_spanning_tree()
    assert g.Graph.ring(6, directed=True).has_spanning_tree()
    assert g.Graph.complete(4).has_spanning_tree()
    # star out of robot 0 (0 -> 1, 0 -> 2): root 0 reaches everyone
    assert g.Graph.from_edges(3, [(0, 1), (0, 2)]).has_spanning_tree()
    # two robots both sending to 0 but not hearing anyone: two roots
    assert not g.Graph.from_edges(3, [(1, 0), (2, 0)]).has_spanning_tree()
    # two disconnected pairs
    assert not g.Graph.from_edges(4, [(0, 1), (1, 0), (2, 3), (3, 2)]).has_spanning_tree()
    assert not g.Graph(np.zeros((2, 2))).has_spanning_tree()
    assert g.Graph(np.zeros((1, 1))).has_spanning_tree()


def test_from_edges_follows_paper_convention():
    a = g.Graph.from_edges(3, [(0, 1)]).adjacency
    assert a[1, 0] == 1.0 and a.sum() == 1.0  # robot 1 receives from robot 0


def test_directed_ring_receives_from_predecessor():
    a = g.Graph.ring(4, directed=True).adjacency
    assert a[2, 1] == 1.0 and a[1, 2] == 0.0 and a[0, 3] == 1.0


@pytest.mark.parametrize(
    "adj, err",
    [
        (np.ones((2, 3)), g.ShapeError),
        (np.array([[0, -1.0], [1, 0]]), g.GraphError),
        (np.array([[1.0, 1], [1, 0]]), g.GraphError),
        (np.array([[0, np.nan], [1, 0]]), g.NonFiniteError),
        ("abc", g.GuidanceTypeError),
    ],
)
def test_bad_adjacency(adj, err):
    with pytest.raises(err):
        g.Graph(adj)


def test_bad_edges_and_counts():
    with pytest.raises(g.GraphError, match=r"edges\[0\]"):
        g.Graph.from_edges(2, [(0, 5)])
    with pytest.raises(g.GraphError, match="self-loop"):
        g.Graph.from_edges(2, [(1, 1)])
    with pytest.raises(g.GraphError, match="positive integer"):
        g.Graph.ring(0)


def test_formation_from_offsets_and_delta_star():
    f = g.Formation.from_offsets([0.0, 1.0, 3.0], [0.0, 0.0, 1.0])
    assert f.delta1[2, 0] == 3.0 and f.delta1[0, 2] == -3.0
    np.testing.assert_allclose(f.delta_star()[:, 0], [-4 / 3, -1 / 3, 5 / 3])


@given(st.integers(0, 2**32 - 1), st.integers(2, 10))
@settings(max_examples=60, deadline=None)
def test_lemma2_reference_points_agree_iff_formation_reached(seed, n):
    rng = np.random.default_rng(seed)
    d1 = rng.normal(size=n)
    form = g.Formation.from_offsets(d1)
    base = rng.normal()
    tau = base + d1  # formation reached: τ_i - τ_j = Δ[i, j]
    star = tau - form.delta_star()[:, 0]
    assert np.ptp(star) < 1e-9
    # the identity of the proof: τ*_i - τ*_j = τ_i - τ_j - Δ[i, j]
    tau2 = rng.normal(size=n)
    star2 = tau2 - form.delta_star()[:, 0]
    np.testing.assert_allclose(
        star2[:, None] - star2[None, :], tau2[:, None] - tau2[None, :] - form.delta1, atol=1e-9
    )
    assert np.ptp(star2) > 1e-6 or np.allclose(tau2[:, None] - tau2[None, :], form.delta1)


def test_formation_violations_name_entries():
    bad_b = np.array([[0.5, 0.0], [0.0, 0.0]])
    with pytest.raises(g.FormationError, match=r"delta1\[0, 0\].*\(4b\)"):
        g.Formation(bad_b)
    bad_a = np.array([[0.0, 1.0], [1.0, 0.0]])
    with pytest.raises(g.FormationError, match=r"\(4a\)"):
        g.Formation(bad_a)
    good = g.Formation.from_offsets([0.0, 1.0, 2.0]).delta1.copy()
    good[1, 2], good[2, 1] = 5.0, -5.0  # antisymmetric but not consistent
    with pytest.raises(g.FormationError, match=r"delta2\[1, 2\] = 5.0 violates \(4c\)"):
        g.Formation(np.zeros((3, 3)), good)
    with pytest.raises(g.ShapeError, match="delta2"):
        g.Formation(np.zeros((3, 3)), np.zeros((2, 2)))
    with pytest.raises(g.ShapeError, match="d2"):
        g.Formation.from_offsets([0, 1], [0, 1, 2])


def test_empty_and_malformed_formations_and_edges_name_the_argument():
    with pytest.raises(g.ShapeError, match="delta1 must describe at least one robot"):
        g.Formation(np.zeros((0, 0)))
    with pytest.raises(g.ShapeError, match="d1"):
        g.Formation.from_offsets([])
    with pytest.raises(g.GraphError, match="n must be a positive integer"):
        g.Formation.zeros(0)
    with pytest.raises(g.FormationError, match="m must be a positive integer"):
        g.Formation.zeros(3, m=0)
    with pytest.raises(g.GraphError, match="edges must be an iterable"):
        g.Graph.from_edges(3, None)  # type: ignore[arg-type]
    assert g.Formation.zeros(3, m=1).m == 1
