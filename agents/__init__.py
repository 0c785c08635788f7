"""Reinforcement-learning agents over plain arrays and gymnasium spaces (no multiswipt imports).

``make_learner(algo, observation_space, action_space, ...)`` builds SAC-SK, SAC, TD3, DDPG or
PPO behind one ``Learner`` interface; ``PolicyMap`` maps the agents of a PettingZoo parallel env
to learners (shared or independent). The algorithms are ``agents.config.REGISTRY``. See
docs/AGENTS.md.

``import agents`` (and so reading the registry) imports no torch: the names that need it
(``Learner``, ``CheckpointError``, ``PolicyMap``, ``with_agent_id``) load on first use.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from agents.config import ALGORITHMS, PROFILES, REGISTRY, preset
from agents.factory import has_buffer, make_learner, supports_members

if TYPE_CHECKING:
    from agents.base import CheckpointError, Learner
    from agents.multi import PolicyMap, with_agent_id

#: Names re-exported from the modules that import torch, loaded when first asked for.
_LAZY = {
    "CheckpointError": "agents.base",
    "Learner": "agents.base",
    "PolicyMap": "agents.multi",
    "with_agent_id": "agents.multi",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'agents' has no attribute {name!r}")


__all__ = [
    "ALGORITHMS",
    "PROFILES",
    "REGISTRY",
    "CheckpointError",
    "Learner",
    "PolicyMap",
    "has_buffer",
    "make_learner",
    "preset",
    "supports_members",
    "with_agent_id",
]
