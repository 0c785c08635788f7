"""Where the ground terminals are: Poisson-disk sampling, the paper's three layouts, blob layouts.

Every function here is pure and reproducible: randomness comes only from the ``rng`` argument
(a ``np.random.Generator`` or an int seed, turned into one with ``np.random.default_rng``).
Distances are in metres; an area is ``(x_min_m, y_min_m, x_max_m, y_max_m)``.

The paper (Sec. V-A1) places 5 terminals in a 40 m x 40 m area ``[-20, 20]^2`` by Poisson-disk
sampling, the UAV starting at the origin, and shows three layouts ("seed 1" uniform, "seed 3"
clustered, "seed 5" asymmetric). Its RNG cannot be reproduced, so :func:`paper_layout` builds
three named layouts with those shapes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

Area = tuple[float, float, float, float]
"""A rectangle ``(x_min_m, y_min_m, x_max_m, y_max_m)``."""

PAPER_AREA_M: Area = (-20.0, -20.0, 20.0, 20.0)
"""The paper's 40 m x 40 m area, centred on the UAV's start (the origin)."""

PAPER_N_TERMINALS = 5
PAPER_LAYOUT_NAMES: tuple[str, ...] = ("uniform", "clustered", "asymmetric")

# Shape parameters of the paper layouts (metres).
_UNIFORM_SPACING_M = 12.0  # min pairwise spacing of the "uniform" layout
_UNIFORM_INSET_M = 2.0  # keep "uniform" terminals this far inside the area's edge
_CLUSTER_HALF_SIDE_M = 3.0  # the tight group lies in a square of half side this around its centre
_CLUSTER_SPACING_M = 1.5  # min spacing inside the tight group
_OUTLIER_DISTANCE_M = 25.0  # the outlier is at least this far from the group's centre
_ASYM_BOX_M = (6.0, 19.0)  # "asymmetric" terminals lie in [6, 19]^2, rotated into one quadrant
_ASYM_SPACING_M = 4.0
_ASYM_MIN_CENTROID_M = 12.0  # centroid at least this far from the origin
_MAX_TRIES = 200


@dataclass(frozen=True, eq=False)
class Layout:
    """Terminal positions over an area.

    Attributes:
        name: what made the layout ("uniform", "clustered", "asymmetric", "blobs", "explicit").
        positions_m: ``(I, 2)`` float64 ground positions (read-only).
        area_m: the area ``(x_min_m, y_min_m, x_max_m, y_max_m)`` every position lies in.
    """

    name: str
    positions_m: np.ndarray
    area_m: Area

    def __post_init__(self) -> None:
        area = _check_area(self.area_m)
        pos = _check_positions(self.positions_m, "positions_m")
        _check_inside(pos, area, "positions_m")
        pos = pos.copy()
        pos.setflags(write=False)
        object.__setattr__(self, "positions_m", pos)
        object.__setattr__(self, "area_m", area)

    @property
    def n_terminals(self) -> int:
        """Number of terminals I."""
        return int(self.positions_m.shape[0])


# --------------------------------------------------------------------------- validation helpers


def _check_area(area_m: Sequence[float]) -> Area:
    try:
        vals = tuple(float(v) for v in area_m)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"area_m: expected 4 numbers (x_min, y_min, x_max, y_max), got {area_m!r}"
        ) from exc
    if len(vals) != 4 or not all(math.isfinite(v) for v in vals):
        raise ValueError(
            f"area_m: expected 4 finite numbers (x_min, y_min, x_max, y_max), got {area_m!r}"
        )
    x0, y0, x1, y1 = vals
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"area_m: need x_max > x_min and y_max > y_min, got {vals}")
    return (x0, y0, x1, y1)


def _check_positions(coords_m: object, arg: str) -> np.ndarray:
    try:
        pos = np.asarray(coords_m, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{arg}: not a numeric array") from exc
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"{arg}: expected shape (I, 2), got {pos.shape}")
    if not np.all(np.isfinite(pos)):
        raise ValueError(f"{arg}: contains non-finite values")
    return pos


def _check_inside(pos: np.ndarray, area: Area, arg: str) -> None:
    x0, y0, x1, y1 = area
    outside = (pos[:, 0] < x0) | (pos[:, 0] > x1) | (pos[:, 1] < y0) | (pos[:, 1] > y1)
    if np.any(outside):
        i = int(np.flatnonzero(outside)[0])
        raise ValueError(f"{arg}: point {i} at {tuple(pos[i])} lies outside area {area}")


def _as_rng(rng: np.random.Generator | int) -> np.random.Generator:
    return np.random.default_rng(rng)


# --------------------------------------------------------------------------- Poisson-disk


class _DiskGrid:
    """The points placed so far and Bridson's background grid over them.

    Cells have side ``r / sqrt(2)``, so a cell holds at most one point and every point closer than
    r to a candidate lies in the 5x5 cells around the candidate's. The grid is padded by 2 cells
    each side so that lookup never leaves the array.
    """

    def __init__(self, area: Area, r: float) -> None:
        self.area = area
        x0, y0, x1, y1 = area
        self.r2 = r * r
        self.cell = r / math.sqrt(2.0)
        self.nx_cells = max(1, int(math.ceil((x1 - x0) / self.cell)))
        self.ny_cells = max(1, int(math.ceil((y1 - y0) / self.cell)))
        self.grid = np.full((self.nx_cells + 4, self.ny_cells + 4), -1, dtype=np.int64)
        #: one point per cell at most, so the cell count bounds the points
        self.capacity = self.nx_cells * self.ny_cells
        self.pts = np.empty((self.capacity, 2), dtype=np.float64)
        self.n = 0
        offs = np.arange(-2, 3)
        dgx, dgy = np.meshgrid(offs, offs, indexing="ij")
        self._dgx, self._dgy = dgx.ravel(), dgy.ravel()

    def cell_of(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Padded grid indices of the cells of points ``p`` (..., 2) in the area."""
        x0, y0 = self.area[:2]
        cx = np.minimum(((p[..., 0] - x0) / self.cell).astype(np.int64), self.nx_cells - 1) + 2
        cy = np.minimum(((p[..., 1] - y0) / self.cell).astype(np.int64), self.ny_cells - 1) + 2
        return cx, cy

    def add(self, p: np.ndarray) -> int:
        """Place point ``p`` (2,); returns its index."""
        self.pts[self.n] = p
        gx, gy = self.cell_of(p)
        self.grid[gx, gy] = self.n
        self.n += 1
        return self.n - 1

    def acceptable(self, cand: np.ndarray, centre: np.ndarray) -> np.ndarray:
        """``(k,)`` bool: candidates ``cand`` (k, 2) inside the area and at least r from every
        point placed (``centre``, the proposing point, stands in for those outside)."""
        x0, y0, x1, y1 = self.area
        inside = (cand[:, 0] >= x0) & (cand[:, 0] <= x1) & (cand[:, 1] >= y0) & (cand[:, 1] <= y1)
        ok = inside.copy()
        if np.any(inside):
            ccx, ccy = self.cell_of(np.where(inside[:, None], cand, centre))
            # (k, 25) point indices or -1
            neigh = self.grid[ccx[:, None] + self._dgx, ccy[:, None] + self._dgy]
            has = neigh >= 0
            d2 = np.sum((self.pts[np.where(has, neigh, 0)] - cand[:, None, :]) ** 2, axis=-1)
            ok &= ~np.any(has & (d2 < self.r2), axis=1)
        return ok


