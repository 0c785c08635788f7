"""Tests for multiswipt.clustering: k-means / balanced partitions, regions, weights, graph."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from multiswipt.clustering import Partition, partition_terminals
from multiswipt.layout import gaussian_blobs_layout, paper_layout

AREA_M = (0.0, 0.0, 200.0, 200.0)


@pytest.fixture(scope="module")
def uneven():
    """Three uneven blobs (30, 6, 4 terminals) far apart: plain k-means is unbalanced here."""
    centres = np.array([[40.0, 40.0], [160.0, 50.0], [100.0, 160.0]])
    return gaussian_blobs_layout(AREA_M, [30, 6, 4], [8.0, 5.0, 5.0], 0, 0, blob_centres_m=centres)


def rectangles_intersect(a, b) -> bool:
    return a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3]


def check_invariants(part: Partition, pos: np.ndarray, area) -> None:
    n = part.n_clusters
    assert part.labels.dtype == np.int64 and part.labels.shape == (len(pos),)
    assert set(np.unique(part.labels)) == set(range(n))  # none empty
    assert part.centres_m.shape == (n, 2)
    assert part.regions_m.shape == (n, 4)
    assert part.starts_m.shape == (n, 2)
    assert part.sizes().sum() == len(pos)
    for k in range(n):
        m = part.members(k)
        x0, y0, x1, y1 = part.regions_m[k]
        p = pos[m]
        assert np.all((p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1))
        assert x0 >= area[0] and y0 >= area[1] and x1 <= area[2] and y1 <= area[3]
        sx, sy = part.starts_m[k]
        assert x0 <= sx <= x1 and y0 <= sy <= y1
        # weights: in [0, 1], the farthest member from the start weighs exactly 1
        w = part.weights[m]
        assert np.all((w >= 0) & (w <= 1))
        d = np.linalg.norm(p - part.starts_m[k], axis=1)
        if d.max() > 0:
            assert w[np.argmax(d)] == pytest.approx(1.0)
            np.testing.assert_allclose(w, d / d.max())
        else:
            np.testing.assert_array_equal(w, 0.0)
    # graph: nodes with attributes, edges exactly the intersecting region pairs
    g = part.graph
    assert isinstance(g, nx.Graph) and sorted(g.nodes) == list(range(n))
    for k in range(n):
        assert g.nodes[k]["size"] == int(part.sizes()[k])
        assert g.nodes[k]["centre"] == pytest.approx(tuple(part.centres_m[k]))
    expected = {
        (i, j)
        for i in range(n)
        for j in range(i + 1, n)
        if rectangles_intersect(part.regions_m[i], part.regions_m[j])
    }
    assert {tuple(sorted(e)) for e in g.edges} == expected
    for i, j, dist in g.edges(data="distance_m"):
        assert dist == pytest.approx(np.linalg.norm(part.centres_m[i] - part.centres_m[j]))


def test_kmeans_reproducible_and_invariants(uneven):
    pos = uneven.positions_m
    a = partition_terminals(pos, 3, AREA_M, seed=1)
    b = partition_terminals(pos, 3, AREA_M, seed=1)
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.centres_m, b.centres_m)
    np.testing.assert_array_equal(a.regions_m, b.regions_m)
    check_invariants(a, pos, AREA_M)
    # numbered by centre x, then y
    assert np.all(np.diff(a.centres_m[:, 0]) >= 0)
    # start "centre": each UAV starts at its k-means centre
    np.testing.assert_array_equal(a.starts_m, a.centres_m)


def test_labels_do_not_depend_on_terminal_order(uneven):
    pos = uneven.positions_m
    perm = np.random.default_rng(0).permutation(len(pos))
    a = partition_terminals(pos, 3, AREA_M)
    b = partition_terminals(pos[perm], 3, AREA_M)
    np.testing.assert_array_equal(a.labels[perm], b.labels)
    np.testing.assert_allclose(a.centres_m, b.centres_m)


def test_single_cluster_is_the_paper_setting():
    lay = paper_layout("asymmetric")
    part = partition_terminals(lay.positions_m, 1, lay.area_m, start="centre")
    np.testing.assert_array_equal(part.labels, np.zeros(5, dtype=np.int64))
    np.testing.assert_array_equal(part.regions_m, [lay.area_m])
    np.testing.assert_array_equal(part.starts_m, [[0.0, 0.0]])
    d = np.linalg.norm(lay.positions_m, axis=1)
    np.testing.assert_allclose(part.weights, d / d.max())
    assert part.graph.number_of_nodes() == 1 and part.graph.number_of_edges() == 0
    check_invariants(part, lay.positions_m, lay.area_m)


def test_balanced_caps_sizes_where_kmeans_does_not(uneven):
    pos = uneven.positions_m
    cap = math.ceil(len(pos) / 3)
    plain = partition_terminals(pos, 3, AREA_M, method="kmeans")
    assert plain.sizes().max() > cap  # k-means follows the blobs: 30 / 6 / 4
    bal = partition_terminals(pos, 3, AREA_M, method="balanced")
    assert bal.sizes().max() <= cap
    assert bal.sizes().min() >= 1
    check_invariants(bal, pos, AREA_M)
    # centres are the member means
    for k in range(3):
        np.testing.assert_allclose(bal.centres_m[k], pos[bal.members(k)].mean(axis=0))
    again = partition_terminals(pos, 3, AREA_M, method="balanced")
    np.testing.assert_array_equal(bal.labels, again.labels)


def test_balanced_no_empty_cluster_when_capacity_is_loose():
    # 7 terminals, 3 clusters: cap 3; two far groups would leave a centre empty without the
    # lower bound of one terminal per cluster.
    pos = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [50, 50], [51, 50], [50, 51]], dtype=float)
    part = partition_terminals(pos, 3, (0, 0, 60, 60), method="balanced")
    assert part.sizes().min() >= 1 and part.sizes().max() <= 3
    check_invariants(part, pos, (0, 0, 60, 60))


def test_regions_margin_and_min_half_width(uneven):
    pos = uneven.positions_m
    hw = 25.0
    part = partition_terminals(pos, 3, AREA_M, margin_m=2.0, min_half_width_m=hw)
    check_invariants(part, pos, AREA_M)
    for k in range(3):
        x0, y0, x1, y1 = part.regions_m[k]
        cx, cy = part.centres_m[k]
        p = pos[part.members(k)]
        # at least the half width on each side of the centre, where the area leaves room
        assert cx - x0 >= min(hw, cx - AREA_M[0]) - 1e-9
        assert x1 - cx >= min(hw, AREA_M[2] - cx) - 1e-9
        assert cy - y0 >= min(hw, cy - AREA_M[1]) - 1e-9
        assert y1 - cy >= min(hw, AREA_M[3] - cy) - 1e-9
        # at least the margin around the members, where the area leaves room
        assert x0 <= max(p[:, 0].min() - 2.0, AREA_M[0]) + 1e-9
        assert x1 >= min(p[:, 0].max() + 2.0, AREA_M[2]) - 1e-9


def test_region_clipped_to_area():
    pos = np.array([[1.0, 1.0], [2.0, 1.5], [98.0, 99.0], [99.0, 98.0]])
    part = partition_terminals(pos, 2, (0, 0, 100, 100), margin_m=10.0, min_half_width_m=30.0)
    np.testing.assert_allclose(part.regions_m[0], [0.0, 0.0, 31.5, 31.25])
    np.testing.assert_allclose(part.regions_m[1], [68.5, 68.5, 100.0, 100.0])
    assert part.graph.number_of_edges() == 0


def test_touching_regions_are_neighbours():
    pos = np.array([[10.0, 10.0], [30.0, 10.0]])
    part = partition_terminals(pos, 2, (0, 0, 40, 20), margin_m=10.0)
    assert part.regions_m[0][2] == part.regions_m[1][0] == 20.0
    assert list(part.graph.edges(data="distance_m")) == [(0, 1, 20.0)]


def test_depot_start_grows_regions(uneven):
    pos = uneven.positions_m
    depot = (100.0, 100.0)
    part = partition_terminals(pos, 3, AREA_M, start="depot", depot_m=depot)
    np.testing.assert_array_equal(part.starts_m, np.tile(depot, (3, 1)))
    check_invariants(part, pos, AREA_M)  # includes: start inside its region
    # every region now contains the depot, so all pairs touch
    assert part.graph.number_of_edges() == 3


def test_n_clusters_equal_to_terminals():
    lay = paper_layout("uniform")
    part = partition_terminals(lay.positions_m, 5, lay.area_m, margin_m=0.0)
    np.testing.assert_array_equal(part.sizes(), np.ones(5))
    np.testing.assert_array_equal(part.weights, np.zeros(5))
    check_invariants(part, lay.positions_m, lay.area_m)


def test_partition_is_read_only(uneven):
    part = partition_terminals(uneven.positions_m, 3, AREA_M)
    with pytest.raises(ValueError):
        part.labels[0] = 2
    with pytest.raises(ValueError, match="^k:"):
        part.members(3)


@pytest.mark.parametrize(
    ("kwargs", "arg", "msg"),
    [
        ({"n_clusters": 0}, "n_clusters", ">= 1"),
        ({"n_clusters": 7}, "n_clusters", "7 clusters for 5 terminals"),
        ({"method": "spectral"}, "method", "kmeans"),
        ({"start": "random"}, "start", "depot"),
        ({"positions_m": np.zeros((5, 3))}, "positions_m", "shape"),
        ({"positions_m": np.full((5, 2), np.inf)}, "positions_m", "non-finite"),
        ({"positions_m": np.full((5, 2), 50.0)}, "positions_m", "outside"),
        ({"start": "depot", "depot_m": (99.0, 0.0)}, "depot_m", "outside"),
        ({"margin_m": -1.0}, "margin_m", ">= 0"),
        ({"n_init": 0}, "n_init", ">= 1"),
    ],
)
def test_errors(kwargs, arg, msg):
    args = {
        "positions_m": paper_layout("uniform").positions_m,
        "n_clusters": 2,
        "area_m": (-20.0, -20.0, 20.0, 20.0),
    } | kwargs
    pos, n, area = args.pop("positions_m"), args.pop("n_clusters"), args.pop("area_m")
    with pytest.raises(ValueError, match=f"^{arg}:.*{msg}"):
        partition_terminals(pos, n, area, **args)


def test_duplicate_positions_limit_clusters():
    pos = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    with pytest.raises(ValueError, match="^n_clusters:.*distinct"):
        partition_terminals(pos, 3, (-5, -5, 5, 5))
