"""From a scenario to its network: terminal layout, initial batteries, partition and world."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multiswipt.clustering import Partition, partition_terminals
from multiswipt.config import Scenario, ScenarioError
from multiswipt.layout import (
    Layout,
    explicit_layout,
    gaussian_blobs_layout,
    initial_batteries_j,
    paper_layout,
    poisson_disk_m,
)
from multiswipt.world import World


@dataclass(frozen=True)
class Network:
    """A scenario's terminals and who serves whom, made once per scenario."""

    layout: Layout
    partition: Partition
    initial_battery_j: np.ndarray  # (I,)

    @property
    def n_uavs(self) -> int:
        """Number of UAVs (= clusters)."""
        return self.partition.n_clusters


#: The layout functions' argument names that differ from the scenario's keys.
_LAYOUT_KEYS = {"n_points": "n_terminals"}


def build_layout(scenario: Scenario) -> Layout:
    """The terminal layout a scenario describes, reproducible from ``layout.seed``; a layout that
    cannot be placed is a ``ScenarioError`` naming the ``layout`` key."""
    try:
        return _layout(scenario)
    except ValueError as err:
        arg, sep, msg = str(err).partition(": ")
        key = _LAYOUT_KEYS.get(arg, arg) if sep and arg.isidentifier() else ""
        raise ScenarioError(f"layout.{key}: {msg}" if key else f"layout: {err}") from None


def _layout(scenario: Scenario) -> Layout:
    cfg = scenario.layout
    rng = np.random.default_rng(cfg.seed)
    if cfg.kind == "paper":
        return paper_layout(cfg.preset, seed=cfg.seed)
    if cfg.kind == "poisson":
        pos = poisson_disk_m(cfg.area_m, cfg.min_spacing_m, rng, n_points=cfg.n_terminals)
        return Layout("poisson", pos, cfg.area_m)
    if cfg.kind == "blobs":
        return gaussian_blobs_layout(
            cfg.area_m,
            cfg.blob_counts,
            cfg.blob_std_m,
            cfg.n_background,
            rng,
            min_spacing_m=cfg.min_spacing_m,
        )
    return explicit_layout(np.asarray(cfg.coords_m, dtype=float), cfg.area_m)


def build_network(scenario: Scenario) -> Network:
    """Layout, batteries (from the layout seed) and the k-means partition of a scenario."""
    layout = build_layout(scenario)
    # Batteries come from their own generator, so they do not shift when the layout code changes.
    batteries = initial_batteries_j(
        layout.n_terminals,
        scenario.physics.battery_max_j,
        np.random.default_rng([scenario.layout.seed, 1]),
        scenario.layout.battery_init_low_fraction,
        scenario.layout.battery_init_high_fraction,
    )
    fleet = scenario.fleet
    try:
        partition = partition_terminals(
            layout.positions_m,
            fleet.n_uavs,
            layout.area_m,
            method=fleet.clustering,
            margin_m=fleet.region_margin_m,
            min_half_width_m=scenario.physics.beam_radius_m,
            start=fleet.start,
            depot_m=fleet.depot_m,
            seed=scenario.seed,
            n_init=fleet.kmeans_inits,
        )
    except ValueError as err:
        raise ScenarioError(
            f"fleet.n_uavs: cannot split {layout.n_terminals} terminals into "
            f"{fleet.n_uavs} clusters ({err})"
        ) from None
    largest = int(partition.sizes().max())
    pad = scenario.observation.max_terminals
    if pad is not None and pad < largest:
        raise ScenarioError(
            f"observation.max_terminals: {pad} is smaller than the largest cluster "
            f"({largest} terminals)"
        )
    return Network(layout, partition, batteries)


def build_world(
    scenario: Scenario,
    network: Network,
    clusters: np.ndarray | None = None,
    pad_to: int | None = None,
) -> World:
    """A world over all clusters of ``network``, or only over ``clusters`` (global ids, in order).

    A cluster keeps its global id, hence its random stream, when simulated alone.
    """
    part = network.partition
    ids = np.arange(part.n_clusters) if clusters is None else np.asarray(clusters, dtype=np.int64)
    keep = np.isin(part.labels, ids)
    remap = np.full(part.n_clusters, -1, dtype=np.int64)
    remap[ids] = np.arange(ids.size)
    width = int(part.sizes().max()) if pad_to is None else pad_to
    return World(
        scenario.physics,
        terminal_xy_m=network.layout.positions_m[keep],
        labels=remap[part.labels[keep]],
        regions_m=part.regions_m[ids],
        starts_m=part.starts_m[ids],
        weights=part.weights[keep],
        initial_battery_j=network.initial_battery_j[keep],
        cluster_ids=ids,
        pad_to=width,
        battery_resample=scenario.layout.battery_resample,
        battery_fractions=(
            scenario.layout.battery_init_low_fraction,
            scenario.layout.battery_init_high_fraction,
        ),
    )