def poisson_disk_m(
    area_m: Area,
    min_spacing_m: float,
    rng: np.random.Generator | int,
    n_points: int | None = None,
    k: int = 30,
) -> np.ndarray:
    """Poisson-disk sample of an area by Bridson's algorithm (SIGGRAPH 2007 sketch).

    A background grid of cell side ``min_spacing_m / sqrt(2)`` holds at most one point per cell.
    The first point is uniform in the area; then, while points are active, a random active point
    proposes ``k`` candidates uniform (by area) in the annulus ``[r, 2r]`` around it; the first
    candidate inside the area and at least ``r`` from every point is accepted and becomes active;
    a point whose ``k`` candidates all fail is retired.

    Args:
        area_m: ``(x_min_m, y_min_m, x_max_m, y_max_m)``; points lie in the closed rectangle.
        min_spacing_m: r, the minimum distance between any two points (> 0).
        rng: generator or int seed.
        n_points: ``None`` returns every point; an int returns the first ``n_points`` in
            generation order (which lie near each other, growing out from the first point).
        k: candidates per active point before it is retired (>= 1).

    Returns:
        ``(M, 2)`` float64 positions, in generation order.

    Raises:
        ValueError: bad arguments, or ``n_points`` more than the sampling placed at that spacing.
    """
    x0, y0, x1, y1 = area = _check_area(area_m)
    r = float(min_spacing_m)
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"min_spacing_m: must be a positive finite number, got {min_spacing_m!r}")
    if int(k) != k or k < 1:
        raise ValueError(f"k: must be an integer >= 1, got {k!r}")
    if n_points is not None and (int(n_points) != n_points or n_points < 0):
        raise ValueError(f"n_points: must be a non-negative integer or None, got {n_points!r}")
    k = int(k)
    gen = _as_rng(rng)
    if n_points == 0:
        return np.empty((0, 2), dtype=np.float64)

    disk = _DiskGrid(area, r)
    disk.add(np.array([gen.uniform(x0, x1), gen.uniform(y0, y1)]))
    active = [0]
    target = disk.capacity if n_points is None else int(n_points)
    while active and disk.n < target:
        j = int(gen.integers(len(active)))
        centre = disk.pts[active[j]]
        # Uniform by area in the annulus [r, 2r]: radius^2 uniform in [r^2, 4 r^2].
        rad = np.sqrt(gen.uniform(disk.r2, 4.0 * disk.r2, size=k))
        ang = gen.uniform(0.0, 2.0 * math.pi, size=k)
        cand = centre + np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
        ok = disk.acceptable(cand, centre)
        if np.any(ok):
            active.append(disk.add(cand[int(np.argmax(ok))]))
        else:
            active[j] = active[-1]
            active.pop()

    if n_points is not None and disk.n < n_points:
        raise ValueError(
            f"n_points: only {disk.n} points fit in area {(x0, y0, x1, y1)} at min_spacing_m={r}, "
            f"asked for {n_points}"
        )
    return disk.pts[: disk.n].copy()


