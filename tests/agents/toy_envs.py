"""Tiny vectorised tasks for the agents tests (numpy only, seeded, copyable)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class Bandit:
    """One-step continuous bandit: obs ~ U[-1, 1]^2, reward = -(a - 0.6 obs_0)^2, then done."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, num_envs: int, seed: int = 0):
        self.n = num_envs
        self.rng = np.random.default_rng(seed)
        self.obs = self._draw()

    def _draw(self) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, (self.n, 2)).astype(np.float32)

    @staticmethod
    def target(obs: np.ndarray) -> np.ndarray:
        return 0.6 * obs[:, :1]

    def step(self, action):
        reward = -np.square(action - self.target(self.obs))[:, 0].astype(np.float32)
        obs, self.obs = self.obs, self._draw()
        done = np.ones(self.n, bool)
        return obs, reward, self.obs.copy(), done, np.zeros(self.n, bool)


class Chain:
    """Multi-step task with episodes of random length (2-6 steps, truncated): a point on a
    line is pushed by the action; reward = -|position|."""

    observation_space = gym.spaces.Box(-5.0, 5.0, (2,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, num_envs: int, seed: int = 0):
        self.n = num_envs
        self.rng = np.random.default_rng(seed)
        self.pos = self.rng.uniform(-2, 2, num_envs)
        self.t = np.zeros(num_envs)
        self.horizon = self.rng.integers(2, 7, num_envs)

    @property
    def obs(self) -> np.ndarray:
        return np.stack([self.pos, self.t / 6.0], axis=1).astype(np.float32)

    def step(self, action):
        obs = self.obs
        self.pos = np.clip(self.pos + 0.5 * np.asarray(action)[:, 0], -5, 5)
        self.t += 1
        reward = -np.abs(self.pos).astype(np.float32)
        next_obs = self.obs
        trunc = self.t >= self.horizon
        term = np.zeros(self.n, bool)
        for i in np.flatnonzero(trunc):
            self.pos[i] = self.rng.uniform(-2, 2)
            self.t[i] = 0
            self.horizon[i] = self.rng.integers(2, 7)
        return obs, reward, next_obs, term, trunc


def run(learner, env, steps: int) -> list[dict[str, float]]:
    """Act, step, observe, update for ``steps`` vectorised steps; the losses of every update."""
    losses = []
    for _ in range(steps):
        start = getattr(env, "t", np.ones(env.n)) == 0
        action = learner.act(env.obs, deterministic=False, episode_start=start)
        obs, reward, next_obs, term, trunc = env.step(action)
        learner.observe(obs, action, reward, next_obs, term, trunc)
        out = learner.update()
        if out:
            losses.append(out)
    return losses


class Cue:
    """Memory task: a cue of +1 or -1 is visible at the first step only; the episode's one reward
    comes at its last step, ``1 - |a - cue|``. Observation ``[cue or 0, step / length]``.

    Best return 1 (act the cue). A policy that sees only the current observation cannot know the
    cue at the last step: its best expected return is 0, whatever it does (chance)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, num_envs: int, seed: int = 0, length: int = 4):
        self.n = num_envs
        self.length = length
        self.rng = np.random.default_rng(seed)
        self.cue = self.rng.choice([-1.0, 1.0], num_envs)
        self.t = np.zeros(num_envs, int)

    @property
    def obs(self) -> np.ndarray:
        shown = np.where(self.t == 0, self.cue, 0.0)
        return np.stack([shown, self.t / self.length], axis=1).astype(np.float32)

    def step(self, action):
        obs = self.obs
        last = self.t == self.length - 1
        reward = np.where(last, 1.0 - np.abs(np.asarray(action)[:, 0] - self.cue), 0.0)
        self.t += 1
        next_obs = self.obs
        self.t[last] = 0
        self.cue[last] = self.rng.choice([-1.0, 1.0], int(last.sum()))
        return obs, reward.astype(np.float32), next_obs, last.copy(), np.zeros(self.n, bool)


def episode_return(learner, env, episodes: int = 1) -> float:
    """Mean return of deterministic episodes over every stream of ``env`` (from a fresh start)."""
    total = np.zeros(env.n)
    for _ in range(episodes):
        for k in range(env.length):
            action = learner.act(env.obs, deterministic=True, episode_start=np.full(env.n, k == 0))
            _, reward, _, _, _ = env.step(action)
            total += reward
    return float(total.mean() / episodes)
