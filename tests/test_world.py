"""Tests for multiswipt.world (with reward and metrics): one slot of the model, checked against a
brute-force recomputation with the physics functions.

Only the world's behaviour is tested: its constructor, ``reset``, ``step``, the ``SlotOutcome``
fields and the state the envs read (positions, batteries, tasks, mask, index), plus
``World(exact_links=True)``, ``LinkTable``, the named layouts of ``outcome``, ``links`` and the
kernel's parameters, and the compiled and numpy slot paths as a pair.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from multiswipt import links, outcome, slot_kernel
from multiswipt import physics as ph
from multiswipt.config import Scenario, preset, scenario_from_dict
from multiswipt.links import LINK_FIELDS, LinkTable
from multiswipt.metrics import ENERGY_PARTS, EpisodeMetrics
from multiswipt.network import Network, build_network, build_world
from multiswipt.outcome import SlotOutcome
from multiswipt.reward import TERMS, reward_terms
from multiswipt.world import World

PROFILE = settings(max_examples=25, deadline=None)

#: The fields of a SlotOutcome (per UAV (N,), then per terminal (N, M)).
OUTCOME_FIELDS = (
    "slot",
    "speed_mps",
    "heading_rad",
    "out_of_bound",
    "served",
    "served_index",
    "served_was_lowest",
    "served_weight",
    "served_distance_m",
    "downlink_bps",
    "uplink_bps",
    "harvest_w",
    "offload_s",
    "harvest_s",
    "info_s",
    "swipt_s",
    "timing_violation",
    "charged_j",
    "move_j",
    "uav_transmit_j",
    "uav_compute_j",
    "terminal_compute_j",
    "terminal_transmit_j",
    "total_j",
    "position_m",
    "battery_before_j",
    "battery_j",
    "had_task",
    "offloaded",
    "local",
    "dropped",
    "mask",
)

FLEET = {
    "name": "fleet",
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
EXPLICIT = {
    "name": "explicit",
    "layout": {"kind": "explicit", "coords_m": [[0, 0], [12, 12], [-12, 8]]},
}


def scenario(base: dict | str, **physics) -> Scenario:
    data = dict(preset(base).model_dump()) if isinstance(base, str) else dict(base)
    layout = physics.pop("layout", None)
    if layout:
        data = {**data, "layout": {**data.get("layout", {}), **layout}}
    data["physics"] = {**data.get("physics", {}), **physics}
    return scenario_from_dict(data)


SCENARIOS = {
    "paper": scenario("paper"),
    "paper_clustered": scenario({"layout": {"kind": "paper", "preset": "clustered"}}),
    "fleet": scenario(FLEET),
    "fleet_busy_low": scenario(
        FLEET,
        task_probability=0.9,
        layout={"battery_init_low_fraction": 0.01, "battery_init_high_fraction": 0.2},
    ),
}
NETWORKS: dict[str, Network] = {}


def network_of(name: str) -> Network:
    if name not in NETWORKS:
        NETWORKS[name] = build_network(SCENARIOS[name])
    return NETWORKS[name]


def exact_world(sc: Scenario, net: Network) -> World:
    """The same world as ``build_world(sc, net)``, evaluating every link exactly."""
    part = net.partition
    return World(
        sc.physics,
        terminal_xy_m=net.layout.positions_m,
        labels=part.labels,
        regions_m=part.regions_m,
        starts_m=part.starts_m,
        weights=part.weights,
        initial_battery_j=net.initial_battery_j,
        pad_to=int(part.sizes().max()),
        battery_resample=sc.layout.battery_resample,
        battery_fractions=(
            sc.layout.battery_init_low_fraction,
            sc.layout.battery_init_high_fraction,
        ),
        exact_links=True,
    )


# ------------------------------------------------------------------------------ reference
def exact_link(p, d) -> dict[str, np.ndarray]:
    """Every link figure at horizontal distance(s) d, from the physics functions (the one chain)."""
    return links.link_chain(p, d)


def local_energy_j(p) -> float:
    return ph.compute_energy_j(
        p.task_bits, p.cycles_per_bit, p.terminal_cpu_hz, p.capacitance, p.cpu_exponent
    )


def uav_energy_j(p) -> float:
    return ph.compute_energy_j(
        p.task_bits, p.cycles_per_bit, p.uav_cpu_hz, p.capacitance, p.cpu_exponent
    )


def propulsion_j(p, v) -> np.ndarray:
    return (
        ph.propulsion_power_w(
            v,
            p.blade_power_w,
            p.induced_power_w,
            p.tip_speed_mps,
            p.hover_induced_velocity_mps,
            p.fuselage_drag_ratio,
            p.air_density_kg_m3,
            p.rotor_solidity,
            p.rotor_disc_area_m2,
        )
        * p.slot_s
    )


def close(got, want, rtol: float = 1e-12, atol: float = 0.0, err_msg: str = "") -> None:
    """A fast ``assert_allclose`` (the brute-force check runs on every slot)."""
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    if not np.all(np.abs(got - want) <= atol + rtol * np.abs(want)):
        np.testing.assert_allclose(got, want, rtol=rtol, atol=atol, err_msg=err_msg)


def same(got, want, err_msg: str = "") -> None:
    """A fast ``assert_array_equal``."""
    if not np.array_equal(got, want):
        np.testing.assert_array_equal(got, want, err_msg=err_msg)


def check_slot(world: World, speed: np.ndarray, heading: np.ndarray, out: SlotOutcome) -> None:
    """Recompute the slot that ``world`` (state before the step) produced as ``out``, by brute
    force."""
    p = world.physics
    pos0, battery, tasks, mask = world.position_m, world.battery_j, world.tasks, world.mask
    n_uavs = pos0.shape[0]
    regions = world.regions_m
    v = np.clip(speed, 0.0, p.max_speed_mps)
    wanted = pos0 + np.stack([np.cos(heading), np.sin(heading)], axis=1) * (v * p.slot_s)[:, None]
    pos = np.clip(wanted, regions[:, :2], regions[:, 2:])
    close(out.position_m, pos, rtol=0, atol=1e-12)
    same(out.out_of_bound, np.any(pos != wanted, axis=1))
    close(out.speed_mps, v, rtol=1e-12)
    assert np.all((out.position_m >= regions[:, :2]) & (out.position_m <= regions[:, 2:]))

    dist = np.hypot(*(world.terminal_xy_m - pos[:, None, :]).transpose(2, 0, 1))
    link = exact_link(p, dist)
    budget = battery - (p.battery_min_j + p.reserve_j)
    with np.errstate(invalid="ignore"):
        servable = (
            mask
            & tasks
            & (link["antenna_gain"] > 0)
            & (link["downlink_bps"] >= p.min_rate_bps)
            & (link["uplink_bps"] >= p.min_rate_bps)
            & (link["offload_j"] < budget)
        )
    rows = np.arange(n_uavs)
    pick = np.where(servable, dist, np.inf).argmin(axis=1)
    served = servable[rows, pick]
    same(out.served, served)
    same(out.served_index, np.where(served, pick, -1))
    # at most one offloading terminal per UAV, and it is the served one
    same(out.offloaded.sum(axis=1), served.astype(int))
    assert np.all(out.offloaded[rows[served], pick[served]])
    lowest = np.where(mask, battery, np.inf).min(axis=1)
    same(out.served_was_lowest, served & (battery[rows, pick] <= lowest))

    # link figures of the served terminal equal the physics functions at its distance
    d_s = np.where(served, dist[rows, pick], -1.0)
    close(out.served_distance_m, d_s, rtol=1e-12, atol=1e-12)
    at = exact_link(p, np.maximum(out.served_distance_m, 0.0))
    for field in ("downlink_bps", "uplink_bps", "offload_s", "info_s", "harvest_w"):
        close(getattr(out, field), np.where(served, at[field], 0.0), rtol=1e-6, err_msg=field)
    t_eh = ph.harvest_time_s(
        battery[rows, pick], p.battery_max_j, out.harvest_w, p.slot_s, out.offload_s
    )
    close(out.harvest_s, np.where(served, t_eh, 0.0), rtol=1e-9, atol=1e-15)
    close(out.charged_j, out.harvest_w * out.harvest_s, rtol=1e-12, atol=1e-18)
    tau_s = np.where(
        served, np.maximum.reduce([np.full(n_uavs, 20e-6), out.harvest_s, out.info_s]), 0.0
    )
    close(out.swipt_s, tau_s, rtol=1e-12, atol=1e-15)
    same(out.timing_violation, np.zeros(n_uavs, bool))

    # tasks: offloaded, local if the reserve allows, else dropped
    e_loc = local_energy_j(p)
    offloaded = np.zeros_like(mask)
    offloaded[rows[served], pick[served]] = True
    local = tasks & ~offloaded & (budget > e_loc)
    same(out.had_task, tasks)
    same(out.offloaded, offloaded)
    same(out.local, local)
    same(out.dropped, tasks & ~offloaded & ~local)
    assert not np.any((out.offloaded | out.local | out.dropped) & ~mask)

    # energies of the slot
    close(out.move_j, propulsion_j(p, v), rtol=1e-12)
    close(
        out.uav_transmit_j,
        np.where(served, p.uav_transmit_power_w * np.maximum(out.info_s, out.harvest_s), 0),
        rtol=1e-12,
        atol=1e-15,
    )
    close(out.uav_compute_j, served * uav_energy_j(p), rtol=1e-12)
    close(out.terminal_compute_j, local.sum(axis=1) * e_loc, rtol=1e-12)
    close(out.terminal_transmit_j, np.where(served, at["offload_j"], 0.0), rtol=1e-6)
    parts = sum(getattr(out, k) for k in ENERGY_PARTS)
    close(out.total_j, parts, rtol=1e-12)
    for k in (*ENERGY_PARTS, "total_j", "charged_j"):
        assert np.all(getattr(out, k) >= 0.0), k

    # batteries
    spent = p.daily_drain_w * p.slot_s + local * e_loc
    spent[rows[served], pick[served]] += out.terminal_transmit_j[served]
    gained = np.zeros_like(battery)
    gained[rows[served], pick[served]] = out.charged_j[served]
    expected = np.clip(battery - spent + gained, p.battery_min_j, p.battery_max_j)
    close(out.battery_before_j[mask], battery[mask], rtol=0, atol=0)
    close(out.battery_j[mask], expected[mask], rtol=0, atol=1e-12)


def seek_actions(
    world: World, rng: np.random.Generator, explore: float
) -> tuple[np.ndarray, np.ndarray]:
    """Fly to the nearest terminal with a task (else a random move), with random moves mixed in."""
    p = world.physics
    diff = world.terminal_xy_m - world.position_m[:, None, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    dist = np.where(world.mask & world.tasks, dist, np.inf)
    target = dist.argmin(axis=1)
    rows = np.arange(world.n_uavs)
    dx, dy = diff[rows, target, 0], diff[rows, target, 1]
    speed = np.minimum(np.hypot(dx, dy) / p.slot_s, p.max_speed_mps)
    heading = np.mod(np.arctan2(dy, dx), 2 * np.pi)
    wild = (rng.random(world.n_uavs) < explore) | ~np.isfinite(dist[rows, target])
    speed = np.where(wild, rng.uniform(0, p.max_speed_mps, world.n_uavs), speed)
    heading = np.where(wild, rng.uniform(0, 2 * np.pi, world.n_uavs), heading)
    return speed, heading


# ------------------------------------------------------------------------------ whole episodes
@pytest.mark.parametrize("name", list(SCENARIOS))
@PROFILE
@given(
    key=st.integers(0, 2**62),
    action_seed=st.integers(0, 2**32 - 1),
    explore=st.sampled_from([0.0, 0.3, 1.0]),
)
def test_episode_matches_brute_force(name, key, action_seed, explore):
    sc = SCENARIOS[name]
    world = build_world(sc, network_of(name))
    world.reset(key)
    rng = np.random.default_rng(action_seed)
    p = sc.physics
    while not world.done:
        speed, heading = seek_actions(world, rng, explore)
        before = (world.position_m.copy(), world.battery_j.copy(), world.tasks.copy())
        out = world.step(speed, heading)
        # check_slot reads the state before the step: put it back in a shallow stand-in
        stand_in = SimpleNamespace(
            physics=p,
            position_m=before[0],
            battery_j=before[1],
            tasks=before[2],
            mask=world.mask,
            regions_m=world.regions_m,
            terminal_xy_m=world.terminal_xy_m,
            n_uavs=world.n_uavs,
        )
        check_slot(stand_in, speed, heading, out)
        real = out.battery_j[out.mask]
        assert np.all(real >= p.battery_min_j) and np.all(real <= p.battery_max_j)
        j = ph.jain_index(out.battery_j, out.mask)
        assert np.all(j >= 1.0 / out.mask.sum(axis=1) - 1e-12) and np.all(j <= 1.0 + 1e-12)
    assert world.slot == p.horizon_slots


@pytest.mark.parametrize("name", ["paper", "fleet", "fleet_busy_low"])
def test_some_slots_are_served(name):
    """The brute-force test above must see service, local tasks and (low batteries) drops."""
    sc = SCENARIOS[name]
    world = build_world(sc, network_of(name))
    world.reset(7)
    rng = np.random.default_rng(0)
    served = local = dropped = 0
    while not world.done:
        out = world.step(*seek_actions(world, rng, 0.0))
        served += int(out.served.sum())
        local += int(out.local.sum())
        dropped += int(out.dropped.sum())
    assert served > 0 and local > 0
    if name == "fleet_busy_low":
        assert dropped > 0


# ------------------------------------------------------------------------------ layouts by name
@pytest.mark.parametrize(
    "module, prefix, names",
    [
        (outcome, "R_", outcome.UAV_FIELDS),
        (links, "L_", links.LINK_FIELDS),
        (slot_kernel, "P_", slot_kernel.PARAMS),
    ],
)
def test_named_indices_match_their_layouts(module, prefix, names):
    """Each row, column and parameter constant is the index of the name it spells, and no other
    constant of that prefix exists: the kernel writes and every reader reads the same slot."""
    want = {f"{prefix}{name.upper()}": i for i, name in enumerate(names)}
    got = {
        k: v for k, v in vars(module).items() if k.startswith(prefix) and k[len(prefix) :].isupper()
    }
    assert got == want
    assert all(type(v) is int for v in got.values())  # plain ints: numba freezes them


def test_kernel_parameters_are_passed_by_name():
    world = build_world(SCENARIOS["fleet"], network_of("fleet"))
    p = world.physics
    prm = world._kernel_params
    assert prm[slot_kernel.P_SLOT_S] == p.slot_s
    assert prm[slot_kernel.P_BATTERY_FLOOR_J] == p.battery_min_j + p.reserve_j
    assert prm[slot_kernel.P_SERVE_RADIUS_M] == world.serve_radius_m
    assert prm[slot_kernel.P_ROTOR_DISC_AREA_M2] == p.rotor_disc_area_m2
    with pytest.raises(ValueError, match="missing"):
        slot_kernel.param_vector(slot_s=1.0)


# ------------------------------------------------------------------------------ link table
def test_link_table_matches_the_physics_functions():
    p = SCENARIOS["paper"].physics
    radius = p.beam_radius_m

    def exact(d):
        fig = exact_link(p, d)
        return np.stack([fig[f] for f in LINK_FIELDS])

    table = LinkTable(exact, radius)
    d = np.concatenate(
        [np.random.default_rng(1).uniform(0.0, radius, 5000), [0.0, radius, radius / 2]]
    )
    np.testing.assert_allclose(table(d), exact(d), rtol=1e-6)
    assert table(d).shape == (len(LINK_FIELDS), d.size)


def assert_same_episodes(a: World, step_a, b: World, step_b, rtol: float, keys=(3, 11)) -> None:
    """Fly worlds ``a`` and ``b`` through the same episodes (seek actions chosen on ``a``), stepping
    them with ``step_a`` and ``step_b``: flags, indices and the slot must be equal, every other
    field of every ``SlotOutcome`` within ``rtol``."""
    fields = ("slot", *outcome.UAV_FIELDS, *outcome.ARRAY_FIELDS)
    for key in keys:
        a.reset(key)
        b.reset(key)
        rng = np.random.default_rng(key)
        while not a.done:
            speed, heading = seek_actions(a, rng, 0.2)
            x_out, y_out = step_a(speed, heading), step_b(speed, heading)
            for name in fields:
                x, y = getattr(x_out, name), getattr(y_out, name)
                if np.asarray(x).dtype == bool or name in ("slot", "served_index"):
                    np.testing.assert_array_equal(x, y, err_msg=name)
                else:
                    np.testing.assert_allclose(x, y, rtol=rtol, atol=1e-15, err_msg=name)
        assert b.done


# The two slot paths are tested as a pair, each difference on its own. ``World.step_numpy`` stays:
# it is the readable reference, the step where numba has no wheel, and the only path that
# evaluates every link exactly (the kernel reads the table). So (1) kernel and numpy over the
# same link table agree to rounding (only F_energy's sums are ordered differently), (2) the table
# and exact links agree to the table's error bound on the numpy path, and (3) the default world
# (kernel and table) agrees with the exact one end to end.
@pytest.mark.skipif(
    not slot_kernel.AVAILABLE, reason="without numba the numpy step is the only step"
)
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_kernel_step_equals_numpy_step_over_the_same_table(name):
    sc, net = SCENARIOS[name], network_of(name)
    kernel, numpy_ = build_world(sc, net), build_world(sc, net)
    assert kernel.use_kernel
    assert_same_episodes(
        kernel, kernel.step, numpy_, numpy_.step_numpy, rtol=1e-12, keys=(3, 11, 12)
    )


@pytest.mark.parametrize("name", ["paper", "fleet_busy_low"])
def test_table_links_equal_exact_links_on_the_numpy_step(name):
    sc, net = SCENARIOS[name], network_of(name)
    table, exact = build_world(sc, net), exact_world(sc, net)
    assert_same_episodes(table, table.step_numpy, exact, exact.step_numpy, rtol=1e-6)


@pytest.mark.parametrize("name", ["paper", "fleet_busy_low"])
def test_table_world_equals_exact_world(name):
    sc, net = SCENARIOS[name], network_of(name)
    fast, exact = build_world(sc, net), exact_world(sc, net)
    assert_same_episodes(fast, fast.step, exact, exact.step, rtol=1e-6)


# ------------------------------------------------------------------------------ single behaviours
def test_out_of_bound_moves_are_clipped_and_flagged():
    sc = SCENARIOS["paper"]
    world = build_world(sc, network_of("paper"))
    world.reset(0)
    x0, y0, x1, y1 = world.regions_m[0]
    out = world.step(np.array([30.0]), np.array([np.pi]))  # west, 30 m: from the origin to -30 m
    assert (
        out.out_of_bound[0]
        and out.position_m[0, 0] == x0
        and out.position_m[0, 1] == pytest.approx(0.0)
    )
    out = world.step(np.array([0.0]), np.array([np.pi]))  # standing on the edge is not out of bound
    assert not out.out_of_bound[0]
    out = world.step(np.array([100.0]), np.array([0.0]))  # speed clipped to v_max
    assert out.speed_mps[0] == sc.physics.max_speed_mps and not out.out_of_bound[0]
    assert out.position_m[0, 0] == pytest.approx(x0 + 30.0)
    out = world.step(np.array([-5.0]), np.array([0.0]))  # negative speed: no move
    assert out.speed_mps[0] == 0.0 and out.position_m[0, 0] == pytest.approx(x0 + 30.0)
    out = world.step(np.array([30.0]), np.array([np.pi / 4]))  # north-east, off the corner
    assert out.out_of_bound[0]
    assert out.position_m[0, 0] <= x1 and out.position_m[0, 1] <= y1
    assert out.position_m[0, 0] == x1 or out.position_m[0, 1] == y1


def test_action_mapping():
    world = build_world(SCENARIOS["fleet"], network_of("fleet"))
    a = np.array([[-1, -1], [1, 1], [0, 0], [3, -3]], dtype=float)
    speed, heading = world.action_to_motion(a)
    np.testing.assert_allclose(speed, [0.0, 30.0, 15.0, 30.0])
    np.testing.assert_allclose(heading, [0.0, 2 * np.pi, np.pi, 0.0])


def test_hovering_over_a_terminal_with_a_task_charges_it():
    sc = scenario(EXPLICIT, task_probability=1.0)
    p = sc.physics
    world = build_world(sc, build_network(sc))
    world.reset(5)
    np.testing.assert_allclose(world.position_m[0], [0.0, 0.0])  # the start is over terminal 0
    under = world.index[0].tolist().index(0)
    harvest_0 = float(exact_link(p, 0.0)["harvest_w"])
    assert harvest_0 * 1e6 == pytest.approx(429.32, abs=0.01)
    while not world.done:
        before = world.battery_j.copy()
        out = world.step(np.zeros(1), np.zeros(1))
        assert out.served[0] and out.served_index[0] == under and out.served_distance_m[0] == 0.0
        assert out.harvest_w[0] == pytest.approx(harvest_0, rel=1e-6)
        assert out.charged_j[0] == pytest.approx(out.harvest_w[0] * out.harvest_s[0], rel=1e-12)
        assert out.charged_j[0] > 0.0
        expected = (
            before[0, under] - p.daily_drain_w - out.terminal_transmit_j[0] + out.charged_j[0]
        )
        assert world.battery_j[0, under] == pytest.approx(min(expected, p.battery_max_j), rel=1e-12)
        assert out.move_j[0] == pytest.approx(168.49, abs=5e-3)
        assert out.uav_transmit_j[0] == pytest.approx(40.0 * out.harvest_s[0], rel=1e-12)
        assert (out.local[0] | out.dropped[0]).sum() == 2  # the other two compute locally (or drop)
        assert out.terminal_compute_j[0] == pytest.approx(1e-5 * out.local[0].sum())
    # it fills up: after the first slots the harvest time is set by the room left
    assert world.battery_j[0, under] > 0.7 * p.battery_max_j


def test_tasks_are_dropped_at_e_min():
    sc = scenario(
        EXPLICIT,
        task_probability=1.0,
        layout={"battery_init_low_fraction": 0.01, "battery_init_high_fraction": 0.01},
    )
    p = sc.physics
    world = build_world(sc, build_network(sc))
    world.reset(2)
    first = True
    while not world.done:
        out = world.step(np.zeros(1), np.zeros(1))  # hovering over terminal 0
        real = out.mask
        assert np.all(out.dropped[real]) and not out.local.any() and not out.offloaded.any()
        assert not out.served[0] and out.charged_j[0] == 0.0
        assert out.total_j[0] == pytest.approx(out.move_j[0], rel=1e-12)
        if not first:
            np.testing.assert_array_equal(out.battery_before_j[real], p.battery_min_j)
        np.testing.assert_array_equal(out.battery_j[real], p.battery_min_j)
        first = False


def test_no_tasks_no_service_exact_drain():
    sc = scenario(FLEET, task_probability=0.0)
    p = sc.physics
    world = build_world(sc, build_network(sc))
    world.reset(9)
    rng = np.random.default_rng(9)
    expected = world.battery_j.copy()
    mask = world.mask
    while not world.done:
        out = world.step(rng.uniform(0, 30, world.n_uavs), rng.uniform(0, 2 * np.pi, world.n_uavs))
        assert not out.had_task.any() and not out.served.any()
        assert not (out.offloaded.any() or out.local.any() or out.dropped.any())
        np.testing.assert_array_equal(out.total_j, out.move_j)
        expected = np.maximum(expected - 50e-6, p.battery_min_j)
        np.testing.assert_allclose(out.battery_j[mask], expected[mask], rtol=0, atol=1e-15)


@pytest.mark.parametrize("resample", [False, True])
def test_a_cluster_alone_sees_what_it_sees_in_the_fleet(resample):
    sc = scenario({**FLEET, "layout": {**FLEET["layout"], "battery_resample": resample}})
    net = build_network(sc)
    fleet = build_world(sc, net)
    n = fleet.n_uavs
    rng = np.random.default_rng(4)
    actions = rng.uniform(-1, 1, (sc.physics.horizon_slots, n, 2))
    key = 123456789
    fleet.reset(key)
    fleet_out = [fleet.step(*fleet.action_to_motion(a)) for a in actions]
    for k in range(n):
        alone = build_world(sc, net, clusters=np.array([k]))
        alone.reset(key)
        for t, a in enumerate(actions):
            out = alone.step(*alone.action_to_motion(a[k : k + 1]))
            ref = fleet_out[t]
            np.testing.assert_array_equal(out.had_task[0], ref.had_task[k])
            np.testing.assert_array_equal(out.battery_before_j[0], ref.battery_before_j[k])
            np.testing.assert_array_equal(out.battery_j[0], ref.battery_j[k])
            np.testing.assert_array_equal(out.position_m[0], ref.position_m[k])
            np.testing.assert_array_equal(out.served_index[0], ref.served_index[k])
            np.testing.assert_allclose(out.total_j[0], ref.total_j[k], rtol=1e-12)


def test_episode_keys_give_different_tasks():
    world = build_world(SCENARIOS["fleet"], network_of("fleet"))
    world.reset(1)
    a = world.tasks.copy()
    world.reset(2)
    b = world.tasks.copy()
    world.reset(1)
    np.testing.assert_array_equal(world.tasks, a)
    assert not np.array_equal(a, b)
    assert not np.any(a & ~world.mask)


def test_reset_restores_the_start():
    world = build_world(SCENARIOS["fleet"], network_of("fleet"))
    world.reset(3)
    start_pos, start_bat = world.position_m.copy(), world.battery_j.copy()
    for _ in range(5):
        world.step(np.full(world.n_uavs, 10.0), np.zeros(world.n_uavs))
    world.reset(3)
    assert world.slot == 0 and not world.done
    np.testing.assert_array_equal(world.position_m, start_pos)
    np.testing.assert_array_equal(world.battery_j, start_bat)


def test_initial_batteries_are_not_below_e_min():
    data = {
        **EXPLICIT,
        "layout": {
            **EXPLICIT["layout"],
            "battery_init_low_fraction": 0.0,
            "battery_init_high_fraction": 0.001,
        },
    }
    try:
        sc = scenario_from_dict(data)
    except ValueError as err:  # rejecting the scenario is a fix too
        assert "layout.battery_init_low_fraction" in str(err)
        return
    world = build_world(sc, build_network(sc))
    world.reset(0)
    assert np.all(world.battery_j[world.mask] >= sc.physics.battery_min_j)


# ------------------------------------------------------------------------------ reward and metrics
def test_reward_terms_on_a_hand_made_slot():
    """A slot set up by hand: UAV 0 over its lowest terminal, UAV 1 over another, UAV 2 far from
    everyone, UAV 3 flying out of its region; every terminal has a task."""
    sc = SCENARIOS["fleet"]
    net = network_of("fleet")
    world = build_world(sc, net)
    world.reset(0)
    mask = world.mask
    rng = np.random.default_rng(5)
    battery = np.where(mask, rng.uniform(100e-6, 700e-6, mask.shape), 0.0)
    sizes = mask.sum(axis=1)
    lowest = np.where(mask, battery, np.inf).argmin(axis=1)
    other = (lowest + 1) % sizes
    pos = world.position_m.copy()
    pos[0] = world.terminal_xy_m[0, lowest[0]]
    pos[1] = world.terminal_xy_m[1, other[1]]
    lo, hi = world.regions_m[:, :2], world.regions_m[:, 2:]
    corners = [np.array([x, y]) for x in (lo[2, 0], hi[2, 0]) for y in (lo[2, 1], hi[2, 1])]
    pos[2] = max(corners, key=lambda c: np.hypot(*(world.terminal_xy_m[2][mask[2]] - c).T).min())
    pos[3] = [hi[3, 0], 0.5 * (lo[3, 1] + hi[3, 1])]
    world.battery_j, world.tasks, world.position_m = battery, mask.copy(), pos
    speed, heading = np.array([0.0, 0.0, 0.0, 10.0]), np.zeros(4)
    before = SimpleNamespace(
        physics=sc.physics,
        position_m=pos,
        battery_j=battery,
        tasks=mask.copy(),
        mask=mask,
        regions_m=world.regions_m,
        terminal_xy_m=world.terminal_xy_m,
        n_uavs=4,
    )
    slot = world.step(speed, heading)
    check_slot(before, speed, heading, slot)
    assert list(slot.served[:3]) == [True, True, False]
    assert slot.served_index[0] == lowest[0] and slot.served_was_lowest[0]
    assert slot.served_index[1] == other[1] and not slot.served_was_lowest[1]
    assert slot.out_of_bound[3] and not slot.out_of_bound[:3].any()

    cfg = sc.reward
    terms = reward_terms(slot, cfg)
    weights = net.partition.weights
    for n in range(4):
        e = slot.battery_j[n][mask[n]]
        f_energy = (e.sum() ** 2 / (e.size * (e * e).sum())) * e.mean() * 1e6
        w = weights[world.index[n, slot.served_index[n]]] if slot.served[n] else 0.0
        bonus = (
            300.0
            if slot.served[n] and battery[n, slot.served_index[n]] == battery[n][mask[n]].min()
            else 0.0
        )
        charging = slot.charged_j[n] * 1e6 + bonus if slot.served[n] else 0.0
        assert terms.energy[n] == pytest.approx(-0.3 * slot.total_j[n], rel=1e-12)
        assert terms.fairness[n] == pytest.approx(1.0 * f_energy, rel=1e-9)
        assert terms.out_of_bound[n] == (-800.0 if n == 3 else 0.0)
        assert slot.served_weight[n] == pytest.approx(w, rel=1e-12)
        assert terms.bias[n] == pytest.approx(0.5 * 50.0 * w, rel=1e-12)
        assert terms.charging[n] == pytest.approx(charging, rel=1e-12)
        parts = [getattr(terms, t)[n] for t in TERMS]
        assert terms.total[n] == pytest.approx(sum(parts), rel=1e-12)
    assert terms.charging[0] > 300.0 and terms.charging[1] > 0.0 and terms.charging[2] == 0.0
    assert set(terms.as_dict()) == {*TERMS, "total"}
    # the weights are config keys
    other_cfg = cfg.model_copy(
        update={
            "energy_weight": 1.0,
            "bias_weight": 0.0,
            "charging_bonus": 0.0,
            "out_of_bound_penalty": 5.0,
            "fairness_weight": 2.0,
        }
    )
    t2 = reward_terms(slot, other_cfg)
    np.testing.assert_allclose(t2.energy, -slot.total_j)
    np.testing.assert_allclose(t2.bias, 0.0)
    np.testing.assert_allclose(t2.fairness, 2.0 * terms.fairness)
    assert t2.out_of_bound[3] == -5.0
    assert t2.charging[0] == pytest.approx(slot.charged_j[0] * 1e6)


@pytest.mark.parametrize("name", ["paper", "fleet"])
def test_reward_terms_over_episodes(name):
    sc = SCENARIOS[name]
    world = build_world(sc, network_of(name))
    world.reset(21)
    rng = np.random.default_rng(21)
    seen = set()
    while not world.done:
        before = world.battery_j.copy()
        out = world.step(*seek_actions(world, rng, 0.5))
        terms = reward_terms(out, sc.reward)
        lowest = np.where(out.mask, before, np.inf).min(axis=1)
        rows = np.arange(world.n_uavs)
        was_lowest = out.served & (before[rows, np.maximum(out.served_index, 0)] <= lowest)
        np.testing.assert_array_equal(out.served_was_lowest, was_lowest)
        np.testing.assert_allclose(terms.energy, -0.3 * out.total_j, rtol=1e-12)
        np.testing.assert_allclose(
            terms.fairness, ph.energy_objective_uj(out.battery_j, out.mask), rtol=1e-9
        )
        np.testing.assert_allclose(terms.out_of_bound, np.where(out.out_of_bound, -800.0, 0.0))
        np.testing.assert_allclose(terms.bias, 25.0 * out.served_weight, rtol=1e-12)
        np.testing.assert_allclose(
            terms.charging,
            np.where(out.served, out.charged_j * 1e6 + 300.0 * was_lowest, 0.0),
            rtol=1e-12,
        )
        np.testing.assert_allclose(terms.total, sum(getattr(terms, t) for t in TERMS), rtol=1e-12)
        seen.update(f"served_lowest={b}" for b in out.served_was_lowest[out.served])
    assert seen  # some service happened


@pytest.mark.parametrize("name", ["paper", "fleet", "fleet_busy_low"])
def test_episode_metrics_are_sums_of_slot_outcomes(name):
    sc = SCENARIOS[name]
    world = build_world(sc, network_of(name))
    world.reset(17)
    metrics = EpisodeMetrics(world.n_uavs)
    rng = np.random.default_rng(17)
    outs, terms = [], []
    while not world.done:
        out = world.step(*seek_actions(world, rng, 0.3))
        t = reward_terms(out, sc.reward)
        metrics.add(out, t)
        outs.append(out)
        terms.append(t)
    per = metrics.clusters()
    fleet = metrics.fleet()
    T = len(outs)

    def total(f):
        return np.sum([f(o) for o in outs], axis=0)

    np.testing.assert_allclose(per["return"], np.sum([t.total for t in terms], axis=0), rtol=1e-12)
    for term in TERMS:
        np.testing.assert_allclose(
            per[f"reward_{term}"], np.sum([getattr(t, term) for t in terms], axis=0), rtol=1e-12
        )
    np.testing.assert_allclose(per["energy_total_j"], total(lambda o: o.total_j), rtol=1e-12)
    for part in ENERGY_PARTS:
        np.testing.assert_allclose(
            per[f"energy_{part}"], total(lambda o, part=part: getattr(o, part)), rtol=1e-12
        )
    np.testing.assert_allclose(
        per["energy_total_j"], sum(per[f"energy_{p}"] for p in ENERGY_PARTS), rtol=1e-12
    )
    for fig, field in (
        ("tasks_offloaded", "offloaded"),
        ("tasks_local", "local"),
        ("tasks_dropped", "dropped"),
    ):
        np.testing.assert_array_equal(
            per[fig], total(lambda o, field=field: getattr(o, field).sum(axis=1))
        )
    np.testing.assert_array_equal(per["served_slots"], total(lambda o: o.served))
    np.testing.assert_array_equal(per["out_of_bound_slots"], total(lambda o: o.out_of_bound))
    np.testing.assert_array_equal(per["timing_violations"], total(lambda o: o.timing_violation))
    np.testing.assert_array_equal(per["slots"], T)
    tasks = total(lambda o: o.had_task.sum(axis=1))
    np.testing.assert_array_equal(
        per["tasks_offloaded"] + per["tasks_local"] + per["tasks_dropped"], tasks
    )
    means = [[o.battery_j[n][o.mask[n]].mean() * 1e6 for n in range(world.n_uavs)] for o in outs]
    np.testing.assert_allclose(per["mean_energy_uj"], np.mean(means, axis=0), rtol=1e-12)
    jains = np.array([ph.jain_index(o.battery_j, o.mask) for o in outs])
    np.testing.assert_allclose(per["jain"], jains.mean(axis=0), rtol=1e-12)
    last = outs[-1]
    np.testing.assert_allclose(
        per["final_energy_uj"],
        [last.battery_j[n][last.mask[n]].mean() * 1e6 for n in range(world.n_uavs)],
        rtol=1e-12,
    )
    np.testing.assert_allclose(per["final_jain"], jains[-1], rtol=1e-12)
    n_sizes = last.mask.sum(axis=1)
    assert np.all(per["jain"] >= 1 / n_sizes - 1e-12) and np.all(per["jain"] <= 1 + 1e-12)
    # fleet-wide: sums over clusters; energy and fairness over every terminal at once
    assert fleet["return"] == pytest.approx(per["return"].sum())
    assert fleet["energy_total_j"] == pytest.approx(per["energy_total_j"].sum())
    assert fleet["slots"] == T
    everyone = [o.battery_j[o.mask] for o in outs]
    assert fleet["mean_energy_uj"] == pytest.approx(
        np.mean([e.mean() for e in everyone]) * 1e6, rel=1e-12
    )
    assert fleet["jain"] == pytest.approx(np.mean([ph.jain_index(e) for e in everyone]), rel=1e-12)
    assert 1 / last.mask.sum() - 1e-12 <= fleet["final_jain"] <= 1 + 1e-12
    assert fleet["return_per_uav"] == pytest.approx(fleet["return"] / world.n_uavs)