# --------------------------------------------------------------------------- paper layouts


def _rotate_quadrant(p: np.ndarray, quadrant: int) -> np.ndarray:
    """Rotate points by ``quadrant * 90`` degrees about the origin."""
    c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][quadrant]
    return np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]], axis=1)


def _paper_uniform(rng: np.random.Generator) -> np.ndarray:
    x0, y0, x1, y1 = PAPER_AREA_M
    inner = (
        x0 + _UNIFORM_INSET_M,
        y0 + _UNIFORM_INSET_M,
        x1 - _UNIFORM_INSET_M,
        y1 - _UNIFORM_INSET_M,
    )
    for _ in range(_MAX_TRIES):
        pts = poisson_disk_m(inner, _UNIFORM_SPACING_M, rng)
        if len(pts) >= PAPER_N_TERMINALS:
            idx = np.sort(rng.choice(len(pts), size=PAPER_N_TERMINALS, replace=False))
            return pts[idx]
    raise RuntimeError("paper_layout: could not place the uniform layout")  # pragma: no cover


def _paper_clustered(rng: np.random.Generator) -> np.ndarray:
    x0, y0, x1, y1 = PAPER_AREA_M
    h = _CLUSTER_HALF_SIDE_M
    n_group = PAPER_N_TERMINALS - 1
    for _ in range(_MAX_TRIES):
        # The group sits in one quadrant's outer part, so the outlier has room across the area.
        quadrant = int(rng.integers(4))
        centre = _rotate_quadrant(rng.uniform(6.0, 20.0 - h, size=(1, 2)), quadrant)[0]
        box = (centre[0] - h, centre[1] - h, centre[0] + h, centre[1] + h)
        group = poisson_disk_m(box, _CLUSTER_SPACING_M, rng)
        if len(group) < n_group:
            continue
        group = group[np.sort(rng.choice(len(group), size=n_group, replace=False))]
        gc = group.mean(axis=0)
        cand = rng.uniform((x0, y0), (x1, y1), size=(256, 2))
        far = np.linalg.norm(cand - gc, axis=1) >= _OUTLIER_DISTANCE_M
        if np.any(far):
            outlier = cand[int(np.argmax(far))]
            return np.vstack([group, outlier])
    raise RuntimeError("paper_layout: could not place the clustered layout")  # pragma: no cover


