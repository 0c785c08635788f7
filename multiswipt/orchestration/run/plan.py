"""A run's plan: what a scenario's ``agent`` and ``train`` sections resolve to, worked out once
before any folder is made or any network trained.

``plan_run`` makes the trips into ``agents`` a run needs (the learners' checked configs, a probe
build), then the budget and memory checks from those configs, so every bad setting fails in one
place with a one-line ``UserError``; the run, a seed batch, a scale point and a study cell then
execute the ``RunPlan``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from multiswipt.config import Scenario
from multiswipt.orchestration.errors import UserError
from multiswipt.orchestration.jobs import episodes_for
from multiswipt.orchestration.run.memory import check_memory
from multiswipt.orchestration.run.policies import learner_configs, make_policy_map


@dataclass(frozen=True)
class RunPlan:
    """A scenario with its learners resolved: ``learners`` holds each learner's checked config
    and ``num_envs`` (empty for a heuristic); ``memory`` the estimate in bytes per part, for
    ``copies`` runs of this size held at once (seeds trained together)."""

    scenario: Scenario
    learners: list[tuple[Any, int]] = field(default_factory=list)
    memory: dict[str, float] = field(default_factory=dict)
    copies: int = 1

    @property
    def streams(self) -> int:
        """UAVs feeding each learner: every UAV (shared) or one (independent)."""
        return self.learners[0][1] if self.learners else 0


def plan_run(scenario: Scenario, *, copies: int = 1) -> RunPlan:
    """Resolve and check ``scenario`` for training: TensorBoard when asked for, the learners'
    hyperparameters, the budget (a gradient step at all), the memory estimate, and one probe
    build of the learner so that what only construction finds fails before any work."""
    if scenario.train.tensorboard:
        try:
            import torch.utils.tensorboard  # noqa: F401
        except ImportError:
            raise UserError(
                "train.tensorboard: TensorBoard is not installed "
                "(pip install 'multiswipt[tensorboard]')"
            ) from None
    learners = learner_configs(scenario) if scenario.agent.learned else []
    if learners:
        check_budget(scenario, learners[0][0], learners[0][1])
    memory = check_memory(scenario, learners, copies=copies)
    if learners:
        from gymnasium import spaces

        cfg = learners[0][0]
        # a set encoder needs an observation of its globals and at least one item
        dim = cfg.set_prefix + cfg.set_features if getattr(cfg, "set_features", 0) else 2
        obs = spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)
        act = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        make_policy_map(scenario, ["uav_0"], obs, act, seed=0)
    return RunPlan(scenario, learners, memory, copies)


def check_budget(scenario: Scenario, cfg: Any, streams: int) -> None:
    """Refuse a training budget under which a learner (``cfg``, fed by ``streams`` UAVs) would
    take no gradient step.

    An off-policy learner starts after ``learning_starts`` transitions (all the UAVs it serves
    together); PPO after one rollout of ``n_steps`` steps per UAV. Budgets round up to whole
    episodes, as training does."""
    from agents import has_buffer

    horizon = scenario.physics.horizon_slots
    steps = episodes_for(scenario.train.steps, horizon) * horizon
    if not has_buffer(scenario.agent.algorithm):  # a rollout learner (PPO): one rollout first
        if steps < cfg.n_steps:
            raise UserError(
                f"train.steps: {steps} env steps per UAV fill no PPO rollout of "
                f"agent.hyperparameters.n_steps = {cfg.n_steps}, so no gradient step "
                f"would be taken; set train.steps to at least {cfg.n_steps} or lower "
                "n_steps"
            )
        return
    transitions = steps * streams
    if transitions < cfg.learning_starts:
        need = -(-cfg.learning_starts // streams)
        who = f"{streams} UAVs sharing one learner" if streams > 1 else "one UAV per learner"
        raise UserError(
            f"train.steps: {steps} env steps x {who} = {transitions} transitions, "
            f"below agent.hyperparameters.learning_starts = {cfg.learning_starts}, "
            f"so no gradient step would be taken; set train.steps to at least {need} "
            "or lower learning_starts"
        )
