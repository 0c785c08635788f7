"""Decision-time search over a learned pointer policy: the ``rollout`` planner's construction
with the learned policy in ``triage``'s place, so that no rule is inside it.

Each slot, each UAV tries every pointer choice it has (hover, or fly to one terminal of its
cluster), each followed by the learned policy itself to the end of the episode on ``samples``
futures that it draws (this slot's task flags are the world's, every later slot's arrivals
Bernoulli(p) draws, the same futures for every choice), and flies the choice of best mean gain
over the policy's own choice among those whose gain exceeds ``z`` standard errors; else the
policy's own choice. It is one step of policy iteration on the learned policy, estimated from
samples: it reads the model (the task probability) and the world's state, never the episode's
future. Labelled ``+ search (samples arrivals)`` wherever it is shown, beside the policy alone.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from multiswipt.heuristics import _Controller
from multiswipt.planner import clear_best

#: How a fleet that searches is labelled, after its own label.
SEARCH_LABEL = "+ search (samples arrivals)"
#: ``multiswipt evaluate --search SAMPLES``.
SEARCH_HELP = (
    "also fly the policy with decision-time search over SAMPLES sampled futures a choice (a "
    "rule-free pointer fleet; labelled + search (samples arrivals))"
)
#: Futures drawn per choice and UAV by default, and the gain's threshold in standard errors.
DEFAULT_SAMPLES, DEFAULT_Z = 16, 2.0

#: A policy's pointer scores ``(rows, 1 + width)`` for the rows of a core (or a planning view of
#: it, ``FleetCore.view``) from their observations.
Scores = Callable[[Any, np.ndarray], np.ndarray]


def check_searchable(core: Any) -> None:
    """The search's choices are the rule-free pointer's: a one-line error for another coding."""
    if not core.pointer:
        raise ValueError("search: needs the pointer coding (action.snap: slot)")
    if core.residual is not None:
        raise ValueError("search: its choices are the rule-free pointer's (action.residual: none)")


class PolicySearch(_Controller):
    """A learned pointer policy improved by one step of policy iteration over sampled futures.

    ``policy(core, obs)`` gives the policy's choice scores for any rows; it must be memoryless
    (window 1), since a simulated future has no history of its own. ``choices`` holds each
    UAV's last choice (0: hover, 1 + j: the terminal in observation slot j) and ``own`` the
    policy's, so a caller can count where the search departs from the policy.
    """

    name = "search"
    label = SEARCH_LABEL

    def __init__(
        self,
        core: Any,
        policy: Scores,
        samples: int = DEFAULT_SAMPLES,
        z: float = DEFAULT_Z,
        seed: int = 0,
    ) -> None:
        if samples < 1:
            raise ValueError(f"search: samples {samples} is below 1")
        check_searchable(core)
        self.policy, self.samples, self.z, self.seed = policy, int(samples), float(z), int(seed)
        super().__init__(core)

    def reset(self, rows: np.ndarray | None = None) -> None:
        super().reset(rows)
        self.rng = np.random.default_rng(self.seed)  # the same draws at every episode's start

    def act(
        self, obs: np.ndarray, deterministic: bool = True, episode_start: np.ndarray | None = None
    ) -> np.ndarray:
        self._begin(obs, episode_start)
        core, w, k = self.core, self.world, self.samples
        n, c, slot = self.n_uavs, 1 + w.width, int(w.slot)
        valid = core.choice_mask()
        self.own = core.pointer_choices(self.policy(core, np.asarray(obs, np.float32)))
        uav, choice = np.nonzero(valid)  # only the choices that name a goal: (UAV, choice) pairs
        rows = np.repeat(uav, k)  # (pair, sample)
        trial = w.take(rows)
        later = w.physics.horizon_slots - slot
        u = self.rng.random((later, n, k, w.width))  # one set of futures per UAV, every choice
        trial.redraw_arrivals(slot, u[:, uav].reshape(later, -1, w.width))
        view = core.view(trial, rows)
        total = self._slot(view, np.repeat(np.eye(c, dtype=np.float32)[choice], k, axis=0))
        while trial.slot < w.physics.horizon_slots:
            total = total + self._slot(view, self.policy(view, view.observations()))
        # each choice against the policy's own on the same futures: its mean gain and that gain's
        # standard error; a choice replaces the policy's only where its gain is clear of the noise
        returns = np.zeros((n, c, k))  # the choices that name no goal stay invalid
        returns[uav, choice] = total.reshape(-1, k)
        gain = returns - returns[np.arange(n), self.own][:, None]
        self.choices = clear_best(gain, valid, self.z, self.own)
        return core.coded_motion(np.eye(c, dtype=np.float32)[self.choices]).astype(np.float32)

    def _slot(self, view: Any, scores: np.ndarray) -> np.ndarray:
        """Step the planning copy on the rows' pointer scores; each row's reward."""
        trial = view.world
        motion = view.coded_motion(scores)
        return view.slot_reward(trial.step(*trial.action_to_motion(motion, view.action_mode)))


def learned_scores(pm: Any) -> Scores:
    """The pointer scores of a run's shared learned policy (its ``PolicyMap``; None where the
    fleet has several) for any rows: deterministic, memoryless. One-line errors for what the
    search cannot use."""
    if pm is None or len(pm.learners) != 1:
        raise ValueError("search: needs one shared policy (agent.sharing: shared)")
    if pm.id_in_obs:
        raise ValueError(
            "search: a policy that reads the agent id (agent.id_in_obs) is not searched"
        )
    learner = next(iter(pm.learners.values()))
    if getattr(learner.config, "window", 1) != 1:
        raise ValueError("search: needs a memoryless policy (agent.hyperparameters.window: 1)")

    def scores(core: Any, obs: np.ndarray) -> np.ndarray:
        return np.asarray(learner.act(obs, deterministic=True), dtype=np.float32)

    return scores


def search_factory(
    make: Callable[[Any], Any], samples: int = DEFAULT_SAMPLES, z: float = DEFAULT_Z
):
    """``core -> PolicySearch`` over the learned policy that ``make(core)`` builds."""

    def factory(core: Any) -> PolicySearch:
        check_searchable(core)
        return PolicySearch(core, learned_scores(getattr(make(core), "pm", None)), samples, z)

    return factory
