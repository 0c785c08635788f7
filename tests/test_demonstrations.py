"""Demonstrations: a rule's moves coded as the agent actions that fly them, its episodes played
as training observes them, and the share of each minibatch drawn from them."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents import make_learner
from multiswipt.config import scenario_from_dict
from multiswipt.demonstrations import demonstration_seed, play_demonstrations
from multiswipt.envs.core import HOVER, RULE_MOVE
from multiswipt.envs.fleet_v0 import FleetEnv
from multiswipt.heuristics import move_towards, triage_targets
from multiswipt.network import build_network
from multiswipt.orchestration.jobs import episode_seed
from multiswipt.orchestration.run.evaluation import evaluate_baselines
from tests.helpers import SMALL_FLEET

CODINGS = {
    "polar": {"mode": "polar"},
    "velocity": {"mode": "velocity"},
    "residual": {"mode": "velocity", "residual": "triage"},
    "snap": {"mode": "velocity", "snap": "terminal"},
    "anchored snap": {"mode": "velocity", "snap": "terminal", "residual": "triage"},
}


def _scenario(action: dict, **extra):
    return scenario_from_dict(
        {**SMALL_FLEET, "observation": {"mode": "rich"}, "action": action, **extra}
    )


def _motion_to(core, goal: np.ndarray) -> np.ndarray:
    w = core.world
    xy = w.terminal_xy_m[np.arange(core.n_uavs), goal]
    return move_towards(w.position_m, xy, w.physics.max_speed_mps, 1.0, mode=core.action_mode)


@pytest.mark.parametrize("coding", list(CODINGS))
def test_an_action_for_a_goal_flies_that_goal_wherever_it_says_so(coding) -> None:
    env = FleetEnv(_scenario(CODINGS[coding]))
    env.reset(seed=5)
    core, w = env.core, env.core.world
    exact_count = 0
    for k in range(w.width):
        goal = np.full(core.n_uavs, k)
        real = w.mask[:, k]
        actions, exact = core.action_for_goal(goal)
        flown = core.coded_motion(actions)
        np.testing.assert_allclose(flown[exact], _motion_to(core, goal)[exact], atol=1e-5)
        assert not (exact & ~real).any() or coding in ("polar", "velocity", "residual")
        exact_count += int((exact & real).sum())
    if coding in ("polar", "velocity", "residual"):
        # the codings without the snap fly every move, the residual within its clip here
        assert exact_count == int(w.mask.sum())
    else:
        assert 0 < exact_count <= int(w.mask.sum())
    rule, rule_exact = core.action_for_goal(np.full(core.n_uavs, RULE_MOVE))
    assert rule_exact.all()
    if core.residual is not None:
        np.testing.assert_array_equal(rule, np.zeros((core.n_uavs, 2), np.float32))
    hover, hover_exact = core.action_for_goal(np.full(core.n_uavs, HOVER))
    if not core.snap:
        speed, _ = w.action_to_motion(core.coded_motion(hover), core.action_mode)
        assert hover_exact.all() and np.allclose(speed, 0.0)


def test_the_anchored_snap_cannot_name_a_terminal_beyond_its_reach() -> None:
    env = FleetEnv(_scenario({**CODINGS["anchored snap"], "residual_scale": 0.1}))
    env.reset(seed=5)
    core, w = env.core, env.core.world
    rows = np.arange(core.n_uavs)
    target = triage_targets(w)
    anchor = np.where(
        (target >= 0)[:, None], w.terminal_xy_m[rows, np.maximum(target, 0)], w.position_m
    )
    gap = np.hypot(*(w.terminal_xy_m - anchor[:, None, :]).transpose(2, 0, 1))
    # the aim moves at most reach = residual_scale v_max tau from the anchor, itself a candidate:
    # a terminal more than 2 reach from the anchor is never the nearest candidate to the aim
    reach = core.residual_scale * w.physics.max_speed_mps * w.physics.slot_s
    far = w.mask & (gap > 2 * reach)
    assert far.any()
    for u, k in zip(*np.nonzero(far), strict=True):
        goal = np.where(rows == u, k, RULE_MOVE)
        assert not core.action_for_goal(goal)[1][u]


def test_triage_demonstrations_are_triage_episodes_at_the_anchor() -> None:
    sc = _scenario(CODINGS["anchored snap"])
    network = build_network(sc)
    steps = play_demonstrations(FleetEnv(sc, network=network), "triage", 2, train_seed=4)
    horizon = sc.physics.horizon_slots
    assert len(steps) == 2 * horizon
    for _obs, actions, *_ in steps:
        np.testing.assert_array_equal(np.stack(list(actions.values())), 0.0)
    returns = [
        sum(sum(s[2].values()) for s in steps[e * horizon : (e + 1) * horizon]) for e in (0, 1)
    ]
    seeds = [demonstration_seed(4, e) for e in (0, 1)]
    for e, seed in enumerate(seeds):
        triage = evaluate_baselines(sc, network, [seed], ["triage"])["triage"]["fleet"]
        assert returns[e] == pytest.approx(triage["return"], rel=1e-9)
    # their own stream: neither a training episode nor an evaluation seed
    assert not set(seeds) & {episode_seed(4, e) for e in range(1000)}
    assert not set(seeds) & set(sc.eval.seed_list)


def test_rollout_demonstrations_are_the_rollouts_episodes_where_every_move_flies() -> None:
    # the velocity coding flies every move of the rollout's move set: its episodes unchanged
    sc = _scenario(CODINGS["velocity"], physics={"horizon_slots": 8})
    network = build_network(sc)
    steps = play_demonstrations(FleetEnv(sc, network=network), "rollout", 1, train_seed=0)
    demo_return = sum(sum(s[2].values()) for s in steps)
    seed = demonstration_seed(0, 0)
    rollout = evaluate_baselines(sc, network, [seed], ["rollout"])["rollout"]["fleet"]
    triage = evaluate_baselines(sc, network, [seed], ["triage"])["triage"]["fleet"]
    assert demo_return == pytest.approx(rollout["return"], rel=1e-9)
    assert demo_return != pytest.approx(triage["return"], rel=1e-6)  # it left triage somewhere


OBS = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
ACT = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)


def test_each_minibatch_draws_its_demo_fraction_from_each_members_demonstrations() -> None:
    over = {
        "learning_starts": 0,
        "batch_size": 16,
        "demo_fraction": 0.25,
        "reward_scale": 0.5,
        "actor_hidden": (8,),
        "critic_hidden": (8,),
    }
    lr = make_learner("sac", OBS, ACT, num_envs=2, overrides=over, members=2, seeds=[1, 2])
    with pytest.raises(ValueError, match="set_demonstrations: obs of shape"):
        lr.set_demonstrations(*(np.zeros((3, 2, 3)),) * 6)
    for _ in range(5):  # the learner's own transitions: obs +0.5, reward 2
        ones = np.full((4, 3), 0.5, np.float32)
        lr.observe(ones, np.zeros((4, 2)), np.full(4, 2.0), ones, np.zeros(4), np.zeros(4))
    # demonstrations of 7 steps over the 4 streams; member m's streams carry obs -(m + 1) / 4
    member = np.repeat([1.0, 2.0], 2)[None, :, None]
    demo_obs = np.broadcast_to(-member / 4, (7, 4, 3)).astype(np.float32)
    lr.set_demonstrations(
        demo_obs,
        np.zeros((7, 4, 2)),
        np.full((7, 4), 8.0),
        demo_obs,
        np.zeros((7, 4)),
        np.zeros((7, 4)),
    )
    batch = lr._sample()
    obs = batch["obs"][:, :, 0, 0]  # (M, B)
    assert obs.shape == (2, 16)
    np.testing.assert_array_equal(obs[:, :12], 0.5)
    np.testing.assert_array_equal(obs[0, 12:], -0.25)
    np.testing.assert_array_equal(obs[1, 12:], -0.5)
    np.testing.assert_array_equal(batch["rewards"][:, :12], 1.0)  # rewards times reward_scale
    np.testing.assert_array_equal(batch["rewards"][:, 12:], 4.0)
    losses = lr.update()  # gradient steps on the mixed minibatches
    assert losses and all(np.isfinite(v) for v in losses.values())

    off = make_learner("sac", OBS, ACT, num_envs=4, seed=1, overrides={**over, "demo_fraction": 0})
    with pytest.raises(ValueError, match="demo_fraction is 0"):
        off.set_demonstrations(demo_obs, *(np.zeros((7, 4)),) * 5)


#: A small SAC learning from mixed minibatches at once, for the cloning tests.
CLONING = {
    "learning_starts": 0,
    "batch_size": 32,
    "demo_fraction": 0.5,
    "policy_frequency": 1,
    "actor_hidden": (16,),
    "critic_hidden": (16,),
    "actor_lr": 3e-3,
}


def _cloning_demos():
    """50 demonstrations of the action (0.6, -0.4) in random states: rng, obs, actions, zeros."""
    rng = np.random.default_rng(0)
    demo_obs = rng.uniform(-1, 1, (50, 1, 3)).astype(np.float32)
    demo_act = np.broadcast_to(np.float32([0.6, -0.4]), (50, 1, 2))
    return rng, demo_obs, demo_act, np.zeros((50, 1))


@pytest.mark.slow
def test_behaviour_cloning_pulls_the_policy_to_the_demonstrated_actions() -> None:
    over = CLONING
    rng, demo_obs, demo_act, zeros = _cloning_demos()
    gaps = {}
    for weight in (0.0, 10.0):
        lr = make_learner(
            "sac", OBS, ACT, num_envs=1, seed=2, overrides={**over, "demo_bc": weight}
        )
        lr.set_demonstrations(demo_obs, demo_act, zeros, demo_obs, zeros, zeros)
        for _ in range(400):  # own transitions: random actions, no reward
            o = rng.uniform(-1, 1, (1, 3)).astype(np.float32)
            lr.observe(o, rng.uniform(-1, 1, (1, 2)), np.zeros(1), o, np.zeros(1), np.zeros(1))
            losses = lr.update()
        own = lr.act(demo_obs[:, 0], deterministic=True, episode_start=np.ones(50, bool))
        gaps[weight] = float(np.abs(own - demo_act[:, 0]).max())
        assert ("losses/demo_bc" in losses) == (weight > 0)
    assert gaps[10.0] < 0.1 < gaps[0.0]


@pytest.mark.slow
def test_normalised_cloning_holds_against_a_large_q_scale() -> None:
    """Rewards of 1000 a_0 pull the policy's a_0 to 1, away from the demonstrated 0.6: with the
    cloning weight in raw Q units the Q term wins, with TD3+BC's 1 / mean|Q| it does not."""
    over = {**CLONING, "demo_bc": 10.0}
    rng, demo_obs, demo_act, zeros = _cloning_demos()
    gaps, scales = {}, {}
    for normalise in (False, True):
        lr = make_learner(
            "sac", OBS, ACT, num_envs=1, seed=2, overrides={**over, "demo_bc_normalise": normalise}
        )
        lr.set_demonstrations(demo_obs, demo_act, 1000 * 0.6 + zeros, demo_obs, zeros, zeros)
        for _ in range(600):
            o = rng.uniform(-1, 1, (1, 3)).astype(np.float32)
            a = rng.uniform(-1, 1, (1, 2))
            lr.observe(o, a, 1000 * a[:, 0], o, np.zeros(1), np.zeros(1))
            losses = lr.update()
        own = lr.act(demo_obs[:, 0], deterministic=True, episode_start=np.ones(50, bool))
        gaps[normalise] = float(np.abs(own[:, 0] - 0.6).mean())
        scales[normalise] = losses.get("losses/q_abs")
    assert scales[False] is None and float(scales[True]) > 10
    assert gaps[True] < 0.15 < gaps[False]


