"""The learner-facing switches of the env face: action coding, terminal order, reward scale."""

from __future__ import annotations

import numpy as np
import pytest

from agents import make_learner
from multiswipt.actions import action_from_motion, motion_from_action
from multiswipt.envs import fleet_v0
from multiswipt.heuristics import HEURISTIC_NAMES, make_heuristic

V_MAX = 30.0
FLEET = {
    "layout": {"kind": "blobs", "blob_counts": [6, 4, 3], "n_background": 2, "seed": 3},
    "fleet": {"n_uavs": 3},
    "observation": {"mode": "rich"},
    "physics": {"horizon_slots": 12},
}


def test_polar_coding_is_the_papers():
    speed, heading = motion_from_action(
        np.array([[-1.0, -1.0], [0.0, 0.0], [1.0, 0.5]]), "polar", V_MAX
    )
    np.testing.assert_allclose(speed, [0.0, 15.0, 30.0])
    np.testing.assert_allclose(heading, [0.0, np.pi, 1.5 * np.pi])


def test_velocity_coding_reads_the_velocity_over_v_max():
    speed, heading = motion_from_action(
        np.array([[0.5, 0.0], [0.0, -0.2], [1.0, 1.0], [0.0, 0.0]]), "velocity", V_MAX
    )
    # The corner of the square flies at v_max, not sqrt(2) v_max.
    np.testing.assert_allclose(speed, [15.0, 6.0, 30.0, 0.0])
    np.testing.assert_allclose(heading, [0.0, 1.5 * np.pi, 0.25 * np.pi, 0.0])


@pytest.mark.parametrize("mode", ["polar", "velocity"])
def test_codings_round_trip(mode):
    rng = np.random.default_rng(0)
    speed = rng.uniform(0.0, V_MAX, 200)
    heading = rng.uniform(0.0, 2.0 * np.pi, 200)
    back_speed, back_heading = motion_from_action(
        action_from_motion(speed, heading, mode, V_MAX), mode, V_MAX
    )
    np.testing.assert_allclose(back_speed, speed, atol=1e-4)
    # Compare headings on the circle (0 and 2 pi are one heading).
    np.testing.assert_allclose(np.cos(back_heading - heading), 1.0, atol=1e-9)


def test_unknown_coding_names_the_field():
    with pytest.raises(ValueError, match="action.mode"):
        motion_from_action(np.zeros((1, 2)), "cartesian", V_MAX)


def _episode(env, controller, seed: int) -> tuple[float, np.ndarray]:
    obs, _ = env.reset(seed=seed)
    agents = env.possible_agents
    total, trail = 0.0, []
    while env.agents:
        act = controller.act(np.stack([obs[a] for a in agents]))
        obs, rew, *_ = env.step({a: act[i] for i, a in enumerate(agents)})
        total += sum(rew.values())
        trail.append(env.core.world.position_m.copy())
    return total, np.stack(trail)


# The oracle searches the simulator exactly, so a float32 difference between the codings of one
# motion (about 1e-6 m) can change its plan where it matters to the simulator, e.g. a terminal on
# the region's edge, which a 1e-15 m overshoot makes out of bound. tests/test_oracle.py checks it
# in each coding against triage instead. The rollout scores moves on the simulator too.
@pytest.mark.parametrize("name", [n for n in HEURISTIC_NAMES if n not in ("oracle", "rollout")])
def test_heuristics_fly_the_same_under_either_coding(name):
    polar = fleet_v0.parallel_env(scenario=FLEET)
    velocity = fleet_v0.parallel_env(scenario={**FLEET, "action": {"mode": "velocity"}})
    for seed in (0, 1):
        ret_p, trail_p = _episode(polar, make_heuristic(name, polar.core, seed=5), seed)
        ret_v, trail_v = _episode(velocity, make_heuristic(name, velocity.core, seed=5), seed)
        np.testing.assert_allclose(trail_v, trail_p, atol=1e-4)
        assert ret_v == pytest.approx(ret_p, rel=1e-6)


def test_battery_order_puts_the_lowest_first_and_padding_last():
    by_index = fleet_v0.parallel_env(scenario=FLEET)
    by_battery = fleet_v0.parallel_env(
        scenario={**FLEET, "observation": {"mode": "rich", "order": "battery"}}
    )
    obs_i, _ = by_index.reset(seed=4)
    obs_b, _ = by_battery.reset(seed=4)
    world = by_battery.core.world
    for n, agent in enumerate(by_battery.possible_agents):
        feats_i = obs_i[agent][3:].reshape(world.width, 5)
        feats_b = obs_b[agent][3:].reshape(world.width, 5)
        present = int(world.mask[n].sum())
        batteries = feats_b[:present, 2]
        assert np.all(np.diff(batteries) >= 0)
        assert batteries[0] == pytest.approx(
            world.battery_j[n][world.mask[n]].min() / world.physics.battery_max_j
        )
        assert np.all(feats_b[present:] == 0.0)
        # The same terminal rows, reordered; the UAV's own features are untouched.
        np.testing.assert_array_equal(np.sort(feats_b, axis=0), np.sort(feats_i, axis=0))
        np.testing.assert_array_equal(obs_b[agent][:3], obs_i[agent][:3])


