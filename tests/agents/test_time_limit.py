"""``time_limit``: the env's time limit (every agent truncated after T slots) is bootstrapped
through by default (gymnasium's truncation) and ends the task with ``time_limit: termination``,
in the learner's own replay and in its demonstrations alike."""

import numpy as np
import pytest
import torch
from gymnasium import spaces

from agents import make_learner

OBS, ACT = spaces.Box(-1, 1, (3,), np.float32), spaces.Box(-1, 1, (2,), np.float32)
SMALL = {"actor_hidden": (8,), "critic_hidden": (8,), "batch_size": 4, "learning_starts": 100}


def _learner(**extra):
    return make_learner("sac", OBS, ACT, num_envs=2, seed=0, overrides={**SMALL, **extra})


def _episode(learner, steps: int = 3) -> None:
    """Two streams, ``steps`` steps; the last one truncated by the time limit in both."""
    for t in range(steps):
        obs = np.full((2, 3), t / 10, np.float32)
        last = np.full(2, t == steps - 1)
        learner.observe(
            obs, np.zeros((2, 2), np.float32), np.ones(2), obs + 0.05, ~last & False, last
        )


@pytest.mark.parametrize("limit, ends", [("truncation", 0.0), ("termination", 1.0)])
def test_the_time_limit_ends_the_task_only_where_asked(limit, ends):
    learner = _learner(time_limit=limit)
    _episode(learner)
    b = learner.buffer._gather(np.array([0, 1, 2]), np.zeros(3, int))
    # the first two steps bootstrap in both; the last, cut by the limit, only under truncation
    assert b["terminated"].tolist() == [0.0, 0.0, ends]
    batch = {"terminated": torch.tensor([[0.0, 0.0, ends]])}
    gamma = learner.config.gamma
    expected = [gamma, gamma, (1 - ends) * gamma]
    assert learner._discount(batch)[0].tolist() == pytest.approx(expected)


def test_demonstrations_end_at_the_time_limit_as_the_replay_does():
    learner = _learner(time_limit="termination", demo_fraction=0.5)
    obs = np.zeros((3, 2, 3), np.float32)
    last = np.zeros((3, 2), bool)
    last[-1] = True
    acts, rewards = np.zeros((3, 2, 2), np.float32), np.ones((3, 2))
    learner.set_demonstrations(obs, acts, rewards, obs, np.zeros((3, 2), bool), last)
    b = learner.demos._gather(np.array([0, 1, 2]), np.zeros(3, int))
    assert b["terminated"].tolist() == [0.0, 0.0, 1.0]


def test_an_unknown_time_limit_is_a_one_line_error():
    with pytest.raises(ValueError, match=r"^agent\.hyperparameters\.time_limit: expected one of"):
        _learner(time_limit="cut")