def _paper_asymmetric(rng: np.random.Generator) -> np.ndarray:
    lo, hi = _ASYM_BOX_M
    for _ in range(_MAX_TRIES):
        quadrant = int(rng.integers(4))
        pts = poisson_disk_m((lo, lo, hi, hi), _ASYM_SPACING_M, rng)
        if len(pts) < PAPER_N_TERMINALS:
            continue
        pts = pts[np.sort(rng.choice(len(pts), size=PAPER_N_TERMINALS, replace=False))]
        if np.linalg.norm(pts.mean(axis=0)) >= _ASYM_MIN_CENTROID_M:
            return _rotate_quadrant(pts, quadrant)
    raise RuntimeError("paper_layout: could not place the asymmetric layout")  # pragma: no cover


_PAPER_BUILDERS = {
    "uniform": _paper_uniform,
    "clustered": _paper_clustered,
    "asymmetric": _paper_asymmetric,
}


def paper_layout(name: str, seed: int = 0) -> Layout:
    """One of the paper's three 40 m x 40 m layouts of 5 terminals (area ``[-20, 20]^2``).

    The UAV starts at the origin. Shapes, which hold for every seed:

    - ``"uniform"``: Poisson-disk with spacing 12 m over the area inset by 2 m, 5 of its points
      chosen at random (min pairwise spacing >= 12 m).
    - ``"clustered"``: a tight group of 4 (Poisson-disk, spacing 1.5 m, in a 6 m x 6 m square in
      the outer part of a quadrant) plus one outlier >= 25 m from the group's centroid.
    - ``"asymmetric"``: 5 terminals (Poisson-disk, spacing 4 m) in ``[6, 19]^2`` rotated into one
      quadrant, centroid >= 12 m from the origin.

    Args:
        name: ``"uniform"``, ``"clustered"`` or ``"asymmetric"``.
        seed: layout seed; the default 0 gives the canonical preset.

    Raises:
        ValueError: unknown name.
    """
    if name not in _PAPER_BUILDERS:
        raise ValueError(
            f"name: unknown paper layout {name!r}, valid names are {list(PAPER_LAYOUT_NAMES)}"
        )
    # Each name gets its own stream, so one layout's seed does not shadow another's.
    rng = np.random.default_rng([int(seed), PAPER_LAYOUT_NAMES.index(name)])
    return Layout(name=name, positions_m=_PAPER_BUILDERS[name](rng), area_m=PAPER_AREA_M)


# --------------------------------------------------------------------------- blobs and explicit


def _blob_centres(area: Area, n_blobs: int, inset_m: float, rng: np.random.Generator) -> np.ndarray:
    """``n_blobs`` centres well apart: Poisson-disk with the largest spacing that fits them."""
    x0, y0, x1, y1 = area
    inset = min(inset_m, 0.25 * (x1 - x0), 0.25 * (y1 - y0))
    inner = (x0 + inset, y0 + inset, x1 - inset, y1 - inset)
    # Random sequential packing places about 0.7 A / r^2 points: start a little above n_blobs.
    spacing = math.sqrt((inner[2] - inner[0]) * (inner[3] - inner[1]) / (1.5 * n_blobs))
    for _ in range(_MAX_TRIES):
        pts = poisson_disk_m(inner, spacing, rng)
        if len(pts) >= n_blobs:
            return pts[np.sort(rng.choice(len(pts), size=n_blobs, replace=False))]
        spacing *= 0.85
    raise RuntimeError("gaussian_blobs_layout: could not place blob centres")  # pragma: no cover


