"""The Python entry points (re-exported lazily by ``multiswipt``): run a scenario and read its run
folder's results, and load a trained fleet to act on fleet-env observations.

```python
import multiswipt
res = multiswipt.run("scenarios/paper_uniform.yaml", {"train.steps": 20000})
res.fleet["return"], res.run_dir
fleet = multiswipt.load(res.run_dir)
env = fleet.env()
obs, _ = env.reset(seed=0)
actions = fleet.act(obs)                    # {agent: action}, deterministic by default
```

Errors are the CLI's one-line messages, raised as ``ScenarioError`` / ``UserError``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ScenarioLike = Any  # a YAML path, a Scenario, or a mapping of sections


def _scenario(scenario: ScenarioLike, overrides: Mapping[str, Any] | list[str] | None):
    from multiswipt.config import Scenario, apply_overrides, load_scenario, scenario_from_dict

    if isinstance(overrides, Mapping):
        # JSON is YAML, so each value reads back as the type it has here.
        overrides = [f"{k}={json.dumps(v)}" for k, v in overrides.items()]
    overrides = list(overrides or [])
    if isinstance(scenario, (str, os.PathLike)):
        return load_scenario(scenario, overrides)
    data = scenario.model_dump(mode="json") if isinstance(scenario, Scenario) else dict(scenario)
    return scenario_from_dict(apply_overrides(data, overrides), source="scenario")


@dataclass
class RunResults:
    """A run folder's results: ``metrics.json`` and accessors of its tables."""

    run_dir: Path
    metrics: dict[str, Any]

    @property
    def status(self) -> str:
        return str(self.metrics.get("status", "unknown"))

    @property
    def fleet(self) -> dict[str, Any] | None:
        """The trained policy's fleet-wide evaluation figures (means over the evaluation seeds)."""
        ev = self.metrics.get("eval")
        return None if not ev else ev["policy"]["fleet"]

    @property
    def baselines(self) -> dict[str, dict[str, Any]]:
        """Each baseline's fleet-wide figures on the same seeds."""
        ev = self.metrics.get("eval") or {"baselines": {}}
        return {name: r["fleet"] for name, r in ev["baselines"].items()}

    def table(self, name: str) -> list[dict[str, str]]:
        """Rows of one of the run folder's CSV files (``curves``, ``clusters``, ``losses``,
        ``evals``, ``partition``) as dicts of strings, as ``csv.DictReader`` reads them."""
        from multiswipt.orchestration.errors import UserError
        from multiswipt.orchestration.run.folder import read_csv

        path = self.run_dir / f"{name}.csv"
        if not path.exists():
            raise UserError(f"{path}: missing")
        return read_csv(path)


def run(
    scenario: ScenarioLike,
    overrides: Mapping[str, Any] | list[str] | None = None,
    *,
    out: str | os.PathLike[str] = "runs",
    backend: str = "local",
    plots: bool = True,
    quiet: bool = True,
) -> RunResults:
    """``multiswipt run``: partition, train, evaluate and report into a new run folder under
    ``out``; ``overrides`` are ``{"train.steps": 300}`` or ``["train.steps=300"]``."""
    from multiswipt.orchestration.run.folder import check_root
    from multiswipt.orchestration.run.plan import plan_run
    from multiswipt.orchestration.run.runner import start_run

    sc = _scenario(scenario, overrides)
    plan_run(sc)
    check_root(out)
    console = None
    if not quiet:
        from rich.console import Console

        console = Console(stderr=True)
    outcome = start_run(sc, out, backend=backend, quiet=quiet, console=console, plots=plots)
    return RunResults(outcome.run_dir, outcome.metrics)


def results(run_dir: str | os.PathLike[str]) -> RunResults:
    """The results of an existing run folder."""
    from multiswipt.orchestration.run.folder import open_run, read_json

    run_dir, _ = open_run(run_dir)
    return RunResults(run_dir, read_json(run_dir / "metrics.json"))


