"""PolicyMap (shared / independent) and make_learner's configuration handling."""

import gymnasium as gym
import numpy as np
import pytest

from agents import ALGORITHMS, PolicyMap, make_learner, with_agent_id
from agents.config import preset

OBS = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
ACT = gym.spaces.Box(np.array([0.0, -2.0], np.float32), np.array([1.0, 2.0], np.float32))
AGENTS = ["uav_0", "uav_1", "uav_2"]
SMALL = {"actor_hidden": (8,), "critic_hidden": (8,), "batch_size": 8, "learning_starts": 6}


def _step_dicts(rng):
    obs = {a: rng.uniform(-1, 1, 3).astype(np.float32) for a in AGENTS}
    nxt = {a: rng.uniform(-1, 1, 3).astype(np.float32) for a in AGENTS}
    rew = {a: float(rng.normal()) for a in AGENTS}
    term = {a: False for a in AGENTS}
    trunc = {a: False for a in AGENTS}
    return obs, rew, nxt, term, trunc


@pytest.mark.parametrize("id_in_obs", [False, True])
def test_shared_uses_one_learner_and_one_buffer(id_in_obs):
    space = with_agent_id(OBS, len(AGENTS)) if id_in_obs else OBS
    calls = []

    def make(n):
        calls.append(n)
        return make_learner("sac", space, ACT, num_envs=n, overrides=SMALL)

    pm = PolicyMap(AGENTS, "shared", make, id_in_obs=id_in_obs)
    assert calls == [3] and list(pm.learners) == ["shared"]
    assert pm.learner_for("uav_0") is pm.learner_for("uav_2")
    rng = np.random.default_rng(0)
    for _ in range(4):
        obs, rew, nxt, term, trunc = _step_dicts(rng)
        actions = pm.act(obs)
        assert set(actions) == set(AGENTS)
        for a in AGENTS:
            assert actions[a].shape == (2,) and actions[a].dtype == np.float32
            assert ACT.contains(actions[a])
        pm.observe(obs, actions, rew, nxt, term, trunc)
        pm.update()
    learner = pm.learner_for("uav_1")
    assert len(learner.buffer) == 12 and learner.num_timesteps == 12
    assert pm.update() != {} or learner.n_updates > 0
    if id_in_obs:
        stored = learner.buffer.obs[:4, :, 3:]  # one-hot agent index appended, per stream
        np.testing.assert_array_equal(stored, np.broadcast_to(np.eye(3), (4, 3, 3)))


def test_id_in_obs_needs_a_widened_space():
    pm = PolicyMap(AGENTS, "shared", lambda n: make_learner("sac", OBS, ACT, n), id_in_obs=True)
    with pytest.raises(ValueError, match="with_agent_id"):
        pm.act(_step_dicts(np.random.default_rng(0))[0])


def test_independent_has_one_learner_per_agent(tmp_path):
    pm = PolicyMap(
        AGENTS, "independent", lambda n: make_learner("td3", OBS, ACT, num_envs=n, overrides=SMALL)
    )
    assert list(pm.learners) == AGENTS
    assert len({id(pm.learner_for(a)) for a in AGENTS}) == 3
    assert all(lr.num_envs == 1 for lr in pm.learners.values())
    rng = np.random.default_rng(1)
    for _ in range(8):
        obs, rew, nxt, term, trunc = _step_dicts(rng)
        actions = pm.act(obs, episode_start={"uav_0": True})
        assert {a: v.shape for a, v in actions.items()} == {a: (2,) for a in AGENTS}
        pm.observe(obs, actions, rew, nxt, term, trunc)
        out = pm.update()
    assert any(k.startswith("uav_2/losses/") for k in out)
    pm.save(tmp_path / "pm", include_buffer=True)
    again = PolicyMap(
        AGENTS,
        "independent",
        lambda n: make_learner("td3", OBS, ACT, num_envs=n, overrides=SMALL, seed=5),
    )
    again.load(tmp_path / "pm")
    obs = _step_dicts(rng)[0]
    a1, a2 = pm.act(obs, deterministic=True), again.act(obs, deterministic=True)
    for a in AGENTS:
        np.testing.assert_array_equal(a1[a], a2[a])


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_every_algorithm_acts_in_bounds_on_a_batch(algo):
    learner = make_learner(
        algo,
        OBS,
        ACT,
        num_envs=5,
        overrides={"learning_starts": 0} if algo != "ppo" else None,
        horizon=30,
    )
    obs = np.random.default_rng(0).uniform(-1, 1, (5, 3)).astype(np.float32)
    for det in (False, True):
        a = learner.act(obs, deterministic=det, episode_start=np.ones(5, bool))
        assert a.shape == (5, 2) and a.dtype == np.float32
        assert (a >= ACT.low).all() and (a <= ACT.high).all()