def _check_blob_args(
    blob_counts: Sequence[int],
    blob_std_m: float | Sequence[float],
    n_background: int,
    min_spacing_m: float,
) -> tuple[np.ndarray, np.ndarray, int, float]:
    """Blob sizes (int64) and stds (one per blob), the background count and the minimum spacing
    of ``gaussian_blobs_layout``, or a ``ValueError`` naming the bad argument."""
    counts = np.asarray(blob_counts)
    if counts.ndim != 1 or (counts.size and not np.issubdtype(counts.dtype, np.integer)):
        raise ValueError(f"blob_counts: expected a sequence of integers, got {blob_counts!r}")
    counts = counts.astype(np.int64)
    if np.any(counts < 0):
        raise ValueError(f"blob_counts: counts must be >= 0, got {counts.tolist()}")
    n_blobs = int(counts.size)
    stds = np.asarray(blob_std_m, dtype=np.float64)
    if stds.ndim == 0:
        stds = np.full(n_blobs, float(stds))
    if stds.shape != (n_blobs,):
        raise ValueError(f"blob_std_m: expected one value or {n_blobs} values, got {stds.shape[0]}")
    if not np.all(np.isfinite(stds)) or np.any(stds < 0):
        raise ValueError(f"blob_std_m: must be finite and >= 0, got {stds.tolist()}")
    if int(n_background) != n_background or n_background < 0:
        raise ValueError(f"n_background: must be an integer >= 0, got {n_background!r}")
    n_background = int(n_background)
    if int(counts.sum()) + n_background < 1:
        raise ValueError("blob_counts: no terminals (all counts and n_background are 0)")
    spacing = float(min_spacing_m)
    if not (math.isfinite(spacing) and spacing >= 0):
        raise ValueError(f"min_spacing_m: must be finite and >= 0, got {min_spacing_m!r}")
    return counts, stds, n_background, spacing


def _spaced_groups(
    area: Area,
    groups: list[tuple[np.ndarray | None, float, int]],
    spacing: float,
    gen: np.random.Generator,
) -> np.ndarray:
    """The points of ``groups`` (centre, std, count; a ``None`` centre is uniform over the area)
    with no two closer than ``spacing``: rejection sampling, each group in batches."""
    lo, hi = np.array(area[:2]), np.array(area[2:])
    taken = np.empty((sum(count for _, _, count in groups), 2), dtype=np.float64)
    n_have = 0
    s2 = spacing * spacing
    for centre, std, count in groups:
        goal = n_have + count
        for _ in range(_MAX_TRIES):
            if n_have >= goal:
                break
            batch = max(8, 2 * (goal - n_have))
            if centre is None:
                cand = gen.uniform(lo, hi, size=(batch, 2))
            else:
                cand = np.clip(centre + std * gen.standard_normal((batch, 2)), lo, hi)
            for c in cand:  # sequential rejection: each accepted point constrains the next
                if n_have and np.min(np.sum((taken[:n_have] - c) ** 2, axis=1)) < s2:
                    continue
                taken[n_have] = c
                n_have += 1
                if n_have >= goal:
                    break
        if n_have < goal:
            raise ValueError(
                f"min_spacing_m: cannot place {count} points of a group at spacing {spacing} m "
                f"(placed {count - (goal - n_have)})"
            )
    return taken


