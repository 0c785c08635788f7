"""What ``multiswipt inspect SCENARIO`` shows: link budget, derived energy figures, the partition.

:func:`inspect_figures` computes every number as plain Python (floats, ints, lists, ``None``), so
tests and JSON output read the same figures the tables print; :func:`inspect_report` turns them
into ``rich`` renderables and :func:`print_inspect` prints those. Every formula is a
``multiswipt.physics`` function fed from the scenario's ``PhysicsConfig``; the link chain and the
service radius are ``multiswipt.links``' (the world's own), nothing is re-derived here. The
partition is ``multiswipt.network.build_network``'s.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from multiswipt import links
from multiswipt import physics as ph
from multiswipt.config import PhysicsConfig, Scenario
from multiswipt.network import Network, build_network

#: Horizontal distances of the link-budget table, as fractions of the beam radius.
LINK_FRACTIONS: tuple[float, ...] = (0.0, 0.5, 0.8, 1.0, 1.25)
#: Link figures of the link-budget table, from ``links.link_chain``.
_BUDGET_FIGURES = ("path_loss_db", "downlink_bps", "uplink_bps", "harvest_w")
_SPEED_GRID = 2001
_GOLDEN_STEPS = 60


# --------------------------------------------------------------------------- physics figures


def max_service_distance_m(p: PhysicsConfig) -> float | None:
    """Largest horizontal distance meeting R_min on both links inside the beam (``None`` if not
    even at 0 m): the world's service radius, ``links.service_radius_m``."""
    radius = links.service_radius_m(p)
    return None if radius < 0 else radius


def _propulsion_w(p: PhysicsConfig, speed_mps: Any) -> np.ndarray:
    return ph.propulsion_power_w(
        speed_mps,
        p.blade_power_w,
        p.induced_power_w,
        p.tip_speed_mps,
        p.hover_induced_velocity_mps,
        p.fuselage_drag_ratio,
        p.air_density_kg_m3,
        p.rotor_solidity,
        p.rotor_disc_area_m2,
    )


def best_speed_mps(p: PhysicsConfig) -> float:
    """argmin of P(v) over [0, v_max]: a grid search refined by golden-section search."""
    grid = np.linspace(0.0, p.max_speed_mps, _SPEED_GRID)
    k = int(np.argmin(_propulsion_w(p, grid)))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    for _ in range(_GOLDEN_STEPS):
        a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        if _propulsion_w(p, a) <= _propulsion_w(p, b):
            hi = b
        else:
            lo = a
    return float(0.5 * (lo + hi))


def physics_figures(p: PhysicsConfig) -> dict[str, Any]:
    """Link budget, propulsion and per-slot energy figures of one physics configuration."""
    radius = ph.beam_radius_m(p.altitude_m, p.beamwidth_rad)
    distances = np.array([f * radius for f in LINK_FRACTIONS])
    link = links.link_chain(p, distances)
    rows = [
        {
            "distance_m": float(d),
            "fraction_of_radius": float(f),
            **{k: float(link[k][i]) for k in _BUDGET_FIGURES},
        }
        for i, (d, f) in enumerate(zip(distances, LINK_FRACTIONS, strict=True))
    ]

    hover_w = float(_propulsion_w(p, 0.0))
    v_best = best_speed_mps(p)
    best_w = float(_propulsion_w(p, v_best))

    centre = links.link_chain(p, 0.0)
    harvest0 = float(centre["harvest_w"])
    offload_s, info_s = float(centre["offload_s"]), float(centre["info_s"])
    # Best harvest in one slot: an empty battery right under the UAV, charging for tau - tau_up.
    harvest_s = float(
        ph.harvest_time_s(p.battery_min_j, p.battery_max_j, harvest0, p.slot_s, offload_s)
    )
    best_harvest_j = harvest0 * harvest_s
    local_j = ph.compute_energy_j(
        p.task_bits, p.cycles_per_bit, p.terminal_cpu_hz, p.capacitance, p.cpu_exponent
    )
    drain_j = p.daily_drain_w * p.slot_s
    per_slot = {
        "uav_compute_j": ph.compute_energy_j(
            p.task_bits, p.cycles_per_bit, p.uav_cpu_hz, p.capacitance, p.cpu_exponent
        ),
        "local_compute_j": local_j,
        "offload_centre_j": float(centre["offload_j"]),
        "offload_centre_s": offload_s,
        "uav_transmit_full_slot_j": float(
            ph.uav_transmit_energy_j(p.uav_transmit_power_w, info_s, p.slot_s, True)
        ),
        "uav_transmit_id_only_j": float(
            ph.uav_transmit_energy_j(p.uav_transmit_power_w, info_s, 0.0, True)
        ),
        "info_centre_s": info_s,
        "daily_drain_j": drain_j,
        "best_harvest_j": best_harvest_j,
        "best_harvest_s": harvest_s,
        # Expected drain of one terminal: daily drain plus a local task with probability p_task.
        "terminal_drain_expected_j": drain_j + p.task_probability * local_j,
        # A UAV parked over one terminal serves it only in slots where it has a task.
        "expected_harvest_parked_j": p.task_probability * best_harvest_j,
    }
    per_term = per_slot["terminal_drain_expected_j"]
    per_slot["break_even_terminals"] = (
        (per_slot["expected_harvest_parked_j"] / per_term) if per_term > 0 else None
    )
    return {
        "beam_radius_m": radius,
        "noise_w": links.noise_w(p),
        "antenna_gain": float(
            ph.antenna_gain(0.0, p.altitude_m, p.beamwidth_rad, p.antenna_gain_constant)
        ),
        "min_rate_bps": p.min_rate_bps,
        "max_service_distance_m": max_service_distance_m(p),
        "link": rows,
        "propulsion": {
            "hover_w": hover_w,
            "best_speed_mps": v_best,
            "best_w": best_w,
            "max_speed_mps": p.max_speed_mps,
            "max_speed_w": float(_propulsion_w(p, p.max_speed_mps)),
            "hover_slot_j": hover_w * p.slot_s,
            "best_slot_j": best_w * p.slot_s,
        },
        "per_slot": per_slot,
    }