def test_reward_scale_scales_the_stored_rewards():
    import gymnasium as gym

    obs_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    act_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    learner = make_learner(
        "sac", obs_space, act_space, overrides={"reward_scale": 0.01, "learning_starts": 10}
    )
    obs = np.zeros((1, 3), np.float32)
    learner.observe(obs, np.zeros((1, 2), np.float32), np.array([250.0]), obs, [False], [False])
    assert learner.buffer.rewards[0, 0] == pytest.approx(2.5)


def test_servable_order_puts_terminals_that_can_pay_an_offload_first():
    env = fleet_v0.parallel_env(
        scenario={**FLEET, "observation": {"mode": "rich", "order": "servable"}}
    )
    env.reset(seed=4)
    core = env.core
    world = core.world
    e_max = world.physics.battery_max_j
    # Drain two terminals of UAV 0 below what an offload costs: they must move behind the others.
    present = np.flatnonzero(world.mask[0])
    world.battery_j[0, present[:2]] = 0.5 * core.alive_j
    feats = core.observations()[0, 3:].reshape(world.width, 5)
    n = len(present)
    battery_j = feats[:n, 2] * e_max
    servable = battery_j >= core.alive_j
    assert servable[: n - 2].all() and not servable[n - 2 :].any()
    assert np.all(np.diff(battery_j[: n - 2]) >= -1e-6)
    assert battery_j[0] == pytest.approx(world.battery_j[0, present[2:]].min(), rel=1e-6)


def test_rank_feature_is_the_battery_rank_over_the_cluster_size():
    env = fleet_v0.parallel_env(scenario={**FLEET, "observation": {"mode": "rich", "rank": True}})
    obs, _ = env.reset(seed=2)
    world = env.core.world
    assert env.observation_space("uav_0").shape == (3 + 6 * world.width,)
    for n, agent in enumerate(env.possible_agents):
        feats = obs[agent][3:].reshape(world.width, 6)
        present = np.flatnonzero(world.mask[n])
        expected = np.argsort(np.argsort(world.battery_j[n, present])) / max(len(present) - 1, 1)
        np.testing.assert_allclose(feats[present, 5], expected, atol=1e-7)
        assert np.all(feats[~world.mask[n], 5] == 0.0)


RESIDUAL = {**FLEET, "action": {"mode": "velocity", "residual": "triage", "residual_scale": 0.5}}


class _Constant:
    def __init__(self, n: int, action: tuple[float, float]) -> None:
        self.action = np.tile(np.asarray(action, dtype=np.float32), (n, 1))

    def act(self, obs, deterministic=True, episode_start=None):
        return self.action


def test_the_residual_adds_its_scaled_velocity_to_triages():
    from multiswipt.heuristics import triage_actions

    env = fleet_v0.parallel_env(scenario=RESIDUAL)
    env.reset(seed=0)
    core = env.core
    start = core.world.position_m.copy()
    rule = triage_actions(core.world, "velocity").astype(float)
    nudge = np.array([0.2, -0.1])
    env.step({a: nudge.astype(np.float32) for a in env.possible_agents})
    flown = np.clip(rule + 0.5 * nudge, -1.0, 1.0)
    speed = np.minimum(np.hypot(flown[:, 0], flown[:, 1]), 1.0) * core.world.physics.max_speed_mps
    heading = np.arctan2(flown[:, 1], flown[:, 0])
    expect = start + (speed * core.world.physics.slot_s)[:, None] * np.stack(
        [np.cos(heading), np.sin(heading)], axis=1
    )
    regions = core.world.regions_m
    # A move that would leave its region is refused (an out-of-bound slot): compare the rest.
    inside = np.all((expect >= regions[:, :2]) & (expect <= regions[:, 2:]), axis=1)
    assert inside.sum() >= 2
    np.testing.assert_allclose(core.world.position_m[inside], expect[inside], atol=1e-4)


SNAP = {**FLEET, "action": {"mode": "velocity", "snap": "terminal"}}


@pytest.mark.parametrize("mode", ["velocity", "polar"])
def test_a_snapped_action_flies_onto_the_terminal_nearest_its_aim(mode):
    env = fleet_v0.parallel_env(scenario={**SNAP, "action": {"mode": mode, "snap": "terminal"}})
    env.reset(seed=0)
    w = env.core.world
    v_tau = w.physics.max_speed_mps * w.physics.slot_s
    rows = np.arange(w.n_uavs)
    target = np.argmax(w.mask, axis=1)  # each cluster's first terminal
    goal = w.terminal_xy_m[rows, target]
    # Aim 0.4 m off each target (terminals here are at least 3 m apart), within one slot's flight
    # where the target is that close: the UAV lands on the terminal, not on the aim.
    aim = goal + 0.4
    offset = aim - w.position_m
    dist = np.hypot(offset[:, 0], offset[:, 1])
    speed, heading = (
        np.minimum(dist, v_tau) / w.physics.slot_s,
        np.arctan2(offset[:, 1], offset[:, 0]),
    )
    actions = action_from_motion(speed, np.mod(heading, 2 * np.pi), mode, w.physics.max_speed_mps)
    start = w.position_m.copy()
    env.step({a: actions[i] for i, a in enumerate(env.possible_agents)})
    near = dist <= v_tau
    assert near.any()
    np.testing.assert_allclose(w.position_m[near], goal[near], atol=1e-4)
    # A target beyond one slot's flight is approached at v_max along the line to it.
    far = ~near
    travelled = np.hypot(*(w.position_m[far] - start[far]).T)
    np.testing.assert_allclose(travelled, v_tau, rtol=1e-5)


