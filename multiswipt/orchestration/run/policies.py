"""From a scenario's ``agent`` section to the thing that acts: a ``PolicyMap`` of learners, or a
heuristic bound to an env's core; the learners' checked configs (``plan`` resolves a run's once);
the checkpoints' restore and the torch thread count. (It builds every learner; ``plan``,
``memory``, ``seed_batch``, ``state`` and ``experiments.spec`` read ``agents`` too.)"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from multiswipt.config import Scenario
from multiswipt.demonstrations import DEFAULT_DEMO_EPISODES, DEMONSTRATORS
from multiswipt.orchestration.errors import UserError, cause
from multiswipt.orchestration.jobs import agent_seed
from multiswipt.orchestration.run.folder import latest_dir
from multiswipt.search import DEFAULT_SAMPLES

if TYPE_CHECKING:
    from multiswipt.network import Network
    from multiswipt.orchestration.jobs import Job


#: The hyperparameters the orchestrator reads itself (they become other ones of the learner's
#: config), with their defaults.
ORCHESTRATOR_HYPERPARAMETERS: dict[str, Any] = {
    "set_encoder": False,
    "demonstrations": None,
    "demo_episodes": DEFAULT_DEMO_EPISODES,
    "demo_policy": None,
    "demo_samples": DEFAULT_SAMPLES,
}
#: Most demonstration episodes a run may play before training.
MAX_DEMO_EPISODES = 100_000


def learner_overrides(scenario: Scenario, num_envs: int) -> dict[str, Any]:
    """The hyperparameter overrides of a learner, with the replay buffer sized to the run.

    Unless the scenario sets ``buffer_size``, the buffer holds every transition the run makes
    (never more than the preset's capacity), so a buffer that never wraps behaves exactly as the
    preset's would while not reserving a million rows.
    """
    from agents import has_buffer, preset

    hp = dict(scenario.agent.hyperparameters)
    if hp.pop("set_encoder", ORCHESTRATOR_HYPERPARAMETERS["set_encoder"]):
        hp.update(_set_layout(scenario))
    _demonstration_overrides(scenario, hp)
    if hp.get("critic_gate") is not None and scenario.action.residual == "none":
        raise UserError(
            "agent.hyperparameters.critic_gate: needs action.residual (its zero action is the "
            "rule's move; without a rule the zero action is no fallback)"
        )
    if hp.get("policy_head") == "categorical" and scenario.action.snap != "slot":
        raise UserError(
            "agent.hyperparameters.policy_head: 'categorical' chooses among the pointer "
            f"coding's slots, so it needs action.snap: slot, not {scenario.action.snap!r}"
        )
    if has_buffer(scenario.agent.algorithm) and "buffer_size" not in hp:
        cap = preset(scenario.agent.algorithm, scenario.agent.profile).buffer_size
        need = max(scenario.train.steps + scenario.physics.horizon_slots, 1) * num_envs
        hp["buffer_size"] = int(min(cap, need))
    return hp


def _demonstration_overrides(scenario: Scenario, hp: dict[str, Any]) -> None:
    """Check ``demonstrations`` and ``demo_episodes`` (taken out of ``hp``) and give the learner
    its ``demo_fraction`` (RLPD's 0.5 unless set)."""
    from agents import has_buffer

    rule = hp.pop("demonstrations", None)
    episodes = hp.pop("demo_episodes", ORCHESTRATOR_HYPERPARAMETERS["demo_episodes"])
    key = "agent.hyperparameters"
    _teacher_overrides(rule, hp.pop("demo_policy", None), hp.pop("demo_samples", DEFAULT_SAMPLES))
    if rule is None:
        if hp.get("demo_fraction", 0.0) not in (0, 0.0):
            raise UserError(
                f"{key}.demo_fraction: needs {key}.demonstrations (the rule whose episodes "
                "the minibatches draw on)"
            )
        return
    if rule not in DEMONSTRATORS:
        raise UserError(
            f"{key}.demonstrations: unknown rule {rule!r} (expected one of "
            f"{', '.join(DEMONSTRATORS)})"
        )
    if not has_buffer(scenario.agent.algorithm):
        raise UserError(
            f"{key}.demonstrations: needs a replay learner (sac_sk, sac, td3, ddpg), not "
            f"{scenario.agent.algorithm}"
        )
    if isinstance(episodes, bool) or not isinstance(episodes, int):
        raise UserError(f"{key}.demo_episodes: expected a whole number, got {episodes!r}")
    if not 1 <= episodes <= MAX_DEMO_EPISODES:
        raise UserError(f"{key}.demo_episodes: {episodes} is outside [1, {MAX_DEMO_EPISODES}]")
    hp.setdefault("demo_fraction", 0.5)


def _teacher_overrides(rule: Any, policy: Any, samples: Any) -> None:
    """``demonstrations: search`` plays decision-time search over the trained pointer fleet
    ``demo_policy`` (a run folder or pack), ``demo_samples`` futures a choice; no other rule
    takes a policy."""
    key = "agent.hyperparameters"
    if rule != "search":
        if policy is not None:
            raise UserError(f"{key}.demo_policy: only demonstrations: search plays a policy")
        return
    if policy is None or not (Path(str(policy)) / "scenario.yaml").is_file():
        raise UserError(
            f"{key}.demo_policy: demonstrations: search needs the run folder or pack of a "
            f"trained pointer fleet (a folder with scenario.yaml), not {policy!r}"
        )
    if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= 1024:
        raise UserError(
            f"{key}.demo_samples: expected a whole number in [1, 1024], got {samples!r}"
        )


def _set_layout(scenario: Scenario) -> dict[str, int]:
    """``set_encoder: true``: the rich observation's layout for the learner's set encoder (its
    globals, then one item per terminal slot; a padding slot is all zeros)."""
    from multiswipt.envs.core import RICH_GLOBALS, rich_terminal_features

    if scenario.observation.mode != "rich":
        raise UserError(
            "agent.hyperparameters.set_encoder: needs observation.mode rich (the paper's "
            "observation holds no terminals)"
        )
    features = rich_terminal_features(scenario.observation)
    return {"set_prefix": RICH_GLOBALS, "set_features": len(features)}


def make_policy_map(scenario: Scenario, agent_ids: list[str], obs_space, action_space, seed: int):
    """A ``PolicyMap`` over ``agent_ids``: shared (one learner, seeded ``seed``) or independent
    (a policy per agent, seeded by its cluster: one batched learner where the algorithm allows).

    Hyperparameter errors of the agents package become one-line ``UserError``s.
    """
    from agents import PolicyMap, make_learner, supports_members, with_agent_id

    a = scenario.agent
    sharing = a.sharing if len(agent_ids) > 1 else "shared"
    id_in_obs = a.id_in_obs and sharing == "shared"
    space = with_agent_id(obs_space, len(agent_ids)) if id_in_obs else obs_space
    common = dict(profile=a.profile, device="cpu", horizon=scenario.physics.horizon_slots)
    lone = iter(agent_ids)

    def make(num_envs: int):
        s = seed if sharing == "shared" else agent_seed(scenario, next(lone))
        return make_learner(
            a.algorithm,
            space,
            action_space,
            num_envs=num_envs,
            seed=s,
            overrides=learner_overrides(scenario, num_envs),
            **common,
        )

    def make_members(agents: list[str]):
        return make_learner(
            a.algorithm,
            space,
            action_space,
            num_envs=1,
            members=len(agents),
            seeds=[agent_seed(scenario, x) for x in agents],
            overrides=learner_overrides(scenario, 1),
            **common,
        )

    try:
        batched = sharing == "independent" and supports_members(a.algorithm)
        return PolicyMap(
            agent_ids,
            sharing=sharing,
            make=make,
            id_in_obs=id_in_obs,
            make_members=make_members if batched else None,
        )
    except (ValueError, TypeError) as err:
        raise _hyperparameter_error(err, scenario) from None


def _hyperparameter_error(err: Exception, scenario: Scenario) -> UserError:
    """A hyperparameter error of the agents package as a one-line ``UserError`` naming its key
    (an unknown key gets the nearest valid one)."""
    msg = str(err)
    if isinstance(err, ValueError):
        if msg.endswith(f"unknown hyperparameter for {scenario.agent.algorithm}"):
            msg += _unknown_hint(msg.partition(":")[0].removeprefix("agent."), scenario)
        return UserError(msg if msg.startswith("agent.") else f"agent.hyperparameters: {msg}")
    return UserError(f"agent.hyperparameters: {msg}")


def learner_configs(scenario: Scenario) -> list[tuple[Any, int]]:
    """The checked hyperparameters of each learner a run builds, with its ``num_envs``: one over
    every UAV (shared) or one per UAV (independent; the members of a batched learner count one
    each). Bad values are one-line ``UserError``s."""
    from agents import preset
    from agents.checks import checked

    a = scenario.agent
    n = scenario.fleet.n_uavs
    shared = a.sharing == "shared" or n == 1
    num_envs = n if shared else 1
    try:
        cfg = checked(preset(a.algorithm, a.profile, learner_overrides(scenario, num_envs)))
    except (ValueError, TypeError) as err:
        raise _hyperparameter_error(err, scenario) from None
    horizon = scenario.physics.horizon_slots
    # A window reaches back at most over the whole episode, which the bootstrap window of the last
    # transition sees as T + 1 observations; None (where the learner allows it) means exactly that.
    if getattr(cfg, "window", None) is not None and cfg.window > horizon + 1:
        raise UserError(
            f"agent.hyperparameters.window: {cfg.window} observations exceed an episode "
            f"and its bootstrap step (physics.horizon_slots + 1 = {horizon + 1})"
        )
    return [(cfg, num_envs)] * (1 if shared else n)


def hyperparameter_names(scenario: Scenario) -> list[str]:
    """The hyperparameters the scenario's learner has ([] for a heuristic)."""
    import dataclasses

    from agents import preset

    if not scenario.agent.learned:
        return []
    return [
        f.name for f in dataclasses.fields(preset(scenario.agent.algorithm, scenario.agent.profile))
    ]


def _unknown_hint(key: str, scenario: Scenario) -> str:
    """What to say of a hyperparameter the learner does not have: the algorithms that have it (a
    file written for another learner, ``--set agent.algorithm=...``), else the nearest name."""
    import dataclasses

    from agents.config import REGISTRY
    from multiswipt.config import did_you_mean

    algo = scenario.agent.algorithm
    owners = [
        name
        for name, spec in REGISTRY.items()
        if key in {f.name for f in dataclasses.fields(spec.config)}
    ]
    if owners:
        return (
            f" (a hyperparameter of {', '.join(owners)}; give {algo} its own with "
            "--set 'agent.hyperparameters={...}')"
        )
    return did_you_mean(key, hyperparameter_names(scenario))


def _load_error(directory: Path, err: Exception) -> UserError:
    """A checkpoint that loads but does not fit this scenario's networks is mismatched, not
    corrupt: say so, with the first differing shape torch names."""
    text = str(err)
    shapes = re.search(
        r"size mismatch for ([\w.]+): copying a param with shape torch.Size\((\[.*?\])\) "
        r"from checkpoint, the shape in current model is torch.Size\((\[.*?\])\)",
        text,
    )
    if shapes or "Missing key" in text or "Unexpected key" in text or "does not fit" in text:
        what = (
            f"{shapes[1]} is {shapes[2]} in the checkpoint, {shapes[3]} for this scenario"
            if shapes
            else text.strip().splitlines()[0]
        )
        return UserError(
            f"{directory}: checkpoint does not match the run's scenario.yaml ({what}); "
            "it was trained on another scenario or learner"
        )
    return UserError(f"{directory}: corrupt checkpoint ({cause(err)})")


class PolicyController:
    """A ``PolicyMap`` behind the array interface the heuristics have (rows = UAVs of an env)."""

    def __init__(self, policy_map, agent_ids: list[str]) -> None:
        self.pm = policy_map
        self.agent_ids = list(agent_ids)

    def act(
        self, obs: np.ndarray, deterministic: bool = True, episode_start: np.ndarray | None = None
    ) -> np.ndarray:
        d = dict(zip(self.agent_ids, obs))
        starts = (
            False
            if episode_start is None
            else {a: bool(s) for a, s in zip(self.agent_ids, np.asarray(episode_start).reshape(-1))}
        )
        out = self.pm.act(d, deterministic=deterministic, episode_start=starts)
        return np.stack([np.asarray(out[a], dtype=np.float32) for a in self.agent_ids])

    def reset(self) -> None:
        pass


def policy_factory(scenario: Scenario, network: Network, run_dir: Path, jobs: list[Job]):
    """``core -> controller`` of the run's policy over the core's clusters: the trained one (from
    the checkpoints in ``run_dir`` of ``jobs``), or the heuristic the scenario names."""
    from multiswipt.envs.fleet_v0 import FleetEnv
    from multiswipt.orchestration.run.evaluation import RowsController, heuristic_factory

    if not scenario.agent.learned:
        return heuristic_factory(scenario.agent.algorithm, scenario.eval.seed_list[0])
    ckpt = run_dir / "checkpoints"

    def load(job: Job):
        env = FleetEnv(
            scenario,
            network=network,
            clusters=None if job.clusters is None else np.asarray(job.clusters),
        )
        where = latest_dir(ckpt / job.name)
        if where is None:
            raise UserError(f"{ckpt / job.name}: missing checkpoint")
        pm = load_policy_map(
            scenario,
            where,
            list(env.possible_agents),
            env.observation_space(env.possible_agents[0]),
            env.action_space(env.possible_agents[0]),
        )
        return pm

    loaded: dict[str, Any] = {}

    def make(core):
        ids = core.cluster_ids.tolist()
        agents = [f"uav_{c}" for c in ids]
        if scenario.agent.sharing == "shared":
            pm = load(jobs[0])
            if len(ids) == network.n_uavs:
                return PolicyController(pm, agents)
            # A shared policy over a subset of clusters: rows act through the fleet's map.
            learner = next(iter(pm.learners.values()))
            return _SubsetShared(pm, learner, ids, network.n_uavs)
        # Independent: each row acts through the policy of its cluster, in the job holding it.
        by_cluster = {c: j for j in jobs for c in j.clusters}
        rows_of: dict[str, list[int]] = {}
        for n, c in enumerate(ids):
            rows_of.setdefault(by_cluster[c].name, []).append(n)
        parts = []
        for job in jobs:
            if job.name in rows_of:
                pm = loaded.setdefault(job.name, load(job))
                rows = rows_of[job.name]
                parts.append((rows, PolicyController(pm, [f"uav_{ids[n]}" for n in rows])))
        return RowsController(parts, len(ids))

    return make


def search_teacher(scenario: Scenario, network: Network):
    """``core -> PolicySearch`` over the trained pointer fleet ``demo_policy`` (``demo_samples``
    futures a choice): the teacher of ``demonstrations: search``; None for other rules. Its
    fleet must see, act and be partitioned as this scenario's."""
    from multiswipt.orchestration.jobs import make_jobs
    from multiswipt.orchestration.run.folder import open_run
    from multiswipt.search import search_factory

    hp = scenario.agent.hyperparameters
    if hp.get("demonstrations") != "search":
        return None
    run_dir, teacher = open_run(Path(str(hp["demo_policy"])))
    key = "agent.hyperparameters.demo_policy"
    same = ("observation", "action", "layout", "fleet", "physics")
    if any(getattr(teacher, s) != getattr(scenario, s) for s in same):
        raise UserError(f"{key}: {run_dir} sees, acts or was partitioned otherwise than this fleet")
    learned = policy_factory(teacher, network, run_dir, make_jobs(teacher, run_dir, network))
    search = search_factory(learned, int(hp.get("demo_samples", DEFAULT_SAMPLES)))

    def make(core):
        try:
            return search(core)
        except ValueError as err:
            raise UserError(f"{key}: {str(err).removeprefix('search: ')}") from None

    return make


class _SubsetShared:
    """A shared fleet policy acting for some clusters only (one-hot ids keep their fleet index)."""

    def __init__(self, pm, learner, ids: list[int], n_total: int) -> None:
        self.pm, self.learner, self.ids, self.n_total = pm, learner, ids, n_total

    def act(self, obs, deterministic=True, episode_start=None):
        o = np.asarray(obs, np.float32)
        if self.pm.id_in_obs:
            o = np.concatenate([o, np.eye(self.n_total, dtype=np.float32)[self.ids]], axis=1)
        return np.asarray(self.learner.act(o, deterministic, episode_start), np.float32)

    def reset(self):
        pass


def use_torch_threads(scenario: Scenario) -> None:
    """Run torch on ``train.torch_threads`` threads in this process: every path that trains or
    acts with a learned policy comes through here. (Left at torch's default, one thread per core,
    an evaluation beside a training process can stall its OpenMP team several-fold.)"""
    import torch

    torch.set_num_threads(scenario.train.torch_threads)


def with_torch_threads(scenario: Scenario, threads: int | None) -> Scenario:
    """``scenario`` with ``train.torch_threads`` set to ``threads`` (checked as the schema does);
    unchanged when ``threads`` is None."""
    if threads is None:
        return scenario
    try:
        train = type(scenario.train).model_validate(
            {**scenario.train.model_dump(), "torch_threads": threads}
        )
    except ValueError:
        raise UserError(f"torch_threads: {threads!r} is not a thread count in 1..1024") from None
    return scenario.model_copy(update={"train": train})


def load_policy_map(
    scenario: Scenario, directory: Path, agent_ids: list[str], obs_space, action_space
):
    """A policy map restored from a checkpoint folder, with one-line errors; torch then runs on
    the scenario's ``train.torch_threads``."""
    use_torch_threads(scenario)
    pm = make_policy_map(scenario, agent_ids, obs_space, action_space, seed=0)
    return restore_policy_map(pm, directory)


def missing_buffers(pm, directory: Path) -> list[Path]:
    """The replay-buffer files of ``pm``'s learners that are not in the checkpoint ``directory``."""
    from agents.base import buffer_path

    return [
        buffer_path(directory / f"{name}.pt")
        for name, learner in pm.learners.items()
        if learner.has_buffer and not buffer_path(directory / f"{name}.pt").is_file()
    ]


def restore_policy_map(pm, directory: Path, need_buffers: bool = False):
    """Load the checkpoint folder ``directory`` into ``pm``, with one-line errors.

    Checkpoint files are read as data only (``agents.base.load_plain``); a file that holds
    anything else is refused with its name. ``need_buffers`` (a resume): a replay buffer that is
    missing is refused, since training on without it would silently differ from the run."""
    from agents.base import CheckpointError

    if not (directory / "policy_map.json").is_file():
        raise UserError(f"{directory}: missing checkpoint (no policy_map.json)")
    try:
        meta = json.loads((directory / "policy_map.json").read_text(encoding="utf-8"))
    except Exception:  # damaged JSON: reported as corrupt below by pm.load
        meta = None
    ids = meta.get("agent_ids") if isinstance(meta, dict) else None
    if (
        isinstance(meta, dict)
        and isinstance(meta.get("sharing"), str)
        and isinstance(ids, list)
        and all(isinstance(a, str) for a in ids)
        and (meta["sharing"], ids) != (pm.sharing, pm.agent_ids)
    ):
        raise UserError(
            f"{directory}: checkpoint does not match the run's scenario.yaml (it holds "
            f"{meta['sharing'][:40]} policies for {', '.join(ids)[:200]}; the scenario asks "
            f"for {pm.sharing} policies for {', '.join(pm.agent_ids)})"
        )
    missing = missing_buffers(pm, directory)
    if need_buffers and missing:
        raise UserError(
            f"{missing[0]}: the replay buffer is missing, so a resumed run would not be "
            "exact (--without-buffer continues anyway)"
        )
    try:
        pm.load(directory)
    except CheckpointError as err:
        raise UserError(str(err)) from None
    except Exception as err:  # json/state-dict mismatches raise many types on a damaged file
        raise _load_error(directory, err) from err
    return pm
