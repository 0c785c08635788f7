"""Reinforcement-learning agents over plain arrays and gymnasium spaces (no multiswipt imports).

``make_learner(algo, observation_space, action_space, ...)`` builds SAC-SK, SAC, TD3, DDPG or
PPO behind one ``Learner`` interface; ``PolicyMap`` maps the agents of a PettingZoo parallel env
to learners (shared or independent). See docs/AGENTS.md.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from agents.base import CheckpointError, Learner
from agents.checks import checked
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
) -> Learner:
    """A learner of ``algo`` (one of ``ALGORITHMS``) under ``profile`` ("cpu" or "paper").

    ``overrides`` sets any field of the algorithm's config dataclass; an unknown key raises
    ``ValueError("agent.<key>: unknown hyperparameter for <algo>")``, a value of the wrong type
    or out of bounds ``ValueError("agent.hyperparameters.<key>: ...")`` (``agents.checks``)."""
    cfg = checked(preset(algo, profile, overrides))
    if algo == "sac_sk" and cfg.network != "sru_kan":
        raise ValueError("agent.network: sac_sk uses the 'sru_kan' network (use sac for an MLP)")
    learner = _CLASSES[algo](observation_space, action_space, num_envs, cfg, seed, device, profile)
    learner.algo = algo
    return learner


__all__ = ["ALGORITHMS", "PROFILES", "CheckpointError", "Learner", "PolicyMap", "make_learner", "preset",
           "with_agent_id"]
