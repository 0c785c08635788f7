"""``critic_gate``: acting deterministically, the policy's action only where the critics value
it above the zero action (the anchored rule's move) by more than the margin."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents import make_learner

OBS = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
# an asymmetric box: the env's zero action is not the learner's internal zero
ACT = gym.spaces.Box(np.array([-1.0, -2.0], np.float32), np.array([3.0, 2.0], np.float32))


def _learner(algo: str, gate: float | None):
    over = {"learning_starts": 0, "window": 1, "critic_gate": gate}
    if algo != "sac_sk":
        over.update(actor_hidden=(16,), critic_hidden=(16,))
    return make_learner(algo, OBS, ACT, num_envs=64, seed=3, overrides=over)


def _obs() -> np.ndarray:
    return np.random.default_rng(1).uniform(-1, 1, (64, 4)).astype(np.float32)


@pytest.mark.parametrize("algo", ["sac_sk", "sac", "td3"])
def test_the_gate_flies_the_policy_only_where_its_critics_value_it_above_the_rule(algo) -> None:
    start = np.ones(64, bool)
    free = _learner(algo, None).act(_obs(), deterministic=True, episode_start=start)
    shut = _learner(algo, 1e6).act(_obs(), deterministic=True, episode_start=start)
    np.testing.assert_array_equal(shut, np.zeros((64, 2), np.float32))  # the rule everywhere
    assert np.abs(free).min() > 0  # untrained, the policy's action is nowhere the rule's

    gated = _learner(algo, 0.0)
    # the critics' own judgement, recomputed: the minimum over the ensemble, row by row
    win = torch.from_numpy(_obs()).view(1, 64, 1, 4)
    mask = torch.ones(1, 64, 1, dtype=torch.bool)
    past = torch.zeros(1, 64, 0, 2)
    with torch.no_grad():
        pi = torch.from_numpy(gated.from_env_action(free)).view(1, 64, 2)
        rule = torch.from_numpy(gated.from_env_action(np.zeros((64, 2), np.float32)))
        q_pi = gated.critic(win, mask, pi, past).min(1).values[0]
        q_rule = gated.critic(win, mask, rule.view(1, 64, 2), past).min(1).values[0]
    gain = (q_pi - q_rule).numpy()
    # a margin at the median gain: both choices occur on this batch
    gated.config = dataclasses.replace(gated.config, critic_gate=float(np.median(gain)))
    got = gated.act(_obs(), deterministic=True, episode_start=start)
    leave = gain > np.median(gain)
    assert leave.sum() == 32
    np.testing.assert_allclose(got[leave], free[leave], atol=1e-6)
    np.testing.assert_array_equal(got[~leave], np.zeros((int((~leave).sum()), 2), np.float32))
    # exploring (training) is never gated
    explore = gated.act(_obs(), deterministic=False, episode_start=start)
    assert (np.abs(explore).min(axis=1) > 0).all()


def test_a_gate_needs_window_1() -> None:
    with pytest.raises(ValueError, match="agent.hyperparameters.critic_gate: needs window 1"):
        make_learner("sac_sk", OBS, ACT, overrides={"window": 3, "critic_gate": 0.0})
