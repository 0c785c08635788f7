"""Who serves whom: the k-means partition of terminals into clusters, one UAV per cluster.

The paper (Sec. III, V-A1) proposes dividing a large network "into clusters using algorithms such
as k-means" and applying the single-UAV model to each cluster. :func:`partition_terminals` makes
that partition once per scenario, as data: labels, centres, each UAV's flight region and start,
the per-terminal weights ``w_i`` of the reward term ``R_w`` and a graph of neighbouring clusters.

Clusters are numbered like their UAVs (cluster k is served by ``uav_k``), in increasing order of
centre x, then y, so labels do not depend on k-means' internal numbering.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np

from multiswipt.layout import Area, _check_area, _check_inside, _check_positions

METHODS: tuple[str, ...] = ("kmeans", "balanced")
STARTS: tuple[str, ...] = ("centre", "depot")

_COST_SCALE = 1_000_000  # largest squared distance maps to this integer flow cost
_ZERO_DISTANCE_M = 1e-9  # a cluster whose farthest member is closer than this weighs 0


@dataclass(frozen=True, eq=False)
class Partition:
    """A partition of I terminals into N clusters.

    Attributes:
        labels: ``(I,)`` int64, cluster of each terminal, clusters numbered ``0..N-1``.
        centres_m: ``(N, 2)`` cluster centres: the members' means (for "kmeans", k-means'
            centres up to rounding).
        regions_m: ``(N, 4)`` each cluster's flight region ``(x_min, y_min, x_max, y_max)``.
        starts_m: ``(N, 2)`` each UAV's start, inside its region.
        weights: ``(I,)`` ``w_i`` in ``[0, 1]``: distance of terminal i from its UAV's start over
            the largest such distance in its cluster (0 where that largest distance is below
            1e-9 m).
        graph: nodes ``0..N-1`` (attributes ``size``: int, ``centre``: ``(x, y)`` tuple), an edge
            (attribute ``distance_m`` between centres) between clusters whose regions intersect,
            touching included.

    Arrays are read-only.
    """

    labels: np.ndarray
    centres_m: np.ndarray
    regions_m: np.ndarray
    starts_m: np.ndarray
    weights: np.ndarray
    graph: nx.Graph

    def __post_init__(self) -> None:
        for name in ("labels", "centres_m", "regions_m", "starts_m", "weights"):
            arr = np.array(getattr(self, name), copy=True)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n_clusters(self) -> int:
        """Number of clusters N (= number of UAVs)."""
        return int(self.centres_m.shape[0])

    def members(self, k: int) -> np.ndarray:
        """Indices (int64, increasing) of cluster ``k``'s terminals."""
        if not 0 <= k < self.n_clusters:
            raise ValueError(f"k: cluster {k} out of range 0..{self.n_clusters - 1}")
        return np.flatnonzero(self.labels == k)

    def sizes(self) -> np.ndarray:
        """``(N,)`` int64 number of terminals in each cluster."""
        return np.bincount(self.labels, minlength=self.n_clusters).astype(np.int64)


# --------------------------------------------------------------------------- assignment


def _kmeans(
    pos: np.ndarray, n_clusters: int, seed: int, n_init: int
) -> tuple[np.ndarray, np.ndarray]:
    # Imported here: scikit-learn takes seconds to import, and N = 1 never needs it.
    from sklearn.cluster import KMeans

    km = KMeans(n_clusters=n_clusters, n_init=n_init, random_state=seed).fit(pos)
    return km.labels_.astype(np.int64), np.asarray(km.cluster_centers_, dtype=np.float64)