ANCHORED = {
    **FLEET,
    "action": {"mode": "velocity", "snap": "terminal", "residual": "triage", "residual_scale": 1.0},
}


@pytest.mark.parametrize("scenario", [RESIDUAL, ANCHORED], ids=["residual", "anchored snap"])
def test_the_zero_action_on_triage_flies_triage_exactly(scenario):
    plain = fleet_v0.parallel_env(scenario={**FLEET, "action": {"mode": "velocity"}})
    on_rule = fleet_v0.parallel_env(scenario=scenario)
    for seed in (0, 1):
        ret_t, trail_t = _episode(plain, make_heuristic("triage", plain.core, seed=5), seed)
        ret_z, trail_z = _episode(on_rule, _Constant(on_rule.core.n_uavs, (0.0, 0.0)), seed)
        np.testing.assert_array_equal(trail_z, trail_t)
        assert ret_z == ret_t


def test_an_anchored_snap_names_the_terminal_nearest_triages_goal_moved_by_the_action():
    from multiswipt.heuristics import triage_targets

    env = fleet_v0.parallel_env(scenario=ANCHORED)
    env.reset(seed=0)
    w = env.core.world
    rows = np.arange(w.n_uavs)
    target = triage_targets(w)
    assert np.all(target >= 0)
    v_tau = w.physics.max_speed_mps * w.physics.slot_s
    # for each UAV, another terminal of its cluster: aim at it from triage's target
    other = np.array(
        [np.flatnonzero(w.mask[n] & (np.arange(w.width) != target[n]))[0] for n in rows]
    )
    offset = w.terminal_xy_m[rows, other] - w.terminal_xy_m[rows, target]
    reach = np.hypot(offset[:, 0], offset[:, 1]) < 0.9 * v_tau  # offsets within the action's range
    assert reach.any()
    actions = np.where(reach[:, None], offset / v_tau, 0.0).astype(np.float32)
    start = w.position_m.copy()
    motion = env.core.coded_motion(actions)
    speed, heading = w.action_to_motion(motion, "velocity")
    step = (speed * w.physics.slot_s)[:, None] * np.stack([np.cos(heading), np.sin(heading)], 1)
    goal = np.where(reach[:, None], w.terminal_xy_m[rows, other], w.terminal_xy_m[rows, target])
    # the flight heads for the named terminal (all the way when it is within one slot's reach)
    gap = goal - start
    want = gap * np.minimum(1.0, v_tau / np.maximum(np.hypot(gap[:, 0], gap[:, 1]), 1e-9))[:, None]
    np.testing.assert_allclose(step, want, atol=1e-4)


def test_the_triage_feature_flags_the_rules_target():
    from multiswipt.heuristics import triage_targets

    env = fleet_v0.parallel_env(scenario={**FLEET, "observation": {"mode": "rich", "triage": True}})
    obs, _ = env.reset(seed=0)
    core = env.core
    assert core.features[-1] == "triage"
    f = len(core.features)
    target = triage_targets(core.world)
    for n, agent in enumerate(env.possible_agents):
        flags = obs[agent][3:].reshape(-1, f)[:, -1]
        want = np.zeros(core.world.width)
        if target[n] >= 0:
            want[target[n]] = 1.0
        np.testing.assert_array_equal(flags, want)


def test_rules_on_residual_and_snapped_scenarios_fly_their_own_motions():
    from multiswipt.config import scenario_from_dict
    from multiswipt.network import build_network
    from multiswipt.orchestration.run.evaluation import evaluate_controller, heuristic_factory

    plain = scenario_from_dict({**FLEET, "action": {"mode": "velocity"}})
    for name in ("triage", "greedy"):
        figures = [
            evaluate_controller(s, build_network(s), heuristic_factory(name, 5), [0, 1])["fleet"]
            for s in (plain, scenario_from_dict(RESIDUAL), scenario_from_dict(SNAP))
        ]
        assert figures[1]["return"] == figures[0]["return"] == figures[2]["return"]


def test_a_residual_needs_velocity_actions():
    from multiswipt.config import ScenarioError, scenario_from_dict

    with pytest.raises((ScenarioError, ValueError), match=r"action\.residual.*mode: velocity"):
        scenario_from_dict({**FLEET, "action": {"mode": "polar", "residual": "triage"}})