@pytest.mark.slow
def test_pretraining_clones_the_demonstrations_once_before_the_first_update() -> None:
    rng, demo_obs, demo_act, zeros = _cloning_demos()
    over = {**CLONING, "demo_pretrain": 1000}
    lr = make_learner("sac", OBS, ACT, num_envs=1, seed=2, overrides=over)
    lr.set_demonstrations(demo_obs, demo_act, zeros, demo_obs, zeros, zeros)

    def gap() -> float:
        own = lr.act(demo_obs[:, 0], deterministic=True, episode_start=np.ones(50, bool))
        return float(np.abs(own - demo_act[:, 0]).max())

    before = gap()
    o = rng.uniform(-1, 1, (1, 3)).astype(np.float32)
    lr.observe(o, rng.uniform(-1, 1, (1, 2)), np.zeros(1), o, np.zeros(1), np.zeros(1))
    losses = lr.update()
    assert lr.n_pretrained == 1000 and lr.n_updates == 1
    assert gap() < 0.1 < 1.0 < before  # cloned, then one RL step
    assert losses["losses/demo_pretrain"] < 2e-3
    # a resumed learner does not clone again
    again = make_learner("sac", OBS, ACT, num_envs=1, seed=2, overrides=over)
    again.load_state_dict(lr.state_dict())
    again.buffer_load_state_dict(lr.buffer_state_dict())
    again.set_demonstrations(demo_obs, demo_act, zeros, demo_obs, zeros, zeros)
    again.clone_demonstrations = None  # would fail if called
    again.observe(o, rng.uniform(-1, 1, (1, 2)), np.zeros(1), o, np.zeros(1), np.zeros(1))
    again.update()
    assert again.n_pretrained == 1000 and again.n_updates == 2


