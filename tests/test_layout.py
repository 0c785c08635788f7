"""Tests for multiswipt.layout: Poisson-disk sampling, paper layouts, blobs, batteries."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from multiswipt.layout import (
    PAPER_AREA_M,
    PAPER_LAYOUT_NAMES,
    Layout,
    explicit_layout,
    gaussian_blobs_layout,
    initial_batteries_j,
    paper_layout,
    poisson_disk_m,
)

AREA = (-20.0, -20.0, 20.0, 20.0)


def min_pairwise_m(p: np.ndarray) -> float:
    if len(p) < 2:
        return np.inf
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    return float(d[np.triu_indices(len(p), 1)].min())


def inside(p: np.ndarray, area) -> bool:
    x0, y0, x1, y1 = area
    return bool(np.all((p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)))


# --------------------------------------------------------------------------- Poisson-disk


def test_poisson_disk_spacing_area_and_fill():
    p = poisson_disk_m(AREA, 5.0, np.random.default_rng(0))
    assert p.dtype == np.float64 and p.ndim == 2 and p.shape[1] == 2
    assert min_pairwise_m(p) >= 5.0
    assert inside(p, AREA)
    # A maximal 5 m packing of 40 m x 40 m holds about 0.7 * 1600 / 25 = 45 points.
    assert len(p) >= 35


def test_poisson_disk_reproducible_and_seed_dependent():
    a = poisson_disk_m(AREA, 4.0, np.random.default_rng(7))
    b = poisson_disk_m(AREA, 4.0, np.random.default_rng(7))
    c = poisson_disk_m(AREA, 4.0, np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, poisson_disk_m(AREA, 4.0, 7))  # int seed works too
    assert a.shape != c.shape or not np.allclose(a, c)


def test_poisson_disk_n_points_is_prefix_of_generation_order():
    full = poisson_disk_m(AREA, 5.0, 3)
    first = poisson_disk_m(AREA, 5.0, 3, n_points=6)
    np.testing.assert_array_equal(first, full[:6])
    assert poisson_disk_m(AREA, 5.0, 3, n_points=0).shape == (0, 2)


def test_poisson_disk_too_many_points():
    with pytest.raises(ValueError, match="n_points"):
        poisson_disk_m((0, 0, 10, 10), 5.0, 0, n_points=50)


@pytest.mark.parametrize(
    ("kwargs", "arg"),
    [
        ({"min_spacing_m": 0.0}, "min_spacing_m"),
        ({"min_spacing_m": -1.0}, "min_spacing_m"),
        ({"k": 0}, "k"),
        ({"area_m": (0, 0, 0, 10)}, "area_m"),
        ({"area_m": (0, 0, 10)}, "area_m"),
        ({"n_points": -1}, "n_points"),
    ],
)
def test_poisson_disk_errors(kwargs, arg):
    args = {"area_m": AREA, "min_spacing_m": 3.0, "rng": 0} | kwargs
    with pytest.raises(ValueError, match=f"^{arg}:"):
        poisson_disk_m(**args)


@settings(max_examples=25, deadline=None)
@given(
    w=st.floats(1.0, 60.0),
    h=st.floats(1.0, 60.0),
    r=st.floats(0.8, 15.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_poisson_disk_spacing_property(w, h, r, seed):
    area = (-w / 2, 10.0, w / 2, 10.0 + h)
    p = poisson_disk_m(area, r, np.random.default_rng(seed), k=10)
    assert len(p) >= 1
    assert inside(p, area)
    assert min_pairwise_m(p) >= r * (1 - 1e-12)


# --------------------------------------------------------------------------- paper layouts


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("name", PAPER_LAYOUT_NAMES)
def test_paper_layouts_five_terminals_in_area(name, seed):
    lay = paper_layout(name, seed)
    assert isinstance(lay, Layout)
    assert lay.name == name
    assert lay.area_m == PAPER_AREA_M == AREA
    assert lay.positions_m.shape == (5, 2)
    assert inside(lay.positions_m, AREA)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_paper_uniform_spread(seed):
    p = paper_layout("uniform", seed).positions_m
    assert min_pairwise_m(p) >= 8.0


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_paper_clustered_group_and_outlier(seed):
    p = paper_layout("clustered", seed).positions_m
    # Some terminal is the outlier; the other four lie within a few metres of their centroid.
    found = False
    for out in range(5):
        group = np.delete(p, out, axis=0)
        gc = group.mean(axis=0)
        tight = np.linalg.norm(group - gc, axis=1).max() <= 5.0
        far = np.linalg.norm(group - p[out], axis=1).min() >= 20.0
        found |= bool(tight and far)
    assert found


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_paper_asymmetric_centroid_far_from_origin(seed):
    p = paper_layout("asymmetric", seed).positions_m
    assert np.linalg.norm(p.mean(axis=0)) >= 10.0
    # all in one quadrant
    signs = np.sign(p)
    assert np.all(signs == signs[0])


def test_paper_layout_deterministic_and_seeded():
    for name in PAPER_LAYOUT_NAMES:
        np.testing.assert_array_equal(
            paper_layout(name).positions_m, paper_layout(name, 0).positions_m
        )
        assert not np.allclose(paper_layout(name, 0).positions_m, paper_layout(name, 1).positions_m)


def test_paper_layout_unknown_name():
    with pytest.raises(ValueError, match="uniform.*clustered.*asymmetric"):
        paper_layout("spiral")


def test_layout_positions_read_only():
    lay = paper_layout("uniform")
    with pytest.raises(ValueError):
        lay.positions_m[0, 0] = 1.0


# --------------------------------------------------------------------------- blobs


def test_blobs_counts_area_and_reproducible():
    area = (0.0, 0.0, 300.0, 200.0)
    lay = gaussian_blobs_layout(area, [30, 8, 2], [10.0, 5.0, 3.0], 5, np.random.default_rng(1))
    assert lay.name == "blobs"
    assert lay.positions_m.shape == (45, 2)
    assert lay.area_m == area
    assert inside(lay.positions_m, area)
    again = gaussian_blobs_layout(area, [30, 8, 2], [10.0, 5.0, 3.0], 5, np.random.default_rng(1))
    np.testing.assert_array_equal(lay.positions_m, again.positions_m)


def test_blobs_given_centres_and_clipping():
    area = (0.0, 0.0, 100.0, 100.0)
    centres = np.array([[2.0, 2.0], [80.0, 50.0]])
    lay = gaussian_blobs_layout(area, [40, 10], 6.0, 0, 0, blob_centres_m=centres)
    assert inside(lay.positions_m, area)  # blob 0 at the corner is clipped in
    np.testing.assert_allclose(lay.positions_m[:40].mean(axis=0), [3.5, 3.5], atol=3.0)
    np.testing.assert_allclose(lay.positions_m[40:].mean(axis=0), [80.0, 50.0], atol=5.0)


def test_blobs_min_spacing():
    area = (0.0, 0.0, 200.0, 200.0)
    lay = gaussian_blobs_layout(area, [25, 10], 6.0, 10, 3, min_spacing_m=2.0)
    assert lay.positions_m.shape == (45, 2)
    assert min_pairwise_m(lay.positions_m) >= 2.0


def test_blobs_errors():
    area = (0.0, 0.0, 100.0, 100.0)
    with pytest.raises(ValueError, match="^blob_std_m:"):
        gaussian_blobs_layout(area, [3, 3], [1.0, 2.0, 3.0], 0, 0)
    with pytest.raises(ValueError, match="^blob_counts:"):
        gaussian_blobs_layout(area, [3, -1], 1.0, 0, 0)
    with pytest.raises(ValueError, match="^blob_centres_m:"):
        gaussian_blobs_layout(area, [3], 1.0, 0, 0, blob_centres_m=np.array([[500.0, 0.0]]))
    with pytest.raises(ValueError, match="^min_spacing_m:"):
        gaussian_blobs_layout((0, 0, 10, 10), [50], 1.0, 0, 0, min_spacing_m=3.0)


# --------------------------------------------------------------------------- explicit


def test_explicit_layout_default_area():
    lay = explicit_layout([[0.0, 0.0], [10.0, 20.0]])
    assert lay.name == "explicit"
    assert lay.area_m == pytest.approx((-1.0, -2.0, 11.0, 22.0))
    assert lay.positions_m.dtype == np.float64
    assert explicit_layout([[3.0, 4.0]]).area_m == pytest.approx((2.0, 3.0, 4.0, 5.0))


def test_explicit_layout_errors():
    with pytest.raises(ValueError, match="^coords_m:.*shape"):
        explicit_layout([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="^coords_m:.*non-finite"):
        explicit_layout([[0.0, np.nan]])
    with pytest.raises(ValueError, match="^coords_m:.*outside"):
        explicit_layout([[0.0, 0.0], [30.0, 0.0]], AREA)
    with pytest.raises(ValueError, match="^coords_m:"):
        explicit_layout(np.empty((0, 2)))
    with pytest.raises(ValueError, match="^area_m:"):
        explicit_layout([[0.0, 0.0]], (1.0, 1.0, -1.0, 2.0))


# --------------------------------------------------------------------------- batteries


def test_initial_batteries_range_and_reproducible():
    e_max = 800e-6
    e = initial_batteries_j(1000, e_max, np.random.default_rng(5))
    assert e.shape == (1000,)
    assert np.all(e >= 0.25 * e_max) and np.all(e <= 0.75 * e_max)
    assert e.min() < 0.3 * e_max and e.max() > 0.7 * e_max
    np.testing.assert_array_equal(e, initial_batteries_j(1000, e_max, 5))
    assert not np.allclose(e, initial_batteries_j(1000, e_max, 6))
    f = initial_batteries_j(10, 1.0, 0, low_fraction=0.5, high_fraction=0.5)
    np.testing.assert_array_equal(f, np.full(10, 0.5))


def test_initial_batteries_errors():
    with pytest.raises(ValueError, match="^battery_max_j:"):
        initial_batteries_j(5, 0.0, 0)
    with pytest.raises(ValueError, match="^low_fraction:"):
        initial_batteries_j(5, 1.0, 0, low_fraction=0.8, high_fraction=0.2)
    with pytest.raises(ValueError, match="^n_terminals:"):
        initial_batteries_j(-1, 1.0, 0)