class Fleet:
    """A run folder's trained policies, acting on the fleet env's observations
    (``{agent: obs}``, as ``fleet.env().reset()`` and ``step()`` return them).

    A recurrent policy (SAC-SK) keeps each agent's recent observations: the first call after
    ``load`` or ``reset()`` starts an episode; call ``reset()`` when the env resets.
    """

    def __init__(self, run_dir: Path, torch_threads: int | None = None) -> None:
        from multiswipt.envs.fleet_v0 import FleetEnv
        from multiswipt.network import build_network
        from multiswipt.orchestration.errors import UserError
        from multiswipt.orchestration.jobs import make_jobs
        from multiswipt.orchestration.run.folder import latest_dir, open_run
        from multiswipt.orchestration.run.policies import load_policy_map, with_torch_threads

        self.run_dir, scenario = open_run(run_dir)
        self.scenario = with_torch_threads(scenario, torch_threads)
        if not self.scenario.agent.learned:
            raise UserError(
                f"{self.run_dir}: the run flew the heuristic "
                f"{self.scenario.agent.algorithm!r}; there is no trained policy to load"
            )
        self.network = build_network(self.scenario)
        env = FleetEnv(self.scenario, network=self.network)
        self.agents: list[str] = list(env.possible_agents)
        obs_space, act_space = (
            env.observation_space(self.agents[0]),
            env.action_space(self.agents[0]),
        )
        self._maps: dict[str, Any] = {}  # agent -> its policy map
        for job in make_jobs(self.scenario, self.run_dir, self.network):
            where = latest_dir(Path(job.ckpt_dir) / job.name)
            if where is None:
                raise UserError(f"{Path(job.ckpt_dir) / job.name}: missing checkpoint")
            ids = self.agents if job.clusters is None else [f"uav_{k}" for k in job.clusters]
            pm = load_policy_map(self.scenario, where, ids, obs_space, act_space)
            self._maps.update(dict.fromkeys(ids, pm))
        from multiswipt.orchestration.run.choice import read_choice, rule_clusters

        #: The agents ``eval.choice`` gave its rule (``choice.json``): they fly the rule's move.
        self.rule_agents = [
            f"uav_{k}" for k in rule_clusters(read_choice(self.run_dir, self.network.n_uavs)) or []
        ]
        self._env = None
        self._search = None  # (env core, samples) and the search bound to it, made on first use
        self.reset()

    def env(self, render_mode: str | None = None):
        """A fleet env of the run's scenario (the same partition) for these policies; the
        agents that fly a rule (``rule_agents``) read its state at every ``act``."""
        from multiswipt.envs.fleet_v0 import FleetEnv

        self._env = FleetEnv(self.scenario, render_mode=render_mode, network=self.network)
        return self._env

    def reset(self) -> None:
        """The next ``act`` starts an episode for every agent."""
        self._fresh = set(self.agents)

    def act(
        self, obs: Mapping[str, np.ndarray], deterministic: bool = True, search: int | None = None
    ) -> dict[str, np.ndarray]:
        """Actions ``{agent: (2,) float32}`` for the agents in ``obs``; ``deterministic=False``
        samples from the policy. A shared policy acts for every agent at once.

        ``search``: the policy with decision-time search over this many sampled futures a choice
        (``multiswipt.search``, labelled "+ search (samples arrivals)"; a rule-free pointer
        fleet), acting for every agent of the env that ``env()`` made, whose state it reads."""
        unknown = sorted(set(obs) - set(self.agents))
        if unknown:
            raise KeyError(f"unknown agents {unknown} (this fleet has {', '.join(self.agents)})")
        if search is not None:
            return self._searched(obs, search)
        out: dict[str, np.ndarray] = {}
        for pm in {id(m): m for m in self._maps.values()}.values():
            mine = [a for a in pm.agent_ids if a in obs]
            if not mine:
                continue
            if pm.sharing == "shared" and len(mine) < len(pm.agent_ids):
                raise KeyError(
                    f"a shared policy acts for every agent at once: give observations of "
                    f"{', '.join(pm.agent_ids)}"
                )
            starts = {a: a in self._fresh for a in mine}
            acts = pm.act(
                {a: obs[a] for a in mine}, deterministic=deterministic, episode_start=starts
            )
            out.update({a: np.asarray(acts[a], dtype=np.float32) for a in mine})
        self._fresh -= set(obs)
        if ruled := [a for a in self.rule_agents if a in obs]:
            out.update(self._rule_actions(ruled))
        return {a: out[a] for a in obs}

    def _searched(self, obs: Mapping[str, np.ndarray], samples: int) -> dict[str, np.ndarray]:
        """Each agent's choice of the policy with search, as its pointer action (one-hot)."""
        from multiswipt.search import PolicySearch, learned_scores

        if self._env is None or set(obs) != set(self.agents):
            raise RuntimeError(
                "the search reads the world and acts for every agent at once: act on the "
                "observations of every agent of the env that fleet.env() made"
            )
        core, maps = self._env.core, list({id(m): m for m in self._maps.values()}.values())
        if self._search is None or self._search[0] != (id(core), samples):
            scores = learned_scores(maps[0] if len(maps) == 1 else None)
            self._search = ((id(core), samples), PolicySearch(core, scores, samples=samples))
        search = self._search[1]
        starts = np.array([a in self._fresh for a in self.agents])
        search.act(np.stack([obs[a] for a in self.agents]), episode_start=starts)
        self._fresh -= set(obs)
        eye = np.eye(1 + core.world.width, dtype=np.float32)
        return {a: eye[c] for a, c in zip(self.agents, search.choices)}

    def _rule_actions(self, agents: list[str]) -> dict[str, np.ndarray]:
        """The actions that fly ``triage``'s move now, in the env ``env()`` made."""
        from multiswipt.envs.core import HOVER
        from multiswipt.heuristics import triage_targets

        if self._env is None:
            raise RuntimeError(
                f"{', '.join(agents)} fly triage (eval.choice), whose move reads the world: "
                "act on the observations of the env that fleet.env() made"
            )
        core = self._env.core
        target = triage_targets(core.world)
        actions, _ = core.action_for_goal(np.where(target >= 0, target, HOVER))
        row = {a: n for n, a in enumerate(self.agents)}
        return {a: np.asarray(actions[row[a]], dtype=np.float32) for a in agents}

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        """stable-baselines3's ``predict``: ``(actions, state)``. ``observation`` is the env's
        ``{agent: obs}`` (actions come back as a dict) or an ``(N, obs_dim)`` array in agent order
        (an ``(N, 2)`` array back); ``episode_start`` marks agents whose episode begins."""
        as_dict = isinstance(observation, Mapping)
        obs = dict(observation) if as_dict else dict(zip(self.agents, np.asarray(observation)))
        if episode_start is not None:
            starts = (
                episode_start
                if isinstance(episode_start, Mapping)
                else dict(zip(obs, np.broadcast_to(episode_start, (len(obs),))))
            )
            self._fresh |= {a for a, s in starts.items() if s}
        acts = self.act(obs, deterministic=deterministic)
        return (acts if as_dict else np.stack([acts[a] for a in obs])), state


def load(run_dir: str | os.PathLike[str], torch_threads: int | None = None) -> Fleet:
    """The trained fleet of a run folder (its latest checkpoints). Torch acts on the run's
    ``train.torch_threads`` threads (1 unless the run set more), or on ``torch_threads``."""
    return Fleet(Path(run_dir), torch_threads=torch_threads)