def gaussian_blobs_layout(
    area_m: Area,
    blob_counts: Sequence[int],
    blob_std_m: float | Sequence[float],
    n_background: int,
    rng: np.random.Generator | int,
    blob_centres_m: np.ndarray | None = None,
    min_spacing_m: float = 0.0,
) -> Layout:
    """Uneven groups of terminals for large areas: Gaussian blobs plus uniform background.

    Blob b has ``blob_counts[b]`` points drawn from a normal of std ``blob_std_m`` (one value or
    one per blob) around its centre, clipped into the area. Centres, unless given, are a
    Poisson-disk sample (the largest spacing that fits them) of the area inset by twice the
    largest std (at most a quarter of a side), so blobs are well apart. Then ``n_background``
    points uniform over the area. With ``min_spacing_m > 0`` a point closer than that to an
    earlier one is rejected and redrawn.

    Positions are ordered blob 0, blob 1, ..., then background.

    Raises:
        ValueError: bad arguments, or the points cannot be placed at ``min_spacing_m``.
    """
    area = _check_area(area_m)
    counts, stds, n_background, spacing = _check_blob_args(
        blob_counts, blob_std_m, n_background, min_spacing_m
    )
    n_blobs = int(counts.size)
    gen = _as_rng(rng)

    if blob_centres_m is None:
        inset = 2.0 * float(stds.max()) if n_blobs else 0.0
        centres = _blob_centres(area, n_blobs, inset, gen) if n_blobs else np.empty((0, 2))
    else:
        centres = _check_positions(blob_centres_m, "blob_centres_m")
        if centres.shape[0] != n_blobs:
            raise ValueError(f"blob_centres_m: {centres.shape[0]} centres for {n_blobs} blobs")
        _check_inside(centres, area, "blob_centres_m")

    if spacing > 0.0:
        groups = [(centres[b], float(stds[b]), int(counts[b])) for b in range(n_blobs)]
        groups.append((None, 0.0, n_background))
        taken = _spaced_groups(area, groups, spacing, gen)
        return Layout(name="blobs", positions_m=taken, area_m=area)
    lo, hi = np.array(area[:2]), np.array(area[2:])
    parts: list[np.ndarray] = []
    for b in range(n_blobs):
        draw = centres[b] + stds[b] * gen.standard_normal((int(counts[b]), 2))
        parts.append(np.clip(draw, lo, hi))
    parts.append(gen.uniform(lo, hi, size=(n_background, 2)))
    return Layout(name="blobs", positions_m=np.vstack(parts), area_m=area)


def explicit_layout(coords_m: object, area_m: Area | None = None) -> Layout:
    """A layout from given coordinates.

    Args:
        coords_m: ``(I, 2)`` finite positions, I >= 1.
        area_m: the area; every point must lie inside it. ``None``: the points' bounding box grown
            on each side by 10 % of its extent (at least 1 m, so one point or a line has room).

    Raises:
        ValueError: wrong shape, non-finite values, no points, or a point outside ``area_m``.
    """
    pos = _check_positions(coords_m, "coords_m")
    if pos.shape[0] < 1:
        raise ValueError("coords_m: no terminals")
    if area_m is None:
        lo, hi = pos.min(axis=0), pos.max(axis=0)
        pad = np.maximum(0.1 * (hi - lo), 1.0)
        area: Area = (
            float(lo[0] - pad[0]),
            float(lo[1] - pad[1]),
            float(hi[0] + pad[0]),
            float(hi[1] + pad[1]),
        )
    else:
        area = _check_area(area_m)
        _check_inside(pos, area, "coords_m")
    return Layout(name="explicit", positions_m=pos, area_m=area)


# --------------------------------------------------------------------------- batteries


def initial_batteries_j(
    n_terminals: int,
    battery_max_j: float,
    rng: np.random.Generator | int,
    low_fraction: float = 0.25,
    high_fraction: float = 0.75,
) -> np.ndarray:
    """Initial terminal energies, uniform in ``[low_fraction, high_fraction] * battery_max_j``.

    The paper gives no initial energy; the project default is ``U[0.25, 0.75] E_max``, drawn from
    the layout seed.

    Returns:
        ``(n_terminals,)`` float64 energies in joules.
    """
    if int(n_terminals) != n_terminals or n_terminals < 0:
        raise ValueError(f"n_terminals: must be an integer >= 0, got {n_terminals!r}")
    e_max = float(battery_max_j)
    if not (math.isfinite(e_max) and e_max > 0):
        raise ValueError(f"battery_max_j: must be a positive finite number, got {battery_max_j!r}")
    if not (0.0 <= low_fraction <= high_fraction <= 1.0):
        raise ValueError(
            f"low_fraction: need 0 <= low_fraction <= high_fraction <= 1, got "
            f"{low_fraction} and {high_fraction}"
        )
    gen = _as_rng(rng)
    return gen.uniform(low_fraction * e_max, high_fraction * e_max, size=int(n_terminals))