def _balanced_assignment(pos: np.ndarray, centres: np.ndarray, capacity: int) -> np.ndarray:
    """Min-cost-flow assignment: each terminal to one centre, each centre 1..capacity terminals.

    Network: source -> terminal (capacity 1), terminal -> centre (capacity 1, integer cost =
    squared distance scaled so the largest is ``_COST_SCALE``), centre -> sink (capacity
    ``capacity - 1``). The lower bound of one terminal per centre is a demand of 1 on each centre
    node (the sink's demand shrinks by N to match).
    """
    n_terms, n_cent = pos.shape[0], centres.shape[0]
    d2 = np.sum((pos[:, None, :] - centres[None, :, :]) ** 2, axis=-1)
    top = float(d2.max())
    cost = np.rint(d2 * (_COST_SCALE / top)).astype(np.int64) if top > 0 else np.zeros_like(d2, int)
    g = nx.DiGraph()
    g.add_node("s", demand=-n_terms)
    g.add_node("t", demand=n_terms - n_cent)
    g.add_nodes_from((("c", c) for c in range(n_cent)), demand=1)
    g.add_edges_from((("s", ("i", i)) for i in range(n_terms)), capacity=1, weight=0)
    g.add_edges_from(
        (("i", i), ("c", c), {"capacity": 1, "weight": int(cost[i, c])})
        for i in range(n_terms)
        for c in range(n_cent)
    )
    g.add_edges_from(((("c", c), "t") for c in range(n_cent)), capacity=capacity - 1, weight=0)
    flow = nx.min_cost_flow(g)
    labels = np.empty(n_terms, dtype=np.int64)
    for i in range(n_terms):
        out = flow[("i", i)]
        labels[i] = next(node[1] for node, f in out.items() if f > 0)
    return labels


def _balanced(
    pos: np.ndarray, n_clusters: int, seed: int, n_init: int, max_iter: int
) -> tuple[np.ndarray, np.ndarray]:
    """Size-constrained k-means: start from k-means centres, alternate flow assignment / means."""
    _, centres = _kmeans(pos, n_clusters, seed, n_init)
    capacity = math.ceil(pos.shape[0] / n_clusters)
    labels = _balanced_assignment(pos, centres, capacity)
    for _ in range(max_iter):
        centres = _member_means(pos, labels, n_clusters)
        new = _balanced_assignment(pos, centres, capacity)
        if np.array_equal(new, labels):
            break
        labels = new
    return labels, _member_means(pos, labels, n_clusters)


def _member_means(pos: np.ndarray, labels: np.ndarray, n_clusters: int) -> np.ndarray:
    sums = np.zeros((n_clusters, 2))
    np.add.at(sums, labels, pos)
    return sums / np.bincount(labels, minlength=n_clusters)[:, None]


