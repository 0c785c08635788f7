"""From a scenario's ``agent`` section to the thing that acts: a ``PolicyMap`` of learners, or a
heuristic bound to an env's core. The only module of the orchestrator that touches ``agents``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from multiswipt.config import Scenario
from multiswipt.orchestration.run_dir import UserError


def learner_overrides(scenario: Scenario, num_envs: int) -> dict[str, Any]:
    """The hyperparameter overrides of a learner, with the replay buffer sized to the run.

    Unless the scenario sets ``buffer_size``, the buffer holds every transition the run makes
    (never more than the preset's capacity), so a buffer that never wraps behaves exactly as the
    preset's would while not reserving a million rows.
    """
    hp = dict(scenario.agent.hyperparameters)
    if scenario.agent.algorithm != "ppo" and "buffer_size" not in hp:
        from agents import preset

        cap = preset(scenario.agent.algorithm, scenario.agent.profile).buffer_size
        need = max(scenario.train.steps + scenario.physics.horizon_slots, 1) * num_envs
        hp["buffer_size"] = int(min(cap, need))
    return hp


def make_policy_map(scenario: Scenario, agent_ids: list[str], obs_space, action_space, seed: int):
    """A ``PolicyMap`` over ``agent_ids``: shared (one learner) or independent (one per agent).

    Hyperparameter errors of the agents package become one-line ``UserError``s.
    """
    from agents import PolicyMap, make_learner, with_agent_id

    a = scenario.agent
    id_in_obs = a.id_in_obs and a.sharing == "shared"
    space = with_agent_id(obs_space, len(agent_ids)) if id_in_obs else obs_space

    counter = iter(range(10**6))

    def make(num_envs: int):
        # Independent learners over several agents get distinct seeds in agent order.
        k = next(counter)
        return make_learner(a.algorithm, space, action_space, num_envs=num_envs, profile=a.profile,
                            overrides=learner_overrides(scenario, num_envs), seed=seed + 7919 * k,
                            device="cpu")

    try:
        return PolicyMap(agent_ids, sharing=a.sharing if len(agent_ids) > 1 else "shared", make=make,
                         id_in_obs=id_in_obs)
    except ValueError as err:
        msg = str(err)
        raise UserError(msg if msg.startswith("agent.") else f"agent.hyperparameters: {msg}") from None
    except TypeError as err:
        raise UserError(f"agent.hyperparameters: {err}") from None


def learner_configs(scenario: Scenario) -> list[tuple[Any, int]]:
    """The checked hyperparameters of each learner a run builds, with its ``num_envs``: one over
    every UAV (shared) or one per UAV (independent). Bad values are one-line ``UserError``s."""
    from agents import preset
    from agents.checks import checked

    a = scenario.agent
    n = scenario.fleet.n_uavs
    shared = a.sharing == "shared" or n == 1
    num_envs = n if shared else 1
    try:
        cfg = checked(preset(a.algorithm, a.profile, learner_overrides(scenario, num_envs)))
    except ValueError as err:
        msg = str(err)
        raise UserError(msg if msg.startswith("agent.") else f"agent.hyperparameters: {msg}") from None
    except TypeError as err:
        raise UserError(f"agent.hyperparameters: {err}") from None
    horizon = scenario.physics.horizon_slots
    # A window reaches back at most over the whole episode, which the bootstrap window of the last
    # transition sees as T + 1 observations; None (where the learner allows it) means exactly that.
    if getattr(cfg, "window", None) is not None and cfg.window > horizon + 1:
        raise UserError(f"agent.hyperparameters.window: {cfg.window} observations exceed an episode "
                        f"and its bootstrap step (physics.horizon_slots + 1 = {horizon + 1})")
    return [(cfg, num_envs)] * (1 if shared else n)


def check_agent(scenario: Scenario) -> None:
    """Check the scenario's hyperparameters and its memory estimate, then build its learner once
    on a dummy space, so that bad settings fail before any work; check that TensorBoard is
    importable when the scenario asks for it."""
    from multiswipt.orchestration.memory import check_memory

    if scenario.train.tensorboard:
        try:
            import torch.utils.tensorboard  # noqa: F401
        except ImportError:
            raise UserError("train.tensorboard: TensorBoard is not installed "
                            "(pip install 'multiswipt[tensorboard]')") from None
    configs = learner_configs(scenario) if scenario.agent.learned else []
    check_memory(scenario, configs)
    if not scenario.agent.learned:
        return
    from gymnasium import spaces

    box = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    make_policy_map(scenario, ["uav_0"], box, box, seed=0)


def learner_seed(scenario: Scenario, job_index: int) -> int:
    """Seed of a training job's learner: the train seed, and the cluster for independent jobs."""
    return int(np.random.SeedSequence([scenario.train.seed, 17, job_index]).generate_state(1)[0])


class PolicyController:
    """A ``PolicyMap`` behind the array interface the heuristics have (rows = UAVs of an env)."""

    def __init__(self, policy_map, agent_ids: list[str]) -> None:
        self.pm = policy_map
        self.agent_ids = list(agent_ids)

    def act(self, obs: np.ndarray, deterministic: bool = True,
            episode_start: np.ndarray | None = None) -> np.ndarray:
        d = dict(zip(self.agent_ids, obs))
        starts = (False if episode_start is None
                  else {a: bool(s) for a, s in zip(self.agent_ids, np.asarray(episode_start).reshape(-1))})
        out = self.pm.act(d, deterministic=deterministic, episode_start=starts)
        return np.stack([np.asarray(out[a], dtype=np.float32) for a in self.agent_ids])

    def reset(self) -> None:
        pass


def load_policy_map(scenario: Scenario, directory: Path, agent_ids: list[str], obs_space,
                    action_space):
    """A policy map restored from a checkpoint folder, with one-line errors."""
    pm = make_policy_map(scenario, agent_ids, obs_space, action_space, seed=0)
    return restore_policy_map(pm, directory)


def missing_buffers(pm, directory: Path) -> list[Path]:
    """The replay-buffer files of ``pm``'s learners that are not in the checkpoint ``directory``."""
    from agents.base import buffer_path

    return [buffer_path(directory / f"{name}.pt") for name, learner in pm.learners.items()
            if learner.has_buffer and not buffer_path(directory / f"{name}.pt").is_file()]


def restore_policy_map(pm, directory: Path, need_buffers: bool = False):
    """Load the checkpoint folder ``directory`` into ``pm``, with one-line errors.

    Checkpoint files are read as data only (``agents.base.load_plain``); a file that holds
    anything else is refused with its name. ``need_buffers`` (a resume): a replay buffer that is
    missing is refused, since training on without it would silently differ from the run."""
    from agents.base import CheckpointError

    if not (directory / "policy_map.json").is_file():
        raise UserError(f"{directory}: missing checkpoint (no policy_map.json)")
    missing = missing_buffers(pm, directory)
    if need_buffers and missing:
        raise UserError(f"{missing[0]}: the replay buffer is missing, so a resumed run would not be "
                        "exact (--without-buffer continues anyway)")
    try:
        pm.load(directory)
    except CheckpointError as err:
        raise UserError(str(err)) from None
    except Exception as err:  # json/state-dict mismatches raise many types on a damaged file
        raise UserError(f"{directory}: corrupt checkpoint ({err.__class__.__name__})") from None
    return pm
