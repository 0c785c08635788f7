"""Training seeds of one configuration together: one batched learner over K worlds.

K scenarios that differ only in ``train.seed`` (the seeds of a ``scale`` point or of a study
configuration) train as one batched learner (``agents``: a member per seed, or per seed and
cluster for independent policies) over K fleet envs stepped together, one act and one update for
all of them per slot. Each seed keeps its own learner seed, training episodes and evaluation, so
its numbers are those of its lone run up to float rounding (``docs/AGENTS.md``: batched members
match lone learners to 1e-5). Each seed ends as an ordinary run folder: the batch writes the
seed's checkpoints (its members, selected with their exact state) and then evaluates it as a
resumed run with nothing left to train, so ``evaluate``, plots and reports treat it like any run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from multiswipt.config import Scenario, scenario_to_yaml
from multiswipt.network import Network, build_network
from multiswipt.orchestration.jobs import Job
from multiswipt.orchestration.run.folder import (
    RunLock,
    atomic_write_text,
    create_unique_dir,
    run_name,
    write_json,
)
from multiswipt.orchestration.run.memory import check_memory
from multiswipt.orchestration.run.policies import check_agent, check_budget, learner_configs
from multiswipt.orchestration.run.training import Trainer, accumulate, finite
from multiswipt.orchestration.stop import STOP


def batchable(scenarios: list[Scenario]) -> bool:
    """Whether these scenarios can train as one batch: more than one, the same configuration
    but for ``train.seed``, an algorithm with batched members and one training job each."""
    from agents import supports_members

    if len(scenarios) < 2:
        return False
    first = scenarios[0]

    def key(sc: Scenario) -> dict[str, Any]:
        d = sc.model_dump(mode="json")
        d["train"].pop("seed")
        return d

    return (
        first.agent.learned
        and supports_members(first.agent.algorithm)
        and (first.agent.sharing == "shared" or first.train.jobs == 1)
        and all(key(sc) == key(first) for sc in scenarios[1:])
    )


#: A training callback: (job, steps done, the job's steps, last episode's return).
Progress = Callable[[str, int, int, float], None]


class SeedBatch:
    """K trainers (one job each) whose learners train as members of one batched learner."""

    def __init__(
        self,
        scenarios: list[Scenario],
        network: Network,
        jobs: list[Job],
        progress: Progress | list[Progress | None] | None = None,
    ) -> None:
        """``progress``: one training callback for every seed, or one per seed."""
        from agents import make_learner
        from agents.config import config_to_dict

        each = progress if isinstance(progress, list) else [progress] * len(scenarios)
        self.trainers = [
            Trainer(sc, network, job, progress=cb)
            for sc, job, cb in zip(scenarios, jobs, each, strict=True)
        ]
        lone = [t.pm.learner_for(t.agents[0]) for t in self.trainers]
        first = lone[0]
        self.per_seed = first.members  # members of each seed: 1 (shared) or one per cluster
        self.learner = make_learner(
            first.algo,
            first.observation_space,
            first.action_space,
            num_envs=first.num_envs,
            profile=first.profile,
            overrides=config_to_dict(first.config),
            members=len(lone) * self.per_seed,
            seeds=[s for lr in lone for s in lr.seeds],
        )
        self.horizon = self.trainers[0].horizon

    def _members(self, k: int) -> list[int]:
        return list(range(k * self.per_seed, (k + 1) * self.per_seed))

    def _episode(self) -> tuple[bool, str]:
        trainers, learner = self.trainers, self.learner
        obs = [t.reset_episode() for t in trainers]
        sums: list[dict[str, float]] = [{} for _ in trainers]
        counts: list[dict[str, int]] = [{} for _ in trainers]
        start = True
        for _ in range(self.horizon):
            rows = np.concatenate([t.pm.stack_obs(o) for t, o in zip(trainers, obs)])
            actions = learner.act(
                rows, deterministic=False, episode_start=np.full(len(rows), start)
            )
            start = False
            steps = []
            for k, t in enumerate(trainers):
                part = actions[k * len(t.agents) : (k + 1) * len(t.agents)]
                steps.append(t.env.step(dict(zip(t.agents, part, strict=True))))
            nxt = [s[0] for s in steps]
            learner.observe(
                rows,
                actions,
                np.concatenate([t.pm.stack(s[1], "rewards") for t, s in zip(trainers, steps)]),
                np.concatenate([t.pm.stack_obs(o) for t, o in zip(trainers, nxt)]),
                np.concatenate([t.pm.stack(s[2], "terminations") for t, s in zip(trainers, steps)]),
                np.concatenate([t.pm.stack(s[3], "truncations") for t, s in zip(trainers, steps)]),
            )
            losses = learner.update()
            if losses:
                ok, why = finite(losses)
                if not ok:
                    return False, why
                for k, t in enumerate(trainers):
                    accumulate(sums[k], counts[k], self._seed_losses(losses, k, t.agents))
            obs = nxt
        for t, s, c in zip(trainers, sums, counts, strict=True):
            t.record_episode(s, c)
        return True, ""

    def _seed_losses(self, losses: dict[str, float], k: int, agents: list[str]) -> dict[str, float]:
        """Seed k's losses with the keys its lone policy map would report."""
        out = {}
        for i, m in enumerate(self._members(k)):
            prefix = f"{m}/"
            for key, value in losses.items():
                if key.startswith(prefix):
                    rest = key[len(prefix) :]
                    out[rest if self.per_seed == 1 else f"{agents[i]}/{rest}"] = value
        return out

    def run(self) -> list[Any]:
        """Train every seed to its budget (or to a stop); each trainer's result."""
        STOP.deferring = True  # a signal finishes the episode under way and checkpoints
        try:
            return self._run()
        finally:
            STOP.deferring = False

    def _run(self) -> list[Any]:
        t0 = time.perf_counter()
        trainers = self.trainers
        while trainers[0].result.episodes < trainers[0].n_episodes:
            marks = [(len(t.result.curves), len(t.result.losses)) for t in trainers]
            ok, why = self._episode()
            wall = time.perf_counter() - t0
            for t in trainers:
                t.result.wall_s = wall  # the batch's wall time: every seed trained in it
            if not ok:
                for t in trainers:
                    t.fail(why)
                return [t.result for t in trainers]
            stopped = False
            for k, (t, mark) in enumerate(zip(trainers, marks, strict=True)):
                if t.policy_due():
                    t.pm.set_learner(self.learner.select(self._members(k)))
                stopped |= t.after_episode(mark)
            if stopped:
                return [t.result for t in trainers]
        return [t.finish() for t in trainers]


