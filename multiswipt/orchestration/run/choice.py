"""``eval.choice``: each cluster's controller chosen after training, on seeds apart from the
held-out ones, and the controller that flies the choice.

Every cluster is evaluated on the selection seeds under the learned policy and under the rule
(``triage``). A cluster flies the policy only where the policy's mean return there is above the
rule's; a tie goes to the rule. Clusters are independent (each has its own random streams), so
the fleet's figures in a cluster are those of the controller it flies. The choice is written to
``choice.json`` in the run folder, and every evaluation of the run (``multiswipt evaluate``,
``multiswipt.load``) flies it; ``rule_help`` labels the fleet with the clusters the rule flies.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from multiswipt.config import CHOICE_RULES, Scenario
from multiswipt.network import Network
from multiswipt.orchestration.run.evaluation import evaluate_controller, heuristic_factory

#: The file of a run folder that holds its choice.
CHOICE_FILE = "choice.json"


def make_choice(
    scenario: Scenario, network: Network, policy: Callable[[Any], Any]
) -> dict[str, Any]:
    """Evaluate ``policy`` (``core -> controller``) and the rule on the selection seeds, every
    cluster at once; each cluster's mean returns, the policy's margin and who flies it."""
    choice = scenario.eval.choice
    seeds = list(choice.seeds)
    ours = evaluate_controller(scenario, network, policy, seeds)["clusters"]
    rule = evaluate_controller(scenario, network, heuristic_factory(choice.rule, seeds[0]), seeds)
    clusters = []
    for mine, theirs in zip(ours, rule["clusters"], strict=True):
        margin = mine["return"] - theirs["return"]
        clusters.append(
            {
                "cluster": mine["cluster"],
                "n_terminals": mine["n_terminals"],
                "policy_return": mine["return"],
                "rule_return": theirs["return"],
                "margin": margin,
                "flies": "policy" if margin > 0 else choice.rule,
            }
        )
    return {"rule": choice.rule, "seeds": seeds, "clusters": clusters}


def rule_clusters(choice: dict[str, Any] | None) -> list[int] | None:
    """The clusters a choice gives the rule (None: no choice)."""
    if choice is None:
        return None
    return [c["cluster"] for c in choice["clusters"] if c["flies"] != "policy"]


def read_choice(run_dir: Path, n_clusters: int | None = None) -> dict[str, Any] | None:
    """A run's ``choice.json`` (checked: a rule, and one entry per cluster of the run's
    ``n_clusters`` saying who flies it), or None when it made none."""
    from multiswipt.orchestration.errors import UserError
    from multiswipt.orchestration.run.folder import read_json

    path = Path(run_dir) / CHOICE_FILE
    if not path.exists():
        return None
    found = read_json(path)
    try:
        rule, clusters = found["rule"], found["clusters"]
        ids = sorted(int(c["cluster"]) for c in clusters)
        whom = {c["flies"] for c in clusters}
    except (KeyError, TypeError, ValueError):
        raise UserError(f"{path}: corrupt (not a choice of controller per cluster)") from None
    if n_clusters is not None and ids != list(range(n_clusters)):
        raise UserError(f"{path}: names clusters {ids}, the run has 0..{n_clusters - 1}")
    if rule not in CHOICE_RULES or not whom <= {"policy", rule}:
        raise UserError(f"{path}: a cluster flies {sorted(whom)}: not the policy or {rule!r}")
    return found


def chosen_factory(
    policy: Callable[[Any], Any], choice: dict[str, Any] | None
) -> Callable[[Any], Any]:
    """``core -> controller`` that flies ``choice``: the policy's controller where the policy
    was chosen, the rule's elsewhere (``policy`` itself when no cluster flies the rule)."""
    ruled = rule_clusters(choice)
    if not ruled:
        return policy

    def make(core):
        rows = np.isin(core.cluster_ids, ruled)
        if not rows.any():
            return policy(core)
        return ChosenController(
            core, policy(core), heuristic_factory(choice["rule"], 0)(core), rows
        )

    return make


class ChosenController:
    """The learned policy's controller in some rows (UAVs) and a rule's in the others.

    Both act in every row (the policy keeps its recurrent state as if it flew alone); the
    policy's actions are coded into motions here, at the state they were chosen for, so the
    env steps motions (``codes_motion``) and a rule's row flies exactly the rule's move."""

    codes_motion = True

    def __init__(self, core, policy, rule, rule_rows: np.ndarray) -> None:
        self.core, self.policy, self.rule = core, policy, rule
        self.rule_rows = np.asarray(rule_rows, dtype=bool)

    def act(
        self, obs: np.ndarray, deterministic: bool = True, episode_start: np.ndarray | None = None
    ) -> np.ndarray:
        acts = self.policy.act(obs, deterministic, episode_start)
        motion = np.asarray(self.core.coded_motion(np.asarray(acts)))
        ruled = np.asarray(self.rule.act(obs, deterministic, episode_start))
        return np.where(self.rule_rows[:, None], ruled, motion).astype(motion.dtype, copy=False)

    def reset(self) -> None:
        for ctrl in (self.policy, self.rule):
            if hasattr(ctrl, "reset"):
                ctrl.reset()

    def reseed(self, seed: int) -> None:
        for ctrl in (self.policy, self.rule):
            if hasattr(ctrl, "reseed"):
                ctrl.reseed(seed)


def evaluate_fleet(
    scenario: Scenario,
    network: Network,
    policy: Callable[[Any], Any],
    seeds: list[int],
    choice: dict[str, Any] | None,
    keep_trails: bool = False,
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The fleet as it flies (``choice``'s controllers) on ``seeds``, and the learned policy in
    every cluster beside it when the choice gives the rule a cluster (else None)."""
    flown = evaluate_controller(
        scenario, network, chosen_factory(policy, choice), seeds, keep_trails=keep_trails
    )
    alone = evaluate_controller(scenario, network, policy, seeds) if rule_clusters(choice) else None
    return flown, alone