def _balance(per_slot: dict[str, Any], n: int) -> dict[str, float]:
    drain = n * per_slot["daily_drain_j"]
    expected = n * per_slot["terminal_drain_expected_j"]
    return {
        "n_terminals": int(n),
        "daily_drain_j": drain,
        "drain_expected_j": expected,
        "best_harvest_j": per_slot["best_harvest_j"],
        "expected_harvest_parked_j": per_slot["expected_harvest_parked_j"],
        # > 0: the best service could keep the cluster's total energy rising.
        "best_margin_j": per_slot["best_harvest_j"] - expected,
        "parked_margin_j": per_slot["expected_harvest_parked_j"] - expected,
    }


# --------------------------------------------------------------------------- partition


def partition_figures(network: Network) -> dict[str, Any]:
    """Per-cluster size, centre, region, start and graph degree, plus size statistics."""
    part = network.partition
    sizes = part.sizes()
    g = part.graph
    clusters = []
    for k in range(part.n_clusters):
        x0, y0, x1, y1 = (float(v) for v in part.regions_m[k])
        clusters.append(
            {
                "cluster": k,
                "size": int(sizes[k]),
                "centre_m": [float(v) for v in part.centres_m[k]],
                "region_m": [x0, y0, x1, y1],
                "region_size_m": [x1 - x0, y1 - y0],
                "start_m": [float(v) for v in part.starts_m[k]],
                "degree": int(g.degree(k)) if k in g else 0,
            }
        )
    return {
        "n_clusters": int(part.n_clusters),
        "n_terminals": int(sizes.sum()),
        "size_min": int(sizes.min()),
        "size_mean": float(sizes.mean()),
        "size_max": int(sizes.max()),
        "n_edges": int(g.number_of_edges()),
        "clusters": clusters,
    }


def inspect_figures(scenario: Scenario, network: Network | None = None) -> dict[str, Any]:
    """Every figure ``multiswipt inspect`` prints, as plain numbers (JSON-ready)."""
    net = network if network is not None else build_network(scenario)
    phys = physics_figures(scenario.physics)
    part = partition_figures(net)
    sizes = sorted({c["size"] for c in part["clusters"]})
    phys["balance"] = [_balance(phys["per_slot"], n) for n in sizes]
    return {"scenario": scenario.name, "physics": phys, "partition": part}


# --------------------------------------------------------------------------- rendering


