"""The paper's single-UAV MDP as a gymnasium env (``multiswipt/SwiptMec-v0``).

| Action      | Box([-1, 1]^2, float32): speed (a0 + 1)/2 v_max, heading (a1 + 1) pi |
| Observation | ``paper``: (x_u, y_u) scaled to [-1, 1]; ``rich``: see docs/MODEL.md   |
| Horizon     | T slots (30), then ``truncated``                                       |
| Reward      | r = -rho1 E_total + rho2 F_energy - R_bar [oob] + rho3 R_w + R_char     |
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from multiswipt.config import Scenario, preset, scenario_from_dict
from multiswipt.envs.core import FleetCore
from multiswipt.envs.render import top_view_rgb


def resolve_scenario(scenario: Scenario | dict | str | None, default: str = "paper") -> Scenario:
    """A Scenario from an object, a mapping, a YAML path, or the named default preset."""
    from multiswipt.config import load_scenario

    if scenario is None:
        return preset(default)
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, dict):
        return scenario_from_dict(scenario)
    return load_scenario(scenario)


class SwiptMecEnv(gym.Env):
    """One UAV over one cluster: the paper's MDP. ``scenario`` must have ``fleet.n_uavs == 1``."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        scenario: Scenario | dict | str | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        sc = resolve_scenario(scenario)
        if overrides:
            sc = scenario_from_dict({**sc.model_dump(), **overrides})
        if sc.fleet.n_uavs != 1:
            raise ValueError(
                f"fleet.n_uavs: the single-UAV env needs 1 UAV, got {sc.fleet.n_uavs}; "
                "use multiswipt.envs.fleet_v0 for fleets"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: {render_mode!r} is not one of {self.metadata['render_modes']}"
            )
        self.scenario = sc
        self.core = FleetCore(sc)
        self.observation_space = self.core.observation_space
        self.action_space = self.core.action_space
        self.render_mode = render_mode

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs = self.core.reset_seeded(seed)
        return obs[0], self.core.infos(None)[0]

    def step(self, action):
        obs, reward, truncated, table = self.core.step(
            np.asarray(action, dtype=float).reshape(1, -1)
        )
        info = self.core.infos(table)[0]
        return obs[0], float(reward[0]), False, bool(truncated), info

    def render(self):
        if self.render_mode == "rgb_array":
            return top_view_rgb(self.core)
        return None
