"""Environments: the single-UAV gymnasium env and the PettingZoo fleet env over one world."""

from __future__ import annotations

import gymnasium as gym

ENV_ID = "multiswipt/SwiptMec-v0"


def register_envs() -> None:
    """Register ``multiswipt/SwiptMec-v0`` with gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(
            id=ENV_ID, entry_point="multiswipt.envs.swipt_mec:SwiptMecEnv", max_episode_steps=None
        )


register_envs()
