"""Multi-agent layer: a policy map from agent to learner, over the dict-of-agents arrays a
PettingZoo ``ParallelEnv`` produces.

* ``shared``: one learner for every agent, built with ``num_envs = len(agent_ids)``; observations
  are stacked in agent order for one batched forward pass, and every agent's transitions go into
  its one buffer (each agent is one stream, so windows never mix agents).
* ``independent``: one learner per agent, ``num_envs = 1`` each.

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


def with_agent_id(observation_space: gym.spaces.Box, n_agents: int) -> gym.spaces.Box:
    """``observation_space`` widened by a one-hot agent index of ``n_agents`` entries."""
    low = np.concatenate([np.asarray(observation_space.low, np.float32).reshape(-1),
                          np.zeros(n_agents, np.float32)])
    high = np.concatenate([np.asarray(observation_space.high, np.float32).reshape(-1),
                           np.ones(n_agents, np.float32)])
    return gym.spaces.Box(low, high, dtype=np.float32)


class PolicyMap:
    """Agents -> learners, ``shared`` or ``independent``."""

    def __init__(
        self,
        agent_ids: list[str],
        sharing: str,
        make: Callable[[int], Learner],
        id_in_obs: bool = False,
    ):
        if sharing not in (SHARED, "independent"):
            raise ValueError(f"agent.sharing: expected 'shared' or 'independent', got {sharing!r}")
        self.agent_ids = list(agent_ids)
        self.sharing = sharing
        self.id_in_obs = id_in_obs
        n = len(self.agent_ids)
        if sharing == SHARED:
            self._learners = {SHARED: make(n)}
        else:
            self._learners = {a: make(1) for a in self.agent_ids}
        self._eye = np.eye(n, dtype=np.float32)
        self._index = {a: i for i, a in enumerate(self.agent_ids)}

    @property
    def learners(self) -> dict[str, Learner]:
        """``{"shared": learner}`` or ``{agent: learner}``."""
        return dict(self._learners)

    def learner_for(self, agent: str) -> Learner:
        return self._learners[SHARED if self.sharing == SHARED else agent]

    # -- array plumbing ------------------------------------------------------------------
    def _obs(self, agent: str, obs: Any) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float32).reshape(-1)
        if self.id_in_obs:
            o = np.concatenate([o, self._eye[self._index[agent]]])
        learner = self.learner_for(agent)
        if o.shape[0] != learner.obs_dim:
            hint = " (build learners over with_agent_id(space, n))" if self.id_in_obs else ""
            raise ValueError(f"agent {agent}: observation of {o.shape[0]} values, learner expects "
                             f"{learner.obs_dim}{hint}")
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
        """Actions ``{agent: (act_dim,)}``; shared: one batched call for every agent."""
        if self.sharing == SHARED:
            batch = np.stack([self._obs(a, obs[a]) for a in self.agent_ids])
            starts = np.array([self._flag(episode_start, a) for a in self.agent_ids])
            actions = self._learners[SHARED].act(batch, deterministic, starts)
            return {a: actions[i] for i, a in enumerate(self.agent_ids)}
        out = {}
        for a in self.agent_ids:
            if a in obs:
                start = np.array([self._flag(episode_start, a)])
                out[a] = self._learners[a].act(self._obs(a, obs[a])[None], deterministic, start)[0]
        return out

    def observe(self, obs, actions, rewards, next_obs, terminations, truncations) -> None:
        """Transitions as dicts keyed by agent (PettingZoo parallel API)."""
        if self.sharing == SHARED:
            self._learners[SHARED].observe(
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
                self._obs(a, obs[a])[None], np.asarray(actions[a])[None],
                np.array([rewards[a]], np.float32), self._obs(a, next_obs[a])[None],
                np.array([terminations[a]], bool), np.array([truncations[a]], bool),
            )

    def update(self) -> dict[str, float]:
        """Shared: the learner's losses; independent: ``"<agent>/<key>"`` for each agent."""
        if self.sharing == SHARED:
            return self._learners[SHARED].update()
        out: dict[str, float] = {}
        for a, learner in self._learners.items():
            out.update({f"{a}/{k}": v for k, v in learner.update().items()})
        return out

    @property
    def num_timesteps(self) -> int:
        return sum(lr.num_timesteps for lr in self._learners.values())

    def state_dict(self) -> dict[str, Any]:
        return {
            "sharing": self.sharing, "agent_ids": self.agent_ids, "id_in_obs": self.id_in_obs,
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
