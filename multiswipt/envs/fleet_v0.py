"""The fleet env: one UAV agent per cluster, all stepped together (PettingZoo ``ParallelEnv``).

| Agents      | ``uav_0 .. uav_{N-1}``, one per cluster (fixed at construction)              |
| Action      | Box([-1, 1]^2, float32) per agent: speed and heading                         |
| Observation | per agent, ``paper`` (own position) or ``rich`` (own cluster, padded)        |
| State       | every agent's observation, concatenated                                      |
| Horizon     | T slots, then every agent is truncated                                       |
| Reward      | each agent's own reward over its own cluster                                 |

``parallel_env()`` with no arguments builds a small default fleet of four UAVs over 24 terminals
that needs no file; ``parallel_env(scenario=PATH_OR_OBJECT)`` builds any other.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from multiswipt.config import Scenario, scenario_from_dict
from multiswipt.envs.core import FleetCore
from multiswipt.envs.render import top_view_rgb
from multiswipt.envs.swipt_mec import resolve_scenario
from multiswipt.network import Network

#: The default fleet of ``parallel_env()``: four clusters of uneven size over 120 m x 120 m.
DEFAULT_FLEET: dict[str, Any] = {
    "name": "default_fleet",
    "layout": {"kind": "blobs", "area_m": [-60, -60, 60, 60], "blob_counts": [8, 6, 5, 3],
               "blob_std_m": 5.0, "n_background": 2, "min_spacing_m": 2.0, "seed": 3},
    "fleet": {"n_uavs": 4, "clustering": "kmeans"},
    "observation": {"mode": "rich"},
}


_HOVER = np.array([-1.0, -1.0])


class FleetEnv(ParallelEnv):
    """N UAVs over their clusters; see the module docstring."""

    metadata = {"name": "multiswipt_fleet_v0", "render_modes": ["rgb_array"], "render_fps": 4,
                "is_parallelizable": True}

    def __init__(self, scenario: Scenario | dict | str | None = None, render_mode: str | None = None,
                 network: Network | None = None, clusters: np.ndarray | None = None) -> None:
        sc = scenario_from_dict(DEFAULT_FLEET) if scenario is None else resolve_scenario(scenario)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.scenario = sc
        self.core = FleetCore(sc, network=network, clusters=clusters)
        self.possible_agents = [f"uav_{int(c)}" for c in self.core.cluster_ids]
        self.agents: list[str] = []
        self.render_mode = render_mode
        self._observation_spaces = {a: self.core.observation_space for a in self.possible_agents}
        self._action_spaces = {a: spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
                               for a in self.possible_agents}
        n = len(self.possible_agents)
        obs_space = self.core.observation_space
        self.state_space = spaces.Box(np.tile(obs_space.low, n), np.tile(obs_space.high, n),
                                      dtype=np.float32)
        self._obs = np.zeros((n,) + obs_space.shape, dtype=np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        self._obs = self.core.reset_seeded(seed)
        self.agents = list(self.possible_agents)
        infos = self.core.infos(None)
        return dict(zip(self.agents, self._obs)), dict(zip(self.agents, infos))

    def step(self, actions: dict[str, np.ndarray]):
        if not self.agents:
            raise RuntimeError("step() called after the episode ended; call reset()")
        try:
            act = np.concatenate([actions[a] for a in self.possible_agents]).reshape(-1, 2)
        except (KeyError, ValueError):
            # An agent without an action hovers (speed 0).
            act = np.array([actions.get(a, _HOVER) for a in self.possible_agents], dtype=float)
        self._obs, rewards, truncated, table = self.core.step(act)
        agents = self.possible_agents
        obs = dict(zip(agents, self._obs))
        rew = dict(zip(agents, rewards.tolist()))
        terms = dict.fromkeys(agents, False)
        truncs = dict.fromkeys(agents, bool(truncated))
        infos = dict(zip(agents, self.core.infos(table)))
        if truncated:
            self.agents = []
        return obs, rew, terms, truncs, infos

    def state(self) -> np.ndarray:
        """Every agent's observation concatenated, for centralised critics."""
        return self._obs.reshape(-1).copy()

    def render(self):
        if self.render_mode == "rgb_array":
            return top_view_rgb(self.core)
        return None

    def close(self) -> None:
        pass


def parallel_env(scenario: Scenario | dict | str | None = None, render_mode: str | None = None,
                 **kwargs: Any) -> FleetEnv:
    """Build the fleet env (the PettingZoo factory convention)."""
    return FleetEnv(scenario=scenario, render_mode=render_mode, **kwargs)


env = parallel_env
