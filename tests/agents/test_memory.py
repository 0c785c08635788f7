"""SAC-SK's SRU sees the past: its recurrent weights learn, and it solves a task that needs memory.

The memory task (``toy_envs.Cue``): a cue is visible at the first step only and the last step's
reward is ``1 - |a - cue|``; best return 1, and 0 for any policy without memory (chance).
"""

import pytest
import torch
from toy_envs import Cue, episode_return, run

from agents import make_learner

pytestmark = pytest.mark.slow  # the memory task, trained

SMALL_SK = {
    "actor_sru_hidden": 16,
    "actor_kan": (16,),
    "critic_sru_hidden": 16,
    "critic_kan": (16,),
    "batch_size": 64,
    "learning_starts": 256,
    "actor_lr": 3e-3,
    "critic_lr": 3e-3,
    "alpha_lr": 3e-3,
    "policy_frequency": 1,
    "gamma": 0.9,
}


def _learner(seed: int, **overrides):
    return make_learner(
        "sac_sk",
        Cue.observation_space,
        Cue.action_space,
        num_envs=16,
        overrides={**SMALL_SK, **overrides},
        seed=seed,
        horizon=4,
    )


def recurrent_grad_norms(learner) -> dict[str, float]:
    """Norms of the gradients of every SRU layer's element-wise recurrent weights (v_f, v_r)
    left by the last update, for the actor and the critics."""
    out = {}
    for name, net in (("actor", learner.actor), ("critic", learner.critic)):
        grads = [layer.weight_c.grad for layer in net.torso.sru.layers]
        out[name] = float(torch.stack([g.norm() for g in grads]).norm())
    return out


@pytest.mark.parametrize("window,nonzero", [(None, True), (1, False)], ids=["default", "window-1"])
def test_recurrent_weights_get_gradients_only_with_memory(window, nonzero):
    torch.set_num_threads(1)
    learner = _learner(0, learning_starts=64, **({} if window is None else {"window": window}))
    run(learner, Cue(16, seed=0), 8)
    norms = recurrent_grad_norms(learner)
    if nonzero:
        assert learner.config.window == 5
        assert norms["actor"] > 1e-6 and norms["critic"] > 1e-6, norms
    else:
        assert norms == {"actor": 0.0, "critic": 0.0}


@pytest.mark.parametrize("seed", [0, 1])
def test_memory_task_needs_the_default_history(seed):
    torch.set_num_threads(1)
    results = {}
    for label, extra in (("default", {}), ("window 1", {"window": 1})):
        learner = _learner(seed, **extra)
        run(learner, Cue(16, seed=seed), 450)
        results[label] = episode_return(learner, Cue(256, seed=100))
    assert results["default"] >= 0.9, results  # at least 90 % of the best return (1)
    assert abs(results["window 1"]) < 0.15, results  # chance is 0


@pytest.mark.parametrize(
    "algo,freq", [("sac", 2), ("sac_sk", 2), ("sac", 3), ("td3", 2), ("td3", 3), ("ddpg", 1)]
)
def test_policy_updates_per_critic_update(algo, freq):
    """CleanRL's SAC schedule: ``policy_frequency`` policy steps every ``policy_frequency``
    critic steps (as many of each); TD3 keeps its single delayed step."""
    small = (
        {"actor_sru_hidden": 8, "actor_kan": (8,), "critic_sru_hidden": 8, "critic_kan": (8,)}
        if algo == "sac_sk"
        else {"actor_hidden": (8,), "critic_hidden": (8,)}
    )
    learner = make_learner(
        algo,
        Cue.observation_space,
        Cue.action_space,
        num_envs=4,
        horizon=4,
        overrides={**small, "batch_size": 16, "learning_starts": 16, "policy_frequency": freq},
    )
    run(learner, Cue(4, seed=0), 4 + 6 * freq)  # learning starts at the 4th step
    assert learner.n_updates == 6 * freq + 1  # critic steps 0 .. 6 freq
    rounds = 7  # critic steps 0, freq, ..., 6 freq
    expected = rounds * freq if algo.startswith("sac") else rounds
    assert learner.n_policy_updates == expected
