"""Multi-agent layer: a policy map from agent to learner, over the dict-of-agents arrays a
PettingZoo ``ParallelEnv`` produces.

* ``shared``: one learner for every agent, built with ``num_envs = len(agent_ids)``; observations
  are stacked in agent order for one batched forward pass, and every agent's transitions go into
  its one buffer (each agent is one stream, so windows never mix agents).
* ``independent``: one learner per agent, ``num_envs = 1`` each; with ``make_members`` (a
  factory of a batched learner, one member per agent) all of them in one learner, whose members
  are updated in one batched pass (``agents/off_policy.py``), keyed ``"independent"``. Either
  way each agent's policy, buffer and random streams are its own.

``id_in_obs`` appends a one-hot agent index to every observation; ``make`` must then build its
learners over ``with_agent_id(obs_space, len(agent_ids))`` (checked on the first call).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.base import CheckpointError, Learner

SHARED = "shared"
#: The name (learners key, checkpoint file) of the one batched learner of an independent map,
#: whose members are its agents' policies.
INDEPENDENT = "independent"


def with_agent_id(observation_space: gym.spaces.Box, n_agents: int) -> gym.spaces.Box:
    """``observation_space`` widened by a one-hot agent index of ``n_agents`` entries."""
    low = np.concatenate(
        [np.asarray(observation_space.low, np.float32).reshape(-1), np.zeros(n_agents, np.float32)]
    )
    high = np.concatenate(
        [np.asarray(observation_space.high, np.float32).reshape(-1), np.ones(n_agents, np.float32)]
    )
    return gym.spaces.Box(low, high, dtype=np.float32)


class PolicyMap:
    """Agents -> learners, ``shared`` or ``independent``."""

    def __init__(
        self,
        agent_ids: list[str],
        sharing: str,
        make: Callable[[int], Learner],
        id_in_obs: bool = False,
        make_members: Callable[[list[str]], Learner] | None = None,
    ):
        if sharing not in (SHARED, "independent"):
            raise ValueError(f"agent.sharing: expected 'shared' or 'independent', got {sharing!r}")
        self.agent_ids = list(agent_ids)
        self.sharing = sharing
        self.id_in_obs = id_in_obs
        n = len(self.agent_ids)
        self.batched = sharing != SHARED and make_members is not None
        if sharing == SHARED:
            self._learners = {SHARED: make(n)}
        elif self.batched:
            learner = make_members(self.agent_ids)
            if learner.members != n or learner.num_envs != 1:
                raise ValueError(
                    f"make_members: {learner.members} members of {learner.num_envs} "
                    f"streams for {n} agents (expected {n} of 1)"
                )
            self._learners = {INDEPENDENT: learner}
        else:
            self._learners = {a: make(1) for a in self.agent_ids}
        self._eye = np.eye(n, dtype=np.float32)
        self._index = {a: i for i, a in enumerate(self.agent_ids)}

    @property
    def learners(self) -> dict[str, Learner]:
        """``{"shared": learner}`` or ``{agent: learner}``."""
        return dict(self._learners)

    def learner_for(self, agent: str) -> Learner:
        """The learner acting for ``agent`` (a batched learner: the one holding its member)."""
        if self.sharing == SHARED:
            return self._learners[SHARED]
        return self._learners[INDEPENDENT] if self.batched else self._learners[agent]

    def set_learner(self, learner: Learner) -> None:
        """Replace the one learner of a shared or batched map (same shape of members)."""
        if not self.stacked:
            raise ValueError("set_learner: the map holds one learner per agent")
        key = SHARED if self.sharing == SHARED else INDEPENDENT
        old = self._learners[key]
        if (learner.members, learner.num_envs) != (old.members, old.num_envs):
            raise ValueError(
                f"set_learner: {learner.members} x {learner.num_envs} for "
                f"{old.members} x {old.num_envs}"
            )
        self._learners[key] = learner

    def stack_obs(self, obs: dict[str, Any]) -> np.ndarray:
        """The rows a shared or batched learner reads for ``obs`` (every agent, in order)."""
        return np.stack([self._obs(a, obs[a]) for a in self.agent_ids])

    def stack(self, d: dict[str, Any], what: str) -> np.ndarray:
        """``{agent: value}`` as rows in agent order (every agent needed)."""
        return self._stack(d, what)

    @property
    def stacked(self) -> bool:
        """Whether one learner takes every agent's rows in one call (shared or batched)."""
        return self.sharing == SHARED or self.batched

    # -- array plumbing ------------------------------------------------------------------
    def _obs(self, agent: str, obs: Any) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float32).reshape(-1)
        if self.id_in_obs:
            o = np.concatenate([o, self._eye[self._index[agent]]])
        learner = self.learner_for(agent)
        if o.shape[0] != learner.obs_dim:
            hint = " (build learners over with_agent_id(space, n))" if self.id_in_obs else ""
            raise ValueError(
                f"agent {agent}: observation of {o.shape[0]} values, learner expects "
                f"{learner.obs_dim}{hint}"
            )
        return o

    def _stack(self, d: dict[str, Any], what: str) -> np.ndarray:
        missing = [a for a in self.agent_ids if a not in d]
        if missing:
            raise KeyError(f"{what}: no entry for agents {missing} (shared needs every agent)")
        return np.stack([np.asarray(d[a]) for a in self.agent_ids])

    @staticmethod
    def _flag(flag: bool | dict[str, bool], agent: str) -> bool:
        return bool(flag.get(agent, False)) if isinstance(flag, dict) else bool(flag)

    # -- the interface -----------------------------------------------------------------
    def act(
        self,
        obs: dict[str, np.ndarray],
        deterministic: bool = False,
        episode_start: bool | dict[str, bool] = False,
    ) -> dict[str, np.ndarray]:
        """Actions ``{agent: (act_dim,)}`` for the agents in ``obs``; shared or batched: one call
        for every agent (a batched map acts for absent agents on zeros and drops their rows)."""
        if self.stacked:
            learner = self.learner_for(self.agent_ids[0])
            present = [a for a in self.agent_ids if a in obs]
            if self.sharing == SHARED or len(present) == len(self.agent_ids):
                batch = np.stack([self._obs(a, obs[a]) for a in self.agent_ids])
            else:
                batch = np.zeros((len(self.agent_ids), learner.obs_dim), np.float32)
                for a in present:
                    batch[self._index[a]] = self._obs(a, obs[a])
            starts = np.array(
                [self._flag(episode_start, a) or a not in obs for a in self.agent_ids]
            )
            actions = learner.act(batch, deterministic, starts)
            return {a: actions[self._index[a]] for a in present}
        out = {}
        for a in self.agent_ids:
            if a in obs:
                start = np.array([self._flag(episode_start, a)])
                out[a] = self._learners[a].act(self._obs(a, obs[a])[None], deterministic, start)[0]
        return out

    def observe(self, obs, actions, rewards, next_obs, terminations, truncations) -> None:
        """Transitions as dicts keyed by agent (PettingZoo parallel API)."""
        if self.stacked:
            self.learner_for(self.agent_ids[0]).observe(
                np.stack([self._obs(a, obs[a]) for a in self.agent_ids]),
                self._stack(actions, "actions"),
                self._stack(rewards, "rewards").astype(np.float32),
                np.stack([self._obs(a, next_obs[a]) for a in self.agent_ids]),
                self._stack(terminations, "terminations").astype(bool),
                self._stack(truncations, "truncations").astype(bool),
            )
            return
        for a in self.agent_ids:
            if a not in actions:
                continue
            self._learners[a].observe(
                self._obs(a, obs[a])[None],
                np.asarray(actions[a])[None],
                np.array([rewards[a]], np.float32),
                self._obs(a, next_obs[a])[None],
                np.array([terminations[a]], bool),
                np.array([truncations[a]], bool),
            )

    def transition_arrays(self, steps: list[tuple]) -> dict[str, tuple[np.ndarray, ...]]:
        """Steps ``(obs, actions, rewards, next_obs, terminations, truncations)`` (dicts keyed by
        agent, every agent in each) as each learner's ``(T, streams, ...)`` arrays, rows stacked
        as ``observe`` stacks them; keyed like ``learners``."""

        def rows(agents: list[str]) -> tuple[np.ndarray, ...]:
            return tuple(
                np.stack([np.stack([get(s, a) for a in agents]) for s in steps])
                for get in (
                    lambda s, a: self._obs(a, s[0][a]),
                    lambda s, a: np.asarray(s[1][a], np.float32),
                    lambda s, a: np.float32(s[2][a]),
                    lambda s, a: self._obs(a, s[3][a]),
                    lambda s, a: bool(s[4][a]),
                    lambda s, a: bool(s[5][a]),
                )
            )

        if self.stacked:
            return {next(iter(self._learners)): rows(self.agent_ids)}
        return {a: rows([a]) for a in self.agent_ids}

    def set_interrupt(
        self, interrupt: Callable[[], bool], progress: Callable[[int, int], None] | None = None
    ) -> None:
        """Every learner's ``interrupt`` (``Learner.interrupt``): a trainer's stop flag; and,
        with ``progress``, its ``long_work_progress``: the trainer's progress line."""
        for learner in self._learners.values():
            learner.interrupt = interrupt
            if progress is not None:
                learner.long_work_progress = progress

    def set_demonstrations(self, steps: list[tuple]) -> None:
        """Each learner's demonstrations (``OffPolicyLearner.set_demonstrations``) from steps of
        a rule's episodes, as ``transition_arrays`` stacks them."""
        for key, arrays in self.transition_arrays(steps).items():
            self._learners[key].set_demonstrations(*arrays)

    def update(self) -> dict[str, float]:
        """Shared: the learner's losses; independent: ``"<agent>/<key>"`` for each agent."""
        if self.sharing == SHARED:
            return self._learners[SHARED].update()
        if self.batched:
            learner = self._learners[INDEPENDENT]
            losses = learner.update()
            if learner.members == 1:
                return {f"{self.agent_ids[0]}/{k}": v for k, v in losses.items()}
            out = {}
            for key, value in losses.items():
                m, _, rest = key.partition("/")
                out[f"{self.agent_ids[int(m)]}/{rest}"] = value
            return out
        out: dict[str, float] = {}
        for a, learner in self._learners.items():
            out.update({f"{a}/{k}": v for k, v in learner.update().items()})
        return out

    @property
    def num_timesteps(self) -> int:
        return sum(lr.num_timesteps * lr.members for lr in self._learners.values())

    def state_dict(self) -> dict[str, Any]:
        return {
            "sharing": self.sharing,
            "agent_ids": self.agent_ids,
            "id_in_obs": self.id_in_obs,
            "learners": {k: lr.state_dict() for k, lr in self._learners.items()},
        }

    def load_state_dict(self, d: dict[str, Any]) -> None:
        if d["sharing"] != self.sharing or list(d["agent_ids"]) != self.agent_ids:
            raise ValueError("policy map checkpoint: sharing or agents differ from this map")
        for k, lr in self._learners.items():
            lr.load_state_dict(d["learners"][k])

    def save(self, directory: str | os.PathLike, include_buffer: bool = False) -> None:
        """One checkpoint file per learner (``<name>.pt``) and ``policy_map.json``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        for k, lr in self._learners.items():
            lr.save(directory / f"{k}.pt", include_buffer=include_buffer)
        meta = {"sharing": self.sharing, "agent_ids": self.agent_ids, "id_in_obs": self.id_in_obs}
        tmp = directory / "policy_map.json.tmp"
        tmp.write_text(json.dumps(meta, indent=2))
        os.replace(tmp, directory / "policy_map.json")

    def load(self, directory: str | os.PathLike) -> PolicyMap:
        """Restore every learner (and buffers saved beside them) from ``directory``."""
        directory = Path(directory)
        path = directory / "policy_map.json"
        try:
            meta = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError, RecursionError):
            raise CheckpointError(f"{path}: corrupt checkpoint (not valid JSON)") from None
        if not isinstance(meta, dict) or not {"sharing", "agent_ids"} <= set(meta):
            raise CheckpointError(f"{path}: corrupt checkpoint (no sharing and agent_ids)")
        if meta["sharing"] != self.sharing or meta["agent_ids"] != self.agent_ids:
            raise CheckpointError(f"{path}: sharing or agents differ from this run's policy map")
        for k, lr in self._learners.items():
            lr.load(directory / f"{k}.pt")
        return self
