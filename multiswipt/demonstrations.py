"""A rule's episodes as labelled demonstrations in a replay learner's minibatches (RLPD-style).

``agent.hyperparameters.demonstrations`` names a rule, ``demo_episodes`` a number of episodes.
Before training, the trainer plays those episodes on its own env, each slot flying the rule's
move coded as the agent action that flies it (``FleetCore.action_for_goal``; a move the action
space cannot fly, such as a terminal out of the anchored snap's reach, becomes the anchor rule's
move), and hands the transitions to its replay learner, which draws ``demo_fraction`` of every
minibatch from them and the rest from its own replay (Ball et al., "Efficient Online RL with
Offline Data", 2023: symmetric sampling at 0.5). The transitions are the env's own for the
actions stored, so the critics learn the rule's moves as any other data; nothing else of
training changes.

The rules: ``rollout`` (one step of policy iteration on ``triage``: it samples arrivals, never
reads the episode's future; ``multiswipt.heuristics.RolloutController``) and ``triage``. A fleet
trained so started from a rule's episodes, and every summary of it says so
(``orchestration.run.tables.rule_help``).

The episodes are seeded by ``demonstration_seed(train.seed, i)``: a stream of their own, apart
from the training episodes (``episode_seed``) and the evaluation seeds, so the same scenario
plays the same demonstrations again on a resume.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from multiswipt.envs.core import HOVER, RULE_MOVE

#: What can demonstrate (``agent.hyperparameters.demonstrations``): two rules, and ``search``,
#: decision-time search over a trained rule-free pointer fleet (``demo_policy``), whose
#: episodes distil the search back into a policy (expert iteration), with no rule inside.
DEMONSTRATORS: tuple[str, ...] = ("rollout", "triage", "search")
#: Episodes played unless ``agent.hyperparameters.demo_episodes`` says otherwise.
DEFAULT_DEMO_EPISODES = 20


def demonstration_seed(train_seed: int, episode: int) -> int:
    """The reset seed of demonstration episode ``episode`` (a stream apart from training's)."""
    return int(np.random.SeedSequence([train_seed, 2, episode]).generate_state(1)[0])


def _goals(rule: str, controller: Any, core: Any) -> np.ndarray:
    """(N,) the goal of each UAV's move this slot (``FleetCore.action_for_goal``'s coding)."""
    from multiswipt.heuristics import triage_targets

    controller.act(core.observations())
    if rule == "search":  # choice 0 hovers, 1 + j flies to the terminal in observation slot j
        terminal = core.chosen_terminals(controller.choices)
        return np.where(terminal >= 0, terminal, HOVER)
    if rule == "triage":
        return np.full(core.n_uavs, RULE_MOVE)
    target = triage_targets(core.world)  # acting leaves the world as it is
    moves, m = controller.moves, core.world.width
    named = int(moves.rule) + int(moves.hover)
    choice = np.asarray(controller.choices, dtype=np.int64)
    goal = np.where(choice >= named, (choice - named) % m, RULE_MOVE)
    if moves.hover:
        goal = np.where(choice == int(moves.rule), HOVER, goal)
    # "fly to triage's own target" is the rule's move (whatever its speed): the zero action
    return np.where(goal == target, RULE_MOVE, goal)


def _never() -> bool:
    return False


def play_demonstrations(
    env: Any,
    rule: str,
    episodes: int,
    train_seed: int,
    stop: Callable[[], bool] = _never,
    teacher: Callable[[Any], Any] | None = None,
) -> list[tuple]:
    """``episodes`` episodes of ``rule`` on the fleet env ``env`` (``FleetEnv``): each step's
    ``(obs, actions, rewards, next_obs, terminations, truncations)`` dicts, as training observes
    them. ``stop`` is asked before every episode: True raises ``KeyboardInterrupt``, as a signal
    during any other set-up does (the play is minutes long, and nothing of it is kept: a resume
    plays the same episodes again). ``teacher``: ``core -> controller`` of ``search``, the
    search over ``demo_policy`` that ``orchestration.run.policies.search_teacher`` makes."""
    from multiswipt.heuristics import make_heuristic

    if rule not in DEMONSTRATORS:
        raise ValueError(
            f"agent.hyperparameters.demonstrations: unknown rule {rule!r} "
            f"(expected one of {DEMONSTRATORS})"
        )
    core = env.core
    if rule == "search":
        if teacher is None:
            raise ValueError("demonstrations: search needs its teacher (demo_policy)")
        controller = teacher(core)
    else:
        controller = make_heuristic(rule, core)
    steps = []
    for i in range(episodes):
        if stop():
            raise KeyboardInterrupt
        obs, _ = env.reset(seed=demonstration_seed(train_seed, i))
        controller.reset()
        while env.agents:
            actions, exact = core.action_for_goal(_goals(rule, controller, core))
            # a move the action space cannot fly is demonstrated as the rule's (anchor's) move
            if not exact.all():
                actions[~exact] = core.action_for_goal(np.full(core.n_uavs, RULE_MOVE))[0][~exact]
            act = dict(zip(env.agents, actions, strict=True))
            nxt, rewards, terms, truncs, _ = env.step(act)
            steps.append((obs, act, rewards, nxt, terms, truncs))
            obs = nxt
    return steps


def scenario_demonstrations(
    scenario: Any,
    env: Any,
    stop: Callable[[], bool] = _never,
    teacher: Callable[[Any], Any] | None = None,
) -> list[tuple] | None:
    """The steps of ``scenario``'s demonstrations (``agent.hyperparameters.demonstrations`` and
    ``demo_episodes``, checked by the run's plan) played on ``env`` (``stop``: as in
    ``play_demonstrations``); None when it has none."""
    hp = scenario.agent.hyperparameters
    if hp.get("demonstrations") is None:
        return None
    episodes = int(hp.get("demo_episodes", DEFAULT_DEMO_EPISODES))
    rule = str(hp["demonstrations"])
    return play_demonstrations(env, rule, episodes, scenario.train.seed, stop, teacher)
