"""Each algorithm must solve a one-step continuous bandit in seconds (fails if learning breaks).

Task: obs ~ U[-1, 1]^2, reward = -(a - 0.6 obs_0)^2. A policy that ignores the observation
scores mean |a - target| of about 0.3; the bound below needs a learned, state-dependent policy.
"""

import numpy as np
import pytest
import torch
from toy_envs import Bandit, run

from agents import make_learner

pytestmark = pytest.mark.slow  # short learning runs of every algorithm

SMALL_MLP = {"actor_hidden": (32, 32), "critic_hidden": (32, 32)}
SMALL_SK = {
    "actor_sru_hidden": 16,
    "actor_kan": (16,),
    "critic_sru_hidden": 16,
    "critic_kan": (16,),
}
OFF_POLICY = {
    "batch_size": 64,
    "learning_starts": 256,
    "actor_lr": 3e-3,
    "critic_lr": 3e-3,
    "policy_frequency": 1,
    "gamma": 0.9,
}
CASES = {
    "sac": ({**OFF_POLICY, **SMALL_MLP, "alpha_lr": 3e-3}, 400),
    "sac_sk": ({**OFF_POLICY, **SMALL_SK, "alpha_lr": 3e-3}, 400),
    "td3": ({**OFF_POLICY, **SMALL_MLP, "policy_frequency": 2}, 400),
    "ddpg": ({**OFF_POLICY, **SMALL_MLP}, 400),
    "ppo": (
        {
            "hidden": (32, 32),
            "n_steps": 32,
            "batch_size": 64,
            "n_epochs": 10,
            "learning_rate": 3e-3,
            "log_std_init": -0.5,
        },
        1600,
    ),
}


def mean_error(learner, seed: int = 123) -> float:
    obs = np.random.default_rng(seed).uniform(-1, 1, (256, 2)).astype(np.float32)
    action = learner.act(obs, deterministic=True)
    return float(np.abs(action - Bandit.target(obs)).mean())


@pytest.mark.parametrize("algo", list(CASES))
def test_solves_the_bandit(algo):
    torch.set_num_threads(1)
    overrides, steps = CASES[algo]
    learner = make_learner(
        algo,
        Bandit.observation_space,
        Bandit.action_space,
        num_envs=8,
        overrides=overrides,
        seed=0,
        horizon=1,
    )
    before = mean_error(learner)
    losses = run(learner, Bandit(8, seed=0), steps)
    assert losses, "update() never did any work"
    after = mean_error(learner)
    assert after < 0.08, (algo, before, after)
    assert learner.num_timesteps == 8 * steps
