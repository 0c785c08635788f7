"""K learners in one batched update equal K lone learners from the same seeds."""

import copy

import numpy as np
import pytest
import torch
from toy_envs import Chain

from agents import Learner, make_learner

pytestmark = pytest.mark.slow  # batched learners trained against lone ones

SMALL = {
    "sac_sk": {
        "actor_sru_hidden": 8,
        "actor_kan": (8,),
        "critic_sru_hidden": 8,
        "critic_kan": (8,),
        "window": 4,
    },
    "sac_sk:sequences": {
        "actor_sru_hidden": 8,
        "actor_kan": (8,),
        "critic_sru_hidden": 8,
        "critic_kan": (8,),
        "sequences": 4,
    },  # whole-episode window
    "sac": {"actor_hidden": (16, 16), "critic_hidden": (16, 16)},
    "td3": {"actor_hidden": (16, 16), "critic_hidden": (16, 16)},
    "ddpg": {"actor_hidden": (16, 16), "critic_hidden": (16, 16)},
}
COMMON = {"batch_size": 32, "learning_starts": 64, "buffer_size": 4096, "max_grad_norm": 1.0}
SEEDS = [11, 5, 42]
K, STREAMS = 3, 2


def _make(algo, members=1, seeds=None, seed=0):
    return make_learner(
        algo.split(":")[0],
        Chain.observation_space,
        Chain.action_space,
        num_envs=STREAMS,
        overrides={**SMALL[algo], **COMMON},
        seed=seed,
        members=members,
        seeds=seeds,
        horizon=6,
    )


def _drive(act_observe_update, envs, steps):
    """Step each member's env with that member's actions; the losses of every update."""
    log = []
    for _ in range(steps):
        obs = np.concatenate([e.obs for e in envs])
        start = np.concatenate([e.t == 0 for e in envs])
        log.append(act_observe_update(obs, start, envs))
    return log


def _batched_step(learner):
    def step(obs, start, envs):
        action = learner.act(obs, episode_start=start)
        parts = [e.step(a) for e, a in zip(envs, np.split(action, K), strict=True)]
        o, r, nxt, term, trunc = (np.concatenate([p[i] for p in parts]) for i in range(5))
        learner.observe(o, action, r, nxt, term, trunc)
        return learner.update()

    return step


def _flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


@pytest.mark.parametrize("algo", list(SMALL))
def test_batched_members_equal_lone_learners(algo):
    torch.set_num_threads(1)
    steps = 64 // STREAMS + 200 - 1  # 200 updates after learning starts
    batched = _make(algo, members=K, seeds=SEEDS)
    b_log = _drive(_batched_step(batched), [Chain(STREAMS, seed=s) for s in SEEDS], steps)
    assert batched.n_updates == 200
    for m, s in enumerate(SEEDS):
        lone = _make(algo, seed=s)
        env = Chain(STREAMS, seed=s)
        log = []
        for _ in range(steps):
            action = lone.act(env.obs, episode_start=env.t == 0)
            o, r, nxt, term, trunc = env.step(action)
            lone.observe(o, action, r, nxt, term, trunc)
            log.append(lone.update())
        assert lone.n_updates == 200
        # losses of every update, and every parameter, optimizer moment and temperature at the end
        for got, want in zip(b_log, log, strict=True):
            assert {k: got[f"{m}/{k}"] for k in want} == pytest.approx(want, rel=1e-5, abs=1e-6)
        bs, ls = _flat(batched.state_dict()["nets"]), _flat(lone.state_dict()["nets"])
        for key, value in ls.items():
            if not isinstance(value, torch.Tensor) or value.dim() == 0:
                continue
            got = bs[key].reshape(K, -1)[m] if value.numel() * K == bs[key].numel() else None
            assert got is not None, key
            torch.testing.assert_close(got, value.reshape(-1), rtol=1e-5, atol=1e-6, msg=key)


def test_batched_checkpoint_resumes_exactly(tmp_path):
    torch.set_num_threads(1)
    ref = _make("sac_sk", members=K, seeds=SEEDS)
    envs = [Chain(STREAMS, seed=s) for s in SEEDS]
    _drive(_batched_step(ref), envs, 50)
    tail_ref = _drive(_batched_step(ref), envs, 30)
    first = _make("sac_sk", members=K, seeds=SEEDS)
    envs = [Chain(STREAMS, seed=s) for s in SEEDS]
    _drive(_batched_step(first), envs, 50)
    first.save(tmp_path / "k.pt", include_buffer=True)
    resumed = Learner.load(tmp_path / "k.pt")
    assert resumed.members == K and resumed.seeds == SEEDS
    assert _drive(_batched_step(resumed), envs, 30) == tail_ref
    for key, value in _flat(ref.state_dict()).items():
        if isinstance(value, torch.Tensor):
            assert torch.equal(value, _flat(resumed.state_dict())[key]), key


def test_members_need_one_seed_each_and_ppo_stays_lone():
    with pytest.raises(ValueError, match="3 members need 3 seeds"):
        _make("sac", members=3, seeds=[1, 2])
    with pytest.raises(ValueError, match="no batched members"):
        make_learner("ppo", Chain.observation_space, Chain.action_space, members=2, seeds=[0, 1])


def test_selected_members_continue_as_they_would_in_the_batch():
    torch.set_num_threads(1)
    batched = _make("sac_sk", members=K, seeds=SEEDS)
    envs = [Chain(STREAMS, seed=s) for s in SEEDS]
    _drive(_batched_step(batched), envs, 60)
    part = batched.select([2, 0])
    assert part.members == 2 and part.seeds == [SEEDS[2], SEEDS[0]]
    obs = np.concatenate([Chain(STREAMS, seed=9).obs for _ in range(K)])
    full = batched.act(obs, deterministic=True)
    got = part.act(obs[part.member_streams([0, 1])], deterministic=True)
    np.testing.assert_allclose(got, full[batched.member_streams([2, 0])], rtol=1e-5, atol=1e-6)
    assert len(part.buffer) == len(batched.buffer) * 2 // K
    # one more update each: the selected members' losses are those of their batch slices
    batched.pending_steps = part.pending_steps = 1
    b, p = batched.update(), part.update()
    for key in ("losses/qf1_loss", "losses/actor_loss"):
        assert p[f"0/{key}"] == pytest.approx(b[f"2/{key}"], rel=1e-4)
        assert p[f"1/{key}"] == pytest.approx(b[f"0/{key}"], rel=1e-4)


@pytest.mark.parametrize("algo", ["sac_sk", "td3"])
def test_joined_parts_continue_as_the_batch_they_came_from(algo):
    # a stopped seed batch saves each seed apart; joined again, the seeds train on as the batch
    torch.set_num_threads(1)
    batched = _make(algo, members=K, seeds=SEEDS)
    envs = [Chain(STREAMS, seed=s) for s in SEEDS]
    _drive(_batched_step(batched), envs, 60)
    joined = type(batched).join([batched.select([0]), batched.select([1, 2])])
    assert joined.members == K and joined.seeds == SEEDS
    assert len(joined.buffer) == len(batched.buffer)
    copies = copy.deepcopy(envs)
    want = _drive(_batched_step(batched), envs, 20)
    got = _drive(_batched_step(joined), copies, 20)
    assert got == want
    with pytest.raises(ValueError, match="different steps"):
        type(batched).join([batched.select([0]), _make(algo, seed=SEEDS[1])])