def test_a_stop_during_the_cloning_is_honoured_and_the_cloning_goes_on_exactly() -> None:
    """Interrupted after 7 of 40 cloning steps, checkpointed and resumed, the learner ends with
    the parameters of one that cloned all 40 at once, then made its first update."""
    rng, demo_obs, demo_act, zeros = _cloning_demos()
    over = {**CLONING, "demo_pretrain": 40}
    o = rng.uniform(-1, 1, (1, 3)).astype(np.float32)
    a = rng.uniform(-1, 1, (1, 2))

    def learner():
        lr = make_learner("sac", OBS, ACT, num_envs=1, seed=2, overrides=over)
        lr.set_demonstrations(demo_obs, demo_act, zeros, demo_obs, zeros, zeros)
        return lr

    whole = learner()
    told: list[tuple[int, int]] = []
    whole.long_work_progress = lambda done, total: told.append((done, total))
    whole.observe(o, a, np.zeros(1), o, np.zeros(1), np.zeros(1))
    whole.update()
    assert told == [(k, 40) for k in range(1, 41)]  # each step told to the progress line
    stopped = learner()
    asked = []
    stopped.interrupt = lambda: len(asked) >= 7 or bool(asked.append(1))
    stopped.observe(o, a, np.zeros(1), o, np.zeros(1), np.zeros(1))
    assert stopped.update() == {}
    assert (stopped.n_pretrained, stopped.n_updates, stopped.pending_steps) == (7, 0, 1)
    resumed = learner()
    resumed.load_state_dict(stopped.state_dict())
    resumed.buffer_load_state_dict(stopped.buffer_state_dict())
    assert resumed.pretrain_opt is not None  # the cloning's Adam moments came with it
    assert resumed.update() != {}
    assert (resumed.n_pretrained, resumed.n_updates, resumed.pretrain_opt) == (40, 1, None)
    for name in ("actor", "critic"):
        ours, theirs = getattr(resumed, name).state_dict(), getattr(whole, name).state_dict()
        assert all(torch.equal(ours[k], theirs[k]) for k in theirs), name


