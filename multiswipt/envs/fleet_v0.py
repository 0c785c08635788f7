"""The fleet env: one UAV agent per cluster, all stepped together (PettingZoo ``ParallelEnv``).

| Agents      | ``uav_0 .. uav_{N-1}``, one per cluster (fixed at construction)              |
| Action      | Box([-1, 1]^2, float32) per agent: speed and heading (``action.snap: slot``: |
|             | [-1, 1]^(1 + slots), a score for the anchor and each terminal slot)          |
| Observation | per agent, ``paper`` (own position) or ``rich`` (own cluster, padded)        |
| State       | every agent's observation, concatenated                                      |
| Horizon     | T slots, then every agent is truncated                                       |
| Reward      | each agent's own reward over its own cluster                                 |

``parallel_env()`` with no arguments builds a small default fleet of four UAVs over 24 terminals
that needs no file; ``parallel_env(scenario=PATH_OR_OBJECT)`` builds any other. ``env()`` is the
same fleet as PettingZoo's AEC env (agents act in turn; the slot runs when the last has acted),
made the way PettingZoo makes its own: ``parallel_to_aec``, then ``ClipOutOfBoundsWrapper`` and
``OrderEnforcingWrapper``.

Every live agent needs an action of shape (2,) at every step: a missing one raises ``KeyError``,
a misshapen, non-numeric or NaN one ``ValueError`` (the parallel env never invents an action).
Values outside [-1, 1] are clipped, as the action mapping always did; the AEC env's
``ClipOutOfBoundsWrapper`` also warns about them, as PettingZoo's own Box-action envs do.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec

from multiswipt.config import Scenario, scenario_from_dict
from multiswipt.envs.core import FleetCore
from multiswipt.envs.render import top_view_rgb
from multiswipt.envs.swipt_mec import resolve_scenario
from multiswipt.network import Network

#: The default fleet of ``parallel_env()``: four clusters of uneven size over 120 m x 120 m.
DEFAULT_FLEET: dict[str, Any] = {
    "name": "default_fleet",
    "layout": {
        "kind": "blobs",
        "area_m": [-60, -60, 60, 60],
        "blob_counts": [8, 6, 5, 3],
        "blob_std_m": 5.0,
        "n_background": 2,
        "min_spacing_m": 2.0,
        "seed": 3,
    },
    "fleet": {"n_uavs": 4, "clustering": "kmeans"},
    "observation": {"mode": "rich"},
}


class FleetEnv(ParallelEnv):
    """N UAVs over their clusters; see the module docstring."""

    metadata = {
        "name": "multiswipt_fleet_v0",
        "render_modes": ["rgb_array"],
        "render_fps": 4,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: Scenario | dict | str | None = None,
        render_mode: str | None = None,
        network: Network | None = None,
        clusters: np.ndarray | None = None,
    ) -> None:
        sc = scenario_from_dict(DEFAULT_FLEET) if scenario is None else resolve_scenario(scenario)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: {render_mode!r} is not one of {self.metadata['render_modes']}"
            )
        self.scenario = sc
        self.core = FleetCore(sc, network=network, clusters=clusters)
        self.possible_agents = [f"uav_{int(c)}" for c in self.core.cluster_ids]
        self.agents: list[str] = []
        self.render_mode = render_mode
        self._observation_spaces = {a: self.core.observation_space for a in self.possible_agents}
        act_shape = self.core.action_space.shape
        self._action_spaces = {
            a: spaces.Box(-1.0, 1.0, shape=act_shape, dtype=np.float32)
            for a in self.possible_agents
        }
        n = len(self.possible_agents)
        obs_space = self.core.observation_space
        self.state_space = spaces.Box(
            np.tile(obs_space.low, n), np.tile(obs_space.high, n), dtype=np.float32
        )
        self._obs = np.zeros((n,) + obs_space.shape, dtype=np.float32)
        self._action_shape = (n, *self.core.action_space.shape)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        self._obs = self.core.reset_seeded(seed)
        self.agents = list(self.possible_agents)
        infos = self.core.infos(None)
        return dict(zip(self.agents, self._obs)), dict(zip(self.agents, infos))

    def step(self, actions: Mapping[str, np.ndarray]):
        if not self.agents:
            raise RuntimeError("step() called after the episode ended; call reset()")
        try:
            act = np.array([actions[a] for a in self.possible_agents], dtype=float)
        except (KeyError, TypeError, ValueError):
            act = None
        # Refuse rather than guess, as PettingZoo's wrappers refuse a NaN or a wrong shape.
        if (
            act is None
            or act.shape != self._action_shape
            or len(actions) != act.shape[0]
            or np.isnan(act).any()
        ):
            raise self._action_error(actions)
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

    def _action_error(self, actions: Any) -> Exception:
        """The one-line error for the first bad entry of ``actions`` (the slow path of ``step``)."""
        if not isinstance(actions, Mapping):
            return TypeError(
                f"step(): actions must be a dict {{agent: action}}, got {type(actions).__name__}"
            )
        missing = [a for a in self.possible_agents if a not in actions]
        if missing:
            return KeyError(f"step(): no action for {missing}; every live agent needs one")
        unknown = sorted(str(a) for a in set(actions) - set(self.possible_agents))
        if unknown:
            return KeyError(
                f"step(): actions for unknown agents {unknown} (this fleet has "
                f"{', '.join(self.possible_agents)})"
            )
        for agent in self.possible_agents:
            if actions[agent] is None:
                return ValueError(
                    f"step(): the action of {agent} is None; every live agent needs one"
                )
            try:
                a = np.asarray(actions[agent], dtype=float)
            except (TypeError, ValueError):
                return ValueError(
                    f"step(): the action of {agent} is not numeric: {actions[agent]!r}"
                )
            if a.shape != (2,):
                return ValueError(
                    f"step(): the action of {agent} should have shape (2,), has shape {a.shape}"
                )
            if np.isnan(a).any():
                return ValueError(f"step(): the action of {agent} is NaN: {a.tolist()}")
        return ValueError("step(): malformed actions")  # unreachable: one check above fails

    def state(self) -> np.ndarray:
        """Every agent's observation concatenated, for centralised critics."""
        return self._obs.reshape(-1).copy()

    def render(self):
        if self.render_mode == "rgb_array":
            return top_view_rgb(self.core)
        return None

    def close(self) -> None:
        pass