def test_unknown_override_is_one_line_error():
    with pytest.raises(ValueError) as err:
        make_learner("sac_sk", OBS, ACT, overrides={"learning_rat": 1e-3})
    assert str(err.value) == "agent.learning_rat: unknown hyperparameter for sac_sk"
    with pytest.raises(ValueError, match="agent.n_steps: unknown hyperparameter for td3"):
        make_learner("td3", OBS, ACT, overrides={"n_steps": 5})


def test_presets():
    paper = preset("sac_sk", "paper")
    assert (paper.gamma, paper.actor_lr, paper.critic_lr, paper.batch_size, paper.tau) == (
        0.92,
        3e-4,
        1e-3,
        1024,
        5e-3,
    )
    assert (paper.buffer_size, paper.policy_frequency, paper.alpha, paper.autotune) == (
        1_000_000,
        2,
        0.2,
        True,
    )
    assert (paper.network, paper.actor_sru_hidden, paper.actor_kan) == ("sru_kan", 128, (256, 256))
    assert (paper.critic_sru_hidden, paper.critic_sru_layers) == (128, 2)
    cpu = preset("sac_sk")
    assert cpu.network == "sru_kan" and cpu.actor_sru_hidden < paper.actor_sru_hidden
    ddpg = preset("ddpg")
    assert (ddpg.n_critics, ddpg.policy_noise, ddpg.policy_frequency) == (1, 0.0, 1)
    assert preset("sac", overrides={"actor_hidden": [32, 32]}).actor_hidden == (32, 32)
    learner = make_learner("sac_sk", OBS, ACT, profile="paper", horizon=30)
    assert learner.config.batch_size == 1024
    assert learner.config.window == 31  # the whole episode, its final bootstrap window included
    assert (paper.critic_kan, paper.critic_head, paper.window) == ((128,), "kan", None)
    assert preset("sac").window == 1 and preset("sac").critic_head == "linear"


def test_whole_episode_window_needs_the_episode_length():
    with pytest.raises(ValueError, match="agent.window: the whole-episode window needs"):
        make_learner("sac_sk", OBS, ACT)
    assert make_learner("sac_sk", OBS, ACT, overrides={"window": 1}).config.window == 1


def test_independent_batched_is_one_learner_with_a_member_per_agent(tmp_path):
    seeds = {"uav_0": 3, "uav_1": 9, "uav_2": 4}

    def members(agents):
        return make_learner(
            "sac",
            OBS,
            ACT,
            num_envs=1,
            overrides=SMALL,
            members=len(agents),
            seeds=[seeds[a] for a in agents],
        )

    pm = PolicyMap(AGENTS, "independent", lambda n: None, make_members=members)
    assert list(pm.learners) == ["independent"] and pm.learner_for("uav_1").members == 3
    rng = np.random.default_rng(1)
    for _ in range(8):
        obs, rew, nxt, term, trunc = _step_dicts(rng)
        actions = pm.act(obs, episode_start={"uav_0": True})
        pm.observe(obs, actions, rew, nxt, term, trunc)
        out = pm.update()
    assert {k.split("/")[0] for k in out} == set(AGENTS)
    assert pm.num_timesteps == 24
    # an agent alone gets the action its member gives with every agent present
    obs = _step_dicts(rng)[0]
    full = pm.act(obs, deterministic=True)
    alone = pm.act({"uav_2": obs["uav_2"]}, deterministic=True)
    assert list(alone) == ["uav_2"]
    np.testing.assert_array_equal(alone["uav_2"], full["uav_2"])
    pm.save(tmp_path / "pm", include_buffer=True)
    again = PolicyMap(AGENTS, "independent", lambda n: None, make_members=members)
    again.load(tmp_path / "pm")
    np.testing.assert_array_equal(again.act(obs, deterministic=True)["uav_0"], full["uav_0"])
