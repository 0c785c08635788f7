"""The fleet env (``fleet_v0``) as a BenchMARL task, through TorchRL's ``PettingZooWrapper``.

Needs the ``marl`` extra (``pip install 'multiswipt[marl]'``)::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig
    from multiswipt.integrations.benchmarl import fleet_task

    Experiment(fleet_task("scenarios/large_area.yaml"), MappoConfig.get_from_yaml(),
               MlpConfig.get_from_yaml(), seed=0, config=ExperimentConfig.get_from_yaml()).run()

| Group       | ``uav``: every UAV, ``uav_0 .. uav_{N-1}`` in fleet_v0's order              |
| Action      | (N, 2) in [-1, 1]: speed and heading (continuous only, as fleet_v0)         |
| Observation | ``(uav, observation)``: fleet_v0's per-UAV observations, (N, obs_dim)       |
| State       | ``state``: fleet_v0's ``state()``, every observation concatenated           |
| Info        | ``(uav, info)``: each UAV's reward and its terms (``INFO``; zeros at reset) |
| Horizon     | ``physics.horizon_slots``; every UAV is truncated at once, none terminates  |

BenchMARL logs the mean of each info entry per batch (``collection/uav/info/reward_energy``, ...).

**Seeds.** An env of this task is a TorchRL ``SerialEnv`` of ``num_envs`` copies of the fleet
(batch size ``(num_envs,)``), made here rather than by BenchMARL, whose copies would all get one
seed and replay one episode stream. Copy ``k`` of ``n`` started from seed ``s`` (the
experiment's seed; ``train.seed`` of the scenario when none is given) resets its episode ``j``
with ``episode_seed(s, k + j n)``, the rule by which ``multiswipt run`` resets its training
episode ``e`` (``episode_seed(train.seed, e)``): the copies together play episodes 0, 1, 2, ...
of that stream, none twice. With ``train.reset_seed`` set, every episode is reset with it (the
paper's fixed episode). ``reset(seed=s)`` (TorchRL's ``set_seed``) starts the stream again at
episode 0, and a reset before any step of an episode plays that episode again: TorchRL resets
once when it builds an env and once more when a rollout starts, so the first episode played is
episode 0. BenchMARL builds its evaluation env with the same seed, so it evaluates on episodes of
the training stream, not on the scenario's held-out ``eval`` seeds.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

try:
    from benchmarl.environments.common import Task, TaskClass
    from torchrl.data import Composite
    from torchrl.envs import EnvBase, SerialEnv
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
except ImportError as err:  # the optional extra is not installed (or is broken: say which)
    raise ImportError(
        f"multiswipt.integrations.benchmarl needs BenchMARL and TorchRL ({err}): "
        "pip install 'multiswipt[marl]'"
    ) from err

from multiswipt.config import Scenario, scenario_from_dict
from multiswipt.envs.fleet_v0 import DEFAULT_FLEET, FleetEnv
from multiswipt.envs.swipt_mec import resolve_scenario
from multiswipt.network import Network, build_network
from multiswipt.orchestration.jobs import episode_seed
from multiswipt.reward import TERMS

#: The one agent group: every UAV of the fleet.
GROUP = "uav"
#: Each UAV's info: its reward and the reward's terms in the slot (``info["breakdown"]``'s
#: ``reward_*`` keys). Not the whole breakdown: TorchRL copies infos key by key, and its 32 keys
#: double the cost of a step.
INFO = (*(f"reward_{t}" for t in TERMS), "reward")
#: The infos of a reset, when no slot has run: zeros (TorchRL needs the same keys at reset and
#: at every step, to stack them into tensors).
_RESET_INFO = dict.fromkeys(INFO, 0.0)


class SeededFleet(FleetEnv):
    """``fleet_v0`` with the episode seeds of the module docstring, and infos of fixed keys
    (``INFO``, floats) that TorchRL can stack."""

    def __init__(
        self, scenario: Scenario, network: Network | None = None, copy: int = 0, copies: int = 1
    ) -> None:
        super().__init__(scenario=scenario, network=network)
        if not 0 <= copy < copies:
            raise ValueError(f"copy: {copy} is not one of the {copies} copies (0..{copies - 1})")
        self.copy, self.copies = copy, copies
        self._start = self.scenario.train.seed
        self._episode = 0
        self._stepped = False  # whether the current episode has run a slot

    def episode_seed(self) -> int:
        """The reset seed of the current episode of this copy."""
        fixed = self.scenario.train.reset_seed
        if fixed is not None:
            return fixed
        return episode_seed(self._start, self.copy + self._episode * self.copies)

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._start, self._episode = int(seed), 0
        elif self._stepped:
            self._episode += 1
        self._stepped = False
        obs, _ = super().reset(seed=self.episode_seed(), options=options)
        return obs, {a: dict(_RESET_INFO) for a in self.agents}

    def step(self, actions):
        obs, rewards, terms, truncs, infos = super().step(actions)
        self._stepped = True
        info = {a: {k: i["breakdown"][k] for k in INFO} for a, i in infos.items()}
        return obs, rewards, terms, truncs, info


def _copy_env(
    scenario: Scenario, network: Network, seed: int, copies: int, device: Any, copy: int
) -> PettingZooWrapper:
    """Copy ``copy`` of a batch, wrapped for TorchRL."""
    env = SeededFleet(scenario, network, copy=copy, copies=copies)
    return PettingZooWrapper(
        env=env,
        return_state=True,  # FleetEnv.state() and its state_space
        group_map={GROUP: list(env.possible_agents)},
        use_mask=False,  # every UAV acts in every slot; none leaves early
        categorical_actions=True,  # no effect: the actions are boxes
        seed=seed,
        done_on_any=True,  # every UAV is truncated at the same slot, so any = all
        device=device,
    )


def fleet_envs(
    scenario: Scenario | dict | str | None = None,
    num_envs: int = 1,
    seed: int | None = None,
    device: Any = "cpu",
) -> SerialEnv:
    """``num_envs`` copies of the fleet as one TorchRL env of batch size ``(num_envs,)``, seeded
    as the module docstring says. The partition is computed once and shared by the copies."""
    sc = _scenario(scenario)
    network = build_network(sc)
    start = sc.train.seed if seed is None else int(seed)
    make = partial(_copy_env, sc, network, start, num_envs, device)
    return SerialEnv(
        num_envs, make, create_env_kwargs=[{"copy": k} for k in range(num_envs)], device=device
    )


def _scenario(scenario: Scenario | dict | str | None) -> Scenario:
    """A Scenario from anything ``fleet_v0.parallel_env(scenario=...)`` takes (None: its default
    fleet)."""
    return scenario_from_dict(DEFAULT_FLEET) if scenario is None else resolve_scenario(scenario)


class FleetTaskClass(TaskClass):
    """The BenchMARL task of a fleet scenario. Its config is ``{"scenario": ...}``, anything
    ``fleet_v0.parallel_env(scenario=...)`` takes, stored resolved (every default filled in, as
    plain data), so BenchMARL's saved config and logged hyperparameters hold the whole scenario.
    """

    def __init__(self, name: str, config: dict[str, Any] | None) -> None:
        config = dict(config or {})
        unknown = sorted(set(config) - {"scenario"})
        if unknown:
            raise ValueError(f"task config: unknown keys {unknown}; the only key is 'scenario'")
        resolved = _scenario(config.get("scenario"))
        super().__init__(name, {"scenario": resolved.model_dump(mode="json")})

    @property
    def scenario(self) -> Scenario:
        """The task's scenario."""
        return scenario_from_dict(self.config["scenario"])

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any
    ) -> Callable[[], EnvBase]:
        # Always batched, even for one env: a batch-less env would be copied by BenchMARL into
        # a SerialEnv of identically seeded copies (and BenchMARL's ``parallel_collection``,
        # which only applies to batch-less envs, has no effect). The actions are always
        # continuous, whatever ``continuous_actions`` says.
        return partial(fleet_envs, self.scenario, num_envs, seed, device)

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return self.scenario.physics.horizon_slots

    def has_render(self, env: EnvBase) -> bool:
        # The batched env has no render(), and the top view (matplotlib) costs tens of ms a
        # frame: render with fleet_v0.parallel_env(render_mode="rgb_array") instead.
        return False

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return {GROUP: [f"uav_{k}" for k in range(self.scenario.fleet.n_uavs)]}

    def observation_spec(self, env: EnvBase) -> Composite:
        return _only(env, "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        return _only(env, "info")

    def state_spec(self, env: EnvBase) -> Composite | None:
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched.clone()

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None  # every action is always allowed

    @staticmethod
    def env_name() -> str:
        return "multiswipt"


def _only(env: EnvBase, key: str) -> Composite:
    """The unbatched observation spec with only ``(GROUP, key)`` left (what BenchMARL's models
    read as the group's observation, or its info)."""
    spec = env.full_observation_spec_unbatched.clone()
    for name in list(spec[GROUP].keys()):
        if name != key:
            del spec[GROUP][name]
    del spec["state"]
    return spec


class FleetTask(Task):
    """The tasks of this integration (one: the fleet env over any scenario)."""

    FLEET_V0 = None

    @staticmethod
    def associated_class() -> type[FleetTaskClass]:
        return FleetTaskClass

    def get_task(self, config: dict[str, Any] | None = None) -> FleetTaskClass:
        # No YAML of ours in BenchMARL's conf/task: no config means fleet_v0's default fleet.
        return self.associated_class()(name=self.name, config=config or {})


def fleet_task(scenario: Scenario | dict | str | None = None) -> FleetTaskClass:
    """The BenchMARL task of a scenario (a YAML path, a mapping, a ``Scenario``; None:
    ``fleet_v0.parallel_env()``'s default fleet of four UAVs)."""
    return FleetTask.FLEET_V0.get_task({"scenario": scenario})
