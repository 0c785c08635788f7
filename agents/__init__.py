"""Reinforcement-learning agents over plain arrays and gymnasium spaces (no multiswipt imports).

``make_learner(algo, observation_space, action_space, ...)`` builds SAC-SK, SAC, TD3, DDPG or
PPO behind one ``Learner`` interface; ``PolicyMap`` maps the agents of a PettingZoo parallel env
to learners (shared or independent). See docs/AGENTS.md.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym

from agents.base import CheckpointError, Learner
from agents.checks import checked, checked_horizon, checked_members
from agents.config import ALGORITHMS, PROFILES, preset
from agents.multi import PolicyMap, with_agent_id
from agents.ppo import PPO
from agents.sac import SAC
from agents.td3 import TD3

_CLASSES: dict[str, type[Learner]] = {"sac_sk": SAC, "sac": SAC, "td3": TD3, "ddpg": TD3, "ppo": PPO}


def make_learner(
    algo: str,
    observation_space: gym.spaces.Box,
    action_space: gym.spaces.Box,
    num_envs: int = 1,
    profile: str = "cpu",
    overrides: dict[str, Any] | None = None,
    seed: int = 0,
    device: str = "cpu",
    horizon: int | None = None,
    members: int = 1,
    seeds: list[int] | None = None,
) -> Learner:
    """A learner of ``algo`` (one of ``ALGORITHMS``) under ``profile`` ("cpu" or "paper").

    ``overrides`` sets any field of the algorithm's config dataclass; an unknown key raises
    ``ValueError("agent.<key>: unknown hyperparameter for <algo>")``, a value of the wrong type
    or out of bounds ``ValueError("agent.hyperparameters.<key>: ...")`` (``agents.checks``).
    ``horizon`` is the episode length: SAC-SK's default window (``window=None``, the whole
    episode so far) becomes ``horizon + 1`` observations, so that even the bootstrap window of an
    episode's last transition still starts at the episode's first observation.

    ``members`` > 1 builds K learners of this algorithm and config updated in one batched pass
    (off-policy algorithms), member m seeded ``seeds[m]`` and equal to a lone learner with that
    seed; arrays then hold ``members * num_envs`` rows, member-major."""
    cfg = checked(preset(algo, profile, overrides))
    members, seeds = checked_members(members, seeds)
    if algo == "sac_sk" and cfg.network != "sru_kan":
        raise ValueError("agent.network: sac_sk uses the 'sru_kan' network (use sac for an MLP)")
    if getattr(cfg, "window", 1) is None:
        if horizon is None:
            raise ValueError("agent.window: the whole-episode window needs the episode length "
                             "(make_learner(..., horizon=T)) or an explicit window")
        cfg = checked(dataclasses.replace(cfg, window=checked_horizon(horizon) + 1))
    learner = _CLASSES[algo](observation_space, action_space, num_envs, cfg, seed, device, profile,
                             members, seeds)
    learner.algo = algo
    return learner


def supports_members(algo: str) -> bool:
    """Whether ``algo`` can hold several learners in one batched update (``members`` > 1)."""
    return _CLASSES[algo].supports_members


__all__ = ["ALGORITHMS", "PROFILES", "CheckpointError", "Learner", "PolicyMap", "make_learner", "preset",
           "supports_members", "with_agent_id"]
