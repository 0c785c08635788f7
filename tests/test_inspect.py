"""`multiswipt inspect` figures: pinned physics numbers and the partition summary."""

from __future__ import annotations

import json

import pytest
from rich.console import Console

from multiswipt.config import preset, scenario_from_dict
from multiswipt.inspect import (
    inspect_figures,
    inspect_report,
    max_service_distance_m,
    print_inspect,
)
from multiswipt.network import build_network

BLOBS = {
    "name": "blobs4",
    "layout": {
        "kind": "blobs",
        "area_m": [-60, -60, 60, 60],
        "blob_counts": [8, 6, 5, 3],
        "blob_std_m": 5.0,
        "n_background": 2,
        "min_spacing_m": 2.0,
        "seed": 3,
    },
    "fleet": {"n_uavs": 4},
}


@pytest.fixture(scope="module")
def paper_figures():
    return inspect_figures(preset("paper"))


def test_paper_radio_figures(paper_figures):
    phys = paper_figures["physics"]
    assert phys["beam_radius_m"] == pytest.approx(2.8868, abs=1e-4)
    assert phys["noise_w"] == pytest.approx(3.981e-15, rel=1e-3)
    assert phys["antenna_gain"] == pytest.approx(8.316, abs=1e-3)
    # Both links meet R_min across the whole beam at H = 5 m.
    assert phys["max_service_distance_m"] == pytest.approx(phys["beam_radius_m"])
    rows = phys["link"]
    assert [r["fraction_of_radius"] for r in rows] == [0.0, 0.5, 0.8, 1.0, 1.25]
    centre, edge, beyond = rows[0], rows[3], rows[-1]
    assert centre["path_loss_db"] == pytest.approx(54.125, abs=1e-3)
    assert centre["downlink_bps"] == pytest.approx(35.91e6, rel=1e-3)
    assert centre["uplink_bps"] == pytest.approx(29.59e6, rel=1e-3)
    assert centre["harvest_w"] * 1e6 == pytest.approx(429.32, abs=0.01)
    assert edge["downlink_bps"] == pytest.approx(35.50e6, rel=1e-3)
    assert beyond["downlink_bps"] == beyond["uplink_bps"] == beyond["harvest_w"] == 0.0


def test_paper_propulsion_and_energy(paper_figures):
    prop = paper_figures["physics"]["propulsion"]
    assert prop["hover_w"] == pytest.approx(168.49, abs=0.01)
    assert prop["best_speed_mps"] == pytest.approx(10.2, abs=0.1)
    assert prop["best_w"] == pytest.approx(126.0, abs=0.05)
    assert prop["best_w"] <= prop["hover_w"] and prop["max_speed_w"] == pytest.approx(
        356.29, abs=0.01
    )
    assert prop["hover_slot_j"] == pytest.approx(168.49, abs=0.01)
    per = paper_figures["physics"]["per_slot"]
    assert per["uav_compute_j"] == pytest.approx(250e-6)
    assert per["local_compute_j"] == pytest.approx(10e-6)
    assert per["uav_transmit_full_slot_j"] == pytest.approx(40.0)
    assert per["uav_transmit_id_only_j"] == pytest.approx(40.0 * 1100 / 35.91e6, rel=1e-3)
    assert per["offload_centre_j"] == pytest.approx(0.1 * 1100 / 29.59e6, rel=1e-3)
    assert per["daily_drain_j"] == pytest.approx(50e-6)
    assert per["best_harvest_j"] * 1e6 == pytest.approx(429.32 * (1 - 1100 / 29.59e6), abs=0.02)
    (bal,) = paper_figures["physics"]["balance"]
    assert bal["n_terminals"] == 5
    assert bal["daily_drain_j"] == pytest.approx(250e-6)
    assert bal["best_margin_j"] > 0 > bal["parked_margin_j"]


def test_service_distance_shrinks_with_rate_floor():
    sc = preset("paper")
    p = sc.physics.model_copy(update={"min_rate_bps": 29.4e6})
    d = max_service_distance_m(p)
    assert 1.5 < d < 2.0  # R_up at 2 m is 29.38 Mbit/s (docs/MODEL.md, section 7)
    assert max_service_distance_m(sc.physics.model_copy(update={"min_rate_bps": 30e6})) is None


def test_partition_figures_blobs():
    sc = scenario_from_dict(BLOBS)
    net = build_network(sc)
    fig = inspect_figures(sc, net)
    part = fig["partition"]
    assert part["n_clusters"] == 4
    sizes = [c["size"] for c in part["clusters"]]
    assert sum(sizes) == part["n_terminals"] == sc.layout.terminal_count == 24
    assert part["size_min"] == min(sizes) and part["size_max"] == max(sizes)
    assert part["size_mean"] == pytest.approx(6.0)
    assert part["n_edges"] == net.partition.graph.number_of_edges()
    assert sum(c["degree"] for c in part["clusters"]) == 2 * part["n_edges"]
    for c in part["clusters"]:
        x0, y0, x1, y1 = c["region_m"]
        assert c["region_size_m"] == pytest.approx([x1 - x0, y1 - y0])
        assert x0 <= c["start_m"][0] <= x1 and y0 <= c["start_m"][1] <= y1
    assert [b["n_terminals"] for b in fig["physics"]["balance"]] == sorted(set(sizes))
    json.dumps(fig)  # plain numbers only


def test_report_renders():
    sc = scenario_from_dict(BLOBS)
    assert len(inspect_report(sc)) == 6
    console = Console(record=True, width=140)
    print_inspect(sc, console)
    text = console.export_text()
    for needle in (
        "Link budget",
        "2.8868 m",
        "168.49 W",
        "Partition: 4 clusters over 24 terminals",
    ):
        assert needle in text