def parallel_env(
    scenario: Scenario | dict | str | None = None, render_mode: str | None = None, **kwargs: Any
) -> FleetEnv:
    """Build the fleet env (the PettingZoo factory convention)."""
    return FleetEnv(scenario=scenario, render_mode=render_mode, **kwargs)


def raw_env(
    scenario: Scenario | dict | str | None = None, render_mode: str | None = None, **kwargs: Any
) -> AECEnv:
    """The fleet as an AEC env without the checking wrappers:
    ``parallel_to_aec(parallel_env(...))``."""
    return parallel_to_aec(parallel_env(scenario=scenario, render_mode=render_mode, **kwargs))


def env(
    scenario: Scenario | dict | str | None = None, render_mode: str | None = None, **kwargs: Any
) -> AECEnv:
    """The fleet as PettingZoo's AEC env, wrapped as PettingZoo wraps its own envs with a Box
    action: ``ClipOutOfBoundsWrapper`` (warns about and clips an action outside [-1, 1]^2, refuses
    NaN or a wrong shape) and ``OrderEnforcingWrapper`` (no step, observe or render before
    ``reset``). ``env.unwrapped`` is the ``FleetEnv``."""
    aec = wrappers.ClipOutOfBoundsWrapper(
        raw_env(scenario=scenario, render_mode=render_mode, **kwargs)
    )
    return wrappers.OrderEnforcingWrapper(aec)