def test_a_signal_during_the_cloning_stops_the_training_job_within_the_episode(tmp_path) -> None:
    """A stop set while the first update clones 5000 steps: the job stops after the episode under
    way, with the cloning's count in its checkpoint, not after the 5000 steps."""
    from multiswipt.orchestration.jobs import Job
    from multiswipt.orchestration.run.training import Trainer
    from multiswipt.orchestration.stop import StopFlag

    sc = _scenario(
        {"mode": "velocity", "snap": "terminal", "residual": "triage"},
        agent={
            "algorithm": "sac",
            "hyperparameters": {
                "demonstrations": "triage",
                "demo_episodes": 1,
                "demo_bc": 1.0,
                "demo_pretrain": 5000,
                "learning_starts": 10,
            },
        },
        train={"steps": 60, "checkpoint_interval": 30, "eval_interval": 0, "seed": 0},
    )
    job = Job("fleet", None, 0, ckpt_dir=str(tmp_path))
    stop = StopFlag()
    trainer = Trainer(sc, build_network(sc), job, stop=stop)
    learner = trainer.pm.learner_for(trainer.agents[0])
    cloned = learner.clone_demonstrations

    def clone_then_signal(until: int) -> bool:
        stop.signum = 15  # as SIGTERM's handler would, while the first update clones
        return cloned(until)

    learner.clone_demonstrations = clone_then_signal
    result = trainer.run()
    assert (result.status, result.episodes) == ("interrupted", 1)
    assert learner.n_pretrained == 0 < learner.pending_steps


