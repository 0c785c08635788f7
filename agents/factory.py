"""Building a learner of any algorithm from its registry entry (no torch until one is built):
``make_learner`` and what an algorithm supports (``has_buffer``, ``supports_members``)."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

from agents.checks import checked, checked_horizon, checked_members
from agents.config import REGISTRY, STEPS_PER_SEQUENCE, preset

if TYPE_CHECKING:
    import gymnasium as gym

    from agents.base import Learner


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
    episode's last transition still starts at the episode's first observation, and replay then
    samples whole episodes (``sequences``, default ``batch_size / STEPS_PER_SEQUENCE``; a shorter
    window keeps the per-transition windows).

    ``members`` > 1 builds K learners of this algorithm and config updated in one batched pass
    (off-policy algorithms), member m seeded ``seeds[m]`` and equal to a lone learner with that
    seed; arrays then hold ``members * num_envs`` rows, member-major."""
    cfg = checked(preset(algo, profile, overrides))
    members, seeds = checked_members(members, seeds)
    spec = REGISTRY[algo]
    if spec.network is not None and cfg.network != spec.network:
        raise ValueError(
            f"agent.network: {algo} uses the {spec.network!r} network (use sac for an MLP)"
        )
    if getattr(cfg, "window", 1) is None:
        if horizon is None:
            raise ValueError(
                "agent.window: the whole-episode window needs the episode length "
                "(make_learner(..., horizon=T)) or an explicit window"
            )
        whole = {"window": checked_horizon(horizon) + 1}
        if getattr(cfg, "sequences", 0) is None:
            # exact for the whole-episode window
            whole["sequences"] = -(-cfg.batch_size // STEPS_PER_SEQUENCE)
        cfg = checked(dataclasses.replace(cfg, **whole))
    if getattr(cfg, "sequences", 0) is None:
        cfg = dataclasses.replace(cfg, sequences=0)  # a shorter window: per-transition windows
    learner = spec.learner_class(getattr(cfg, "policy_head", "gaussian"))(
        observation_space, action_space, num_envs, cfg, seed, device, profile, members, seeds
    )
    learner.algo = algo
    return learner


def supports_members(algo: str) -> bool:
    """Whether ``algo`` can hold several learners in one batched update (``members`` > 1)."""
    return REGISTRY[algo].learner_class().supports_members


def has_buffer(algo: str) -> bool:
    """Whether ``algo`` learns from a replay buffer (sized by ``buffer_size``, saved beside its
    checkpoint) rather than from rollouts."""
    return REGISTRY[algo].learner_class().has_buffer