def _f(x: float | None, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _figure_table(title: str) -> Table:
    """A headerless two-column table of named figures."""
    table = Table(title=title, show_header=False)
    table.add_column("figure")
    table.add_column("value", justify="right")
    return table


def _link_tables(phys: dict[str, Any], p: PhysicsConfig) -> list[Table]:
    """The link budget over distance (path loss eq. (2), R_down eq. (5), R_up eq. (6), harvest
    eqs. (7)-(8)) and the radio figures (beam radius, noise, gain eq. (3), service radius)."""
    link = Table(
        title=f"Link budget (H = {p.altitude_m:g} m, beta = {np.degrees(p.beamwidth_rad):.1f} deg)"
    )
    for col in ("d (m)", "d / r", "loss (dB)", "R_down (Mbit/s)", "R_up (Mbit/s)", "harvest (uW)"):
        link.add_column(col, justify="right")
    for row in phys["link"]:
        link.add_row(
            f"{row['distance_m']:.3f}",
            f"{row['fraction_of_radius']:g}",
            _f(row["path_loss_db"]),
            _f(row["downlink_bps"] / 1e6, 2),
            _f(row["uplink_bps"] / 1e6, 2),
            _f(row["harvest_w"] * 1e6, 2),
        )
    radio = _figure_table("Radio")
    reach = phys["max_service_distance_m"]
    radio.add_row("beam radius r = H tan(beta)", f"{phys['beam_radius_m']:.4f} m")
    radio.add_row("noise power sigma^2", f"{phys['noise_w']:.4g} W")
    radio.add_row("antenna gain in the beam", f"{phys['antenna_gain']:.3f}")
    radio.add_row(
        f"largest distance meeting R_min = {p.min_rate_bps / 1e6:g} Mbit/s (both links)",
        "none" if reach is None else f"{reach:.4f} m",
    )
    return [link, radio]


def _propulsion_table(prop: dict[str, Any]) -> Table:
    """Propulsion power P(v) (E_u-move of eq. (12)) at hover, its best speed and v_max."""
    motion = _figure_table("Propulsion")
    motion.add_row("hover P(0)", f"{prop['hover_w']:.2f} W  ({prop['hover_slot_j']:.2f} J/slot)")
    motion.add_row(
        f"best speed {prop['best_speed_mps']:.2f} m/s",
        f"{prop['best_w']:.2f} W  ({prop['best_slot_j']:.2f} J/slot)",
    )
    motion.add_row(f"v_max {prop['max_speed_mps']:g} m/s", f"{prop['max_speed_w']:.2f} W")
    return motion


def _energy_table(per: dict[str, Any], slot_s: float) -> Table:
    """Energies of one slot: computing (eqs. (9), (11)), offloading, UAV transmit (E_u_tran of
    eq. (12)), drain and best harvest (eq. (15)), and how many terminals a parked UAV sustains."""
    energy = _figure_table(f"Energy per slot (tau = {slot_s:g} s)")
    for label, key, scale, unit in (
        ("UAV compute, per task", "uav_compute_j", 1e6, "uJ"),
        ("local compute, per task", "local_compute_j", 1e6, "uJ"),
        ("offloading at the beam centre", "offload_centre_j", 1e6, "uJ"),
        ("UAV transmit, full-slot charge (P_tran tau)", "uav_transmit_full_slot_j", 1.0, "J"),
        ("UAV transmit, ID only", "uav_transmit_id_only_j", 1e3, "mJ"),
        ("daily drain per terminal", "daily_drain_j", 1e6, "uJ"),
        ("expected terminal drain (drain + p_task local)", "terminal_drain_expected_j", 1e6, "uJ"),
        ("best harvest (served at the centre)", "best_harvest_j", 1e6, "uJ"),
        ("expected harvest, UAV parked over one terminal", "expected_harvest_parked_j", 1e6, "uJ"),
    ):
        energy.add_row(label, f"{per[key] * scale:.4g} {unit}")
    be = per["break_even_terminals"]
    energy.add_row("terminals a parked UAV can sustain", "-" if be is None else f"{be:.2f}")
    return energy


def _balance_table(rows: list[dict[str, Any]]) -> Table:
    """Drain against harvest per slot for each cluster size of the partition."""
    balance = Table(title="Cluster balance per slot (uJ)")
    for col in (
        "terminals",
        "daily drain",
        "expected drain",
        "best harvest",
        "best margin",
        "parked margin",
    ):
        balance.add_column(col, justify="right")
    for b in rows:
        balance.add_row(
            str(b["n_terminals"]),
            _f(b["daily_drain_j"] * 1e6, 1),
            _f(b["drain_expected_j"] * 1e6, 1),
            _f(b["best_harvest_j"] * 1e6, 1),
            _f(b["best_margin_j"] * 1e6, 1),
            _f(b["parked_margin_j"] * 1e6, 1),
        )
    return balance


def _partition_table(part: dict[str, Any]) -> Table:
    """One row per cluster: size, centre, region, start and graph degree."""
    clusters = Table(
        title=(
            f"Partition: {part['n_clusters']} clusters over {part['n_terminals']} terminals; "
            f"size min/mean/max {part['size_min']}/{part['size_mean']:.1f}/{part['size_max']}; "
            f"{part['n_edges']} graph edges"
        )
    )
    for col in ("cluster", "size", "centre (m)", "region w x h (m)", "start (m)", "degree"):
        clusters.add_column(col, justify="right")
    for c in part["clusters"]:
        cx, cy = c["centre_m"]
        w, h = c["region_size_m"]
        sx, sy = c["start_m"]
        clusters.add_row(
            str(c["cluster"]),
            str(c["size"]),
            f"({cx:.1f}, {cy:.1f})",
            f"{w:.1f} x {h:.1f}",
            f"({sx:.1f}, {sy:.1f})",
            str(c["degree"]),
        )
    return clusters


def inspect_report(
    scenario: Scenario, network: Network | None = None, figures: dict[str, Any] | None = None
) -> list[Any]:
    """The report as ``rich`` renderables (tables), in print order."""
    fig = figures if figures is not None else inspect_figures(scenario, network)
    phys, part = fig["physics"], fig["partition"]
    p = scenario.physics
    return [
        *_link_tables(phys, p),
        _propulsion_table(phys["propulsion"]),
        _energy_table(phys["per_slot"], p.slot_s),
        _balance_table(phys["balance"]),
        _partition_table(part),
    ]


def print_inspect(
    scenario: Scenario, console: Console | None = None, network: Network | None = None
) -> None:
    """Print the inspect report to ``console`` (a new stdout console by default)."""
    out = console if console is not None else Console()
    out.print(f"[bold]{scenario.name}[/bold]")
    for item in inspect_report(scenario, network):
        out.print(item)