def test_a_signal_during_the_demonstrations_play_stops_it_between_episodes(tmp_path) -> None:
    """The play asks its stop before every episode: set after the first, it raises as a signal
    in any other set-up does, and a training job with a stop already set plays none."""
    from multiswipt.orchestration.jobs import Job
    from multiswipt.orchestration.run.training import Trainer
    from multiswipt.orchestration.stop import StopFlag

    sc = _scenario({"mode": "velocity"}, agent={"algorithm": "sac"})
    env = FleetEnv(sc, network=build_network(sc))
    asked = []
    with pytest.raises(KeyboardInterrupt):
        play_demonstrations(env, "triage", 5, 0, stop=lambda: len(asked) > 0 or asked.append(1))
    assert len(asked) == 1  # asked before episode 1 (no), then before episode 2 (yes)
    sc = _scenario(
        {"mode": "velocity"},
        agent={"algorithm": "sac", "hyperparameters": {"demonstrations": "triage"}},
        train={"steps": 60, "seed": 0},
    )
    stop = StopFlag()
    stop.signum = 15
    trainer = Trainer(
        sc, build_network(sc), Job("fleet", None, 0, ckpt_dir=str(tmp_path)), stop=stop
    )
    with pytest.raises(KeyboardInterrupt):
        trainer.run()
    assert trainer.result.episodes == 0


def test_a_fleet_started_from_demonstrations_says_so_and_whether_it_clones_them() -> None:
    from multiswipt.orchestration.run.tables import rule_help

    base = {"observation": {"mode": "rich", "triage": True}}
    for hp, said in (
        ({}, "sees triage's target"),
        ({"demonstrations": "rollout"}, "sees triage's target, 20 rollout episodes in replay"),
        (
            {"demonstrations": "rollout", "demo_episodes": 40, "demo_bc": 10.0},
            "sees triage's target, 40 rollout episodes in replay, cloned",
        ),
        (
            {"demonstrations": "rollout", "demo_bc": 10.0, "demo_pretrain": 3000},
            "sees triage's target, 20 rollout episodes in replay, cloned (3000 steps first)",
        ),
    ):
        sc = scenario_from_dict({**base, "agent": {"hyperparameters": hp}})
        assert rule_help(sc) == said


def test_a_scales_warm_up_plays_no_demonstrations(monkeypatch):
    # the warm-up is start-up only: minutes of demonstrations' play and cloning are not start-up
    import multiswipt.orchestration.run.runner as runner
    from multiswipt.orchestration.experiments.scale import warm_up

    seen = []
    monkeypatch.setattr(runner, "start_run", lambda sc, *a, **k: seen.append(sc))
    hp = {"window": 1, "demonstrations": "rollout", "demo_episodes": 40, "demo_bc": 10.0}
    warm_up(_scenario({"mode": "velocity"}, agent={"algorithm": "sac", "hyperparameters": hp}))
    (sc,) = seen
    horizon = sc.physics.horizon_slots
    assert sc.agent.hyperparameters == {"window": 1, "learning_starts": horizon}