def run_seed_batch(
    scenarios: list[Scenario],
    out_root: str | Path | list[str | Path],
    *,
    quiet: bool = True,
    console=None,
    plots: bool = True,
    progress: Callable[[str, int, int, float], None] | None = None,
) -> list[Any]:
    """Train ``scenarios`` (seeds of one configuration) as one batch when ``batchable``, else
    one after another, and evaluate each as its own run folder (in ``out_root``, or in
    ``out_root[i]`` for seed i when it is a list); the run outcomes, in order."""
    from multiswipt import __version__
    from multiswipt.orchestration.jobs import episodes_for, make_jobs
    from multiswipt.orchestration.run.log import RunLog, TrainProgress
    from multiswipt.orchestration.run.runner import resume_run, start_run

    roots = list(out_root) if isinstance(out_root, list) else [out_root] * len(scenarios)
    if not batchable(scenarios):
        return [
            start_run(sc, root, quiet=quiet, console=console, plots=plots)
            for sc, root in zip(scenarios, roots, strict=True)
        ]
    for sc in scenarios:
        check_agent(sc)
        check_budget(sc, sc.fleet.n_uavs)
    # the seeds train in this one process: all of them must fit at once
    check_memory(scenarios[0], learner_configs(scenarios[0]), copies=len(scenarios))
    network = build_network(scenarios[0])
    run_dirs, jobs, locks, logs, bars = [], [], [], [], []
    try:
        for sc, root in zip(scenarios, roots, strict=True):
            run_dir = create_unique_dir(root, run_name(sc))
            locks.append(RunLock(run_dir))
            atomic_write_text(run_dir / "scenario.yaml", scenario_to_yaml(sc))
            write_json(
                run_dir / "run.json",
                {
                    "scenario": sc.name,
                    "algorithm": sc.agent.algorithm,
                    "sharing": sc.agent.sharing,
                    "status": "running",
                    "seed_batch": len(scenarios),
                },
            )
            run_dirs.append(run_dir)
            (job,) = make_jobs(sc, run_dir, network)
            jobs.append(job)
            # the batch's progress goes to each seed's run.log, as a lone run's does
            logs.append(RunLog(run_dir / "run.log"))
            logs[-1].line(
                f"multiswipt {__version__}: run: {sc.name} ({sc.agent.algorithm}, "
                f"{sc.agent.sharing}, train.seed {sc.train.seed}) in a batch of "
                f"{len(scenarios)} seeds, in {run_dir}"
            )
            horizon = sc.physics.horizon_slots
            bars.append(
                TrainProgress(
                    episodes_for(sc.train.steps, horizon) * horizon,
                    1,
                    horizon,
                    quiet=True,
                    log=logs[-1],
                )
            )
        callbacks = [_both(bar, progress) for bar in bars]
        results = SeedBatch(scenarios, network, jobs, progress=callbacks).run()
    finally:
        for bar, log in zip(bars, logs, strict=True):
            bar.stop()
            log.close()
        for lock in locks:  # each seed is then evaluated (or resumed) as a run of its own
            lock.release()
    if STOP or any(r.status != "done" for r in results):
        # the seeds keep their checkpoints; ``run --resume`` continues each one alone
        return [
            resume_run(d, quiet=quiet, console=console, plots=plots)
            if r.status == "done"
            else _unfinished(d, r)
            for d, r in zip(run_dirs, results, strict=True)
        ]
    return [resume_run(d, quiet=quiet, console=console, plots=plots) for d in run_dirs]


def _both(first: Progress, second: Progress | None) -> Progress:
    if second is None:
        return first

    def call(job: str, steps: int, total: int, ret: float) -> None:
        first(job, steps, total, ret)
        second(job, steps, total, ret)

    return call


def _unfinished(run_dir: Path, result: Any) -> Any:
    from multiswipt.orchestration.run.runner import EXIT_FAILED, EXIT_INTERRUPTED, RunOutcome

    status = result.status
    write_json(
        run_dir / "run.json",
        {
            "status": status,
            "reason": result.message,
            "messages": [result.message],
            "seed_batch": True,
        },
    )
    code = EXIT_INTERRUPTED if status == "interrupted" else EXIT_FAILED
    return RunOutcome(run_dir, status, code, {"status": status}, [result.message], {})