def _renumber(labels: np.ndarray, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Number clusters by increasing centre x, then y."""
    order = np.lexsort((centres[:, 1], centres[:, 0]))
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return rank[labels].astype(np.int64), centres[order]


# --------------------------------------------------------------------------- regions, graph


def _regions(
    pos: np.ndarray,
    labels: np.ndarray,
    centres: np.ndarray,
    area: Area,
    margin_m: float,
    min_half_width_m: float,
) -> np.ndarray:
    """Members' bounding box grown by the margin, at least the half width around the centre."""
    n = centres.shape[0]
    lo = np.full((n, 2), np.inf)
    hi = np.full((n, 2), -np.inf)
    np.minimum.at(lo, labels, pos)
    np.maximum.at(hi, labels, pos)
    lo = np.minimum(lo - margin_m, centres - min_half_width_m)
    hi = np.maximum(hi + margin_m, centres + min_half_width_m)
    a_lo, a_hi = np.array(area[:2]), np.array(area[2:])
    lo, hi = np.clip(lo, a_lo, a_hi), np.clip(hi, a_lo, a_hi)
    return np.hstack([lo, hi])


def _intersecting(regions: np.ndarray) -> np.ndarray:
    """``(N, N)`` bool: rectangles intersect (touching counts), diagonal False."""
    x0, y0, x1, y1 = (regions[:, j] for j in range(4))
    hit = (
        (x0[:, None] <= x1[None, :])
        & (x0[None, :] <= x1[:, None])
        & (y0[:, None] <= y1[None, :])
        & (y0[None, :] <= y1[:, None])
    )
    np.fill_diagonal(hit, False)
    return hit


def cluster_graph(centres_m: np.ndarray, regions_m: np.ndarray, sizes: np.ndarray) -> nx.Graph:
    """Graph of clusters: an edge (``distance_m`` between centres) where regions intersect."""
    g = nx.Graph()
    for k in range(centres_m.shape[0]):
        g.add_node(k, size=int(sizes[k]), centre=(float(centres_m[k, 0]), float(centres_m[k, 1])))
    a, b = np.nonzero(np.triu(_intersecting(regions_m)))
    dist = np.linalg.norm(centres_m[a] - centres_m[b], axis=1)
    g.add_edges_from(
        (int(i), int(j), {"distance_m": float(d)}) for i, j, d in zip(a, b, dist, strict=True)
    )
    return g


# --------------------------------------------------------------------------- arguments


def _check_terminals(
    positions_m: np.ndarray, n_clusters: int, area_m: Area
) -> tuple[Area, np.ndarray, int]:
    """The area, the ``(I, 2)`` positions inside it and N as an int, or a ``ValueError``.

    A scenario's config already bounds N by the terminal count, but direct callers pass
    raw arguments, and duplicate positions (which cap N) are only seen here.
    """
    area = _check_area(area_m)
    pos = _check_positions(positions_m, "positions_m")
    n_terms = pos.shape[0]
    if n_terms < 1:
        raise ValueError("positions_m: no terminals")
    _check_inside(pos, area, "positions_m")
    if isinstance(n_clusters, bool) or int(n_clusters) != n_clusters:
        raise ValueError(f"n_clusters: must be an integer, got {n_clusters!r}")
    n_clusters = int(n_clusters)
    if n_clusters < 1:
        raise ValueError(f"n_clusters: must be >= 1, got {n_clusters}")
    if n_clusters > n_terms:
        raise ValueError(f"n_clusters: {n_clusters} clusters for {n_terms} terminals")
    n_distinct = np.unique(pos, axis=0).shape[0]
    if n_clusters > n_distinct:
        raise ValueError(
            f"n_clusters: {n_clusters} clusters for {n_distinct} distinct terminal positions"
        )
    return area, pos, n_clusters


def _check_options(
    method: str,
    start: str,
    margin_m: float,
    min_half_width_m: float,
    n_init: int,
    max_balance_iter: int,
    depot_m: Sequence[float],
    uses_depot: bool,
    area: Area,
) -> np.ndarray:
    """The depot as a ``(2,)`` array once every option is valid, or a ``ValueError`` naming it
    (the checks of ``FleetConfig``, for callers that pass raw arguments)."""
    if method not in METHODS:
        raise ValueError(f"method: unknown method {method!r}, valid are {list(METHODS)}")
    if start not in STARTS:
        raise ValueError(f"start: unknown start {start!r}, valid are {list(STARTS)}")
    for name, val in (("margin_m", margin_m), ("min_half_width_m", min_half_width_m)):
        if not (math.isfinite(val) and val >= 0):
            raise ValueError(f"{name}: must be finite and >= 0, got {val!r}")
    if int(n_init) != n_init or n_init < 1:
        raise ValueError(f"n_init: must be an integer >= 1, got {n_init!r}")
    if int(max_balance_iter) != max_balance_iter or max_balance_iter < 0:
        raise ValueError(f"max_balance_iter: must be an integer >= 0, got {max_balance_iter!r}")
    depot = np.asarray(depot_m, dtype=np.float64)
    if uses_depot:
        if depot.shape != (2,) or not np.all(np.isfinite(depot)):
            raise ValueError(f"depot_m: expected 2 finite numbers, got {depot_m!r}")
        _check_inside(depot[None, :], area, "depot_m")
    return depot


# --------------------------------------------------------------------------- steps


def _assign(
    pos: np.ndarray,
    n_clusters: int,
    method: str,
    seed: int,
    n_init: int,
    max_balance_iter: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Labels and centres of the clusters by ``method``, renumbered by centre x, then y."""
    if n_clusters == 1:
        # One cluster holds every terminal whatever the method: no k-means, no scikit-learn import.
        labels = np.zeros(pos.shape[0], dtype=np.int64)
        centres = _member_means(pos, labels, n_clusters)
    elif method == "kmeans":
        labels, _ = _kmeans(pos, n_clusters, int(seed), int(n_init))
        # The members' means: k-means' own centres up to rounding, but exact (a one-terminal
        # cluster's centre is that terminal), so a centre start gives that terminal w = 0.
        centres = _member_means(pos, labels, n_clusters)
    else:
        labels, centres = _balanced(pos, n_clusters, int(seed), int(n_init), int(max_balance_iter))
    return _renumber(labels, centres)


def _regions_and_starts(
    pos: np.ndarray,
    labels: np.ndarray,
    centres: np.ndarray,
    area: Area,
    margin_m: float,
    min_half_width_m: float,
    start: str,
    depot: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Each UAV's flight region ``(N, 4)`` and start ``(N, 2)``, the start inside its region."""
    if centres.shape[0] == 1:
        return np.array([area], dtype=np.float64), depot[None, :].copy()
    regions = _regions(pos, labels, centres, area, float(margin_m), float(min_half_width_m))
    starts = np.tile(depot, (centres.shape[0], 1)) if start == "depot" else centres.copy()
    # A start must lie in its region: grow the region to include it (always the case for a
    # centre start; a depot may need it).
    regions[:, :2] = np.minimum(regions[:, :2], starts)
    regions[:, 2:] = np.maximum(regions[:, 2:], starts)
    return regions, starts


def _start_weights(
    pos: np.ndarray, labels: np.ndarray, starts: np.ndarray, n_clusters: int
) -> np.ndarray:
    """The reward weights ``w_i`` of ``R_w``: each terminal's distance from its UAV's start over
    the largest in its cluster, in [0, 1] (0 across a cluster whose farthest is within 1e-9 m)."""
    dist = np.linalg.norm(pos - starts[labels], axis=1)
    far = np.zeros(n_clusters)
    np.maximum.at(far, labels, dist)
    far_i = far[labels]
    weights = np.divide(dist, far_i, out=np.zeros(pos.shape[0]), where=far_i > _ZERO_DISTANCE_M)
    return np.clip(weights, 0.0, 1.0)


# --------------------------------------------------------------------------- entry point


def partition_terminals(
    positions_m: np.ndarray,
    n_clusters: int,
    area_m: Area,
    *,
    method: str = "kmeans",
    margin_m: float = 5.0,
    min_half_width_m: float = 0.0,
    start: str = "centre",
    depot_m: Sequence[float] = (0.0, 0.0),
    seed: int = 0,
    n_init: int = 10,
    max_balance_iter: int = 10,
) -> Partition:
    """Partition terminals into ``n_clusters`` clusters, one UAV each.

    Args:
        positions_m: ``(I, 2)`` finite terminal positions, all inside ``area_m``.
        n_clusters: N, ``1 <= N <= I`` (and at most the number of distinct positions).
        area_m: ``(x_min_m, y_min_m, x_max_m, y_max_m)``; regions are clipped to it.
        method: ``"kmeans"``: scikit-learn ``KMeans(n_clusters, n_init, random_state=seed)``.
            ``"balanced"``: no cluster larger than ``ceil(I/N)`` and none empty, by min-cost-flow
            assignment to the k-means centres, then alternating member means and reassignment
            (at most ``max_balance_iter`` times) like constrained k-means.
        margin_m: a region is its members' bounding box grown by this on each side ...
        min_half_width_m: ... and reaches at least this far on each side of the centre (pass the
            beam's ground radius ``H tan(beta)``); then clipped to the area.
        start: ``"centre"``: each UAV starts at its cluster centre. ``"depot"``: every UAV starts
            at ``depot_m``; a region that does not contain the depot is grown to include it.
        depot_m: the shared depot, inside ``area_m``.
        seed: k-means seed.
        n_init: k-means restarts.
        max_balance_iter: refinement rounds for ``"balanced"``.

    With N = 1 (the paper's setting) the region is the whole area and the start is ``depot_m``
    (default the origin), whatever ``start`` says. Weights are computed from each cluster's start.

    Raises:
        ValueError: one line naming the bad argument.
    """
    area, pos, n_clusters = _check_terminals(positions_m, n_clusters, area_m)
    depot = _check_options(
        method,
        start,
        margin_m,
        min_half_width_m,
        n_init,
        max_balance_iter,
        depot_m,
        start == "depot" or n_clusters == 1,
        area,
    )
    labels, centres = _assign(pos, n_clusters, method, seed, n_init, max_balance_iter)
    regions, starts = _regions_and_starts(
        pos, labels, centres, area, margin_m, min_half_width_m, start, depot
    )
    sizes = np.bincount(labels, minlength=n_clusters)
    return Partition(
        labels=labels,
        centres_m=centres,
        regions_m=regions,
        starts_m=starts,
        weights=_start_weights(pos, labels, starts, n_clusters),
        graph=cluster_graph(centres, regions, sizes),
    )
