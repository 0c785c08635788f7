"""Training seeds of one configuration together: one batched learner over K worlds.

K scenarios that differ only in ``train.seed`` (the seeds of a ``scale`` point or of a study
configuration) train as one batched learner (``agents``: a member per seed, or per seed and
cluster for independent policies) over K fleet envs stepped together, one act and one update for
all of them per slot. Each seed keeps its own learner seed, training episodes and evaluation, so
its numbers are those of its lone run up to float rounding (``docs/AGENTS.md``: batched members
match lone learners to 1e-5). Each seed ends as an ordinary run folder: the batch writes the
seed's checkpoints (its members, selected with their exact state) and then evaluates it as a
resumed run with nothing left to train, so ``evaluate``, plots and reports treat it like any run.

A stopped batch leaves each seed's checkpoint at the same episode; ``resume_seed_batch`` joins
them again (``OffPolicyLearner.join``, the inverse of ``select``) and the batch trains on as it
would have, unstopped.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from multiswipt.config import Scenario, scenario_to_yaml
from multiswipt.network import Network, build_network
from multiswipt.orchestration.errors import UserError
from multiswipt.orchestration.jobs import Job
from multiswipt.orchestration.run.folder import (
    RunLock,
    atomic_write_text,
    create_unique_dir,
    run_name,
    write_json,
)
from multiswipt.orchestration.run.plan import plan_run
from multiswipt.orchestration.run.training import Trainer, accumulate, play_training_episode
from multiswipt.orchestration.stop import STOP, StopFlag

if TYPE_CHECKING:
    from multiswipt.orchestration.run.log import TrainProgress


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
        resume: bool = False,
    ) -> None:
        """``progress``: one training callback for every seed, or one per seed. ``resume``:
        every seed continues from its checkpoint, and all must stand at the same episode."""
        from agents import make_learner
        from agents.config import config_to_dict

        each = progress if isinstance(progress, list) else [progress] * len(scenarios)
        # read once per episode, so that every seed stops (and checkpoints) after the same one
        self.stop = StopFlag()
        self.trainers = [
            Trainer(sc, network, job, progress=cb, stop=self.stop)
            for sc, job, cb in zip(scenarios, jobs, each, strict=True)
        ]
        if resume:
            for t in self.trainers:
                if not t.try_resume():
                    raise UserError(f"{t.job.ckpt_dir}: no checkpoint to resume the batch from")
            if len({t.result.episodes for t in self.trainers}) > 1:
                raise UserError("a seed batch resumes only seeds stopped at the same episode")
        lone = [t.pm.learner_for(t.agents[0]) for t in self.trainers]
        first = lone[0]
        self.per_seed = first.members  # members of each seed: 1 (shared) or one per cluster
        self.horizon = self.trainers[0].horizon
        if resume:
            self.learner = type(first).join(lone)
        else:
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
        # STOP itself: the batch's own flag is read once per episode, a long update asks now
        self.learner.interrupt = lambda: bool(STOP)
        tells = [lr.long_work_progress for lr in lone]  # each seed's progress line
        self.learner.long_work_progress = lambda done, total: [f(done, total) for f in tells]

    def _members(self, k: int) -> list[int]:
        return list(range(k * self.per_seed, (k + 1) * self.per_seed))

    def _episode(self) -> tuple[bool, str]:
        steps = _BatchSteps(self)
        ok, why = play_training_episode(steps, self.horizon)
        if ok:
            for t, sums, counts in zip(self.trainers, steps.sums, steps.counts, strict=True):
                t.record_episode(sums, counts)
        return ok, why

    def seed_losses(self, losses: dict[str, float], k: int, agents: list[str]) -> dict[str, float]:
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
        trainers = self.trainers
        before = [t.result.wall_s for t in trainers]  # a resumed seed's wall time so far
        t0 = time.perf_counter()
        self._demonstrations()
        while trainers[0].result.episodes < trainers[0].n_episodes:
            marks = [(len(t.result.curves), len(t.result.losses)) for t in trainers]
            ok, why = self._episode()
            self.stop.signum = STOP.signum
            wall = time.perf_counter() - t0
            for t, b in zip(trainers, before, strict=True):
                t.result.wall_s = b + wall  # the batch's wall time: every seed trained in it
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

    def _demonstrations(self) -> None:
        """Each seed's demonstrations (played on its own env) as the batched learner's, seed k's
        on its rows as in training."""
        parts = []
        for t in self.trainers:
            steps = t.demonstration_steps()
            if steps is None:
                return
            parts.append(next(iter(t.pm.transition_arrays(steps).values())))
        arrays = [np.concatenate(column, axis=1) for column in zip(*parts, strict=True)]
        self.learner.set_demonstrations(*arrays)


class _BatchSteps:
    """``EpisodeSteps`` of a seed batch: the K envs' observations stacked into the rows of one
    batched learner (seed k's UAVs are rows ``k * n .. (k + 1) * n``); each seed's loss sums."""

    def __init__(self, batch: SeedBatch) -> None:
        self.batch = batch
        self.trainers = batch.trainers
        self.sums: list[dict[str, float]] = [{} for _ in self.trainers]
        self.counts: list[dict[str, int]] = [{} for _ in self.trainers]
        self.rows = np.zeros((0,))

    def reset(self) -> list[dict]:
        return [t.reset_episode() for t in self.trainers]

    def act(self, obs: list[dict], start: bool) -> np.ndarray:
        self.rows = np.concatenate([t.pm.stack_obs(o) for t, o in zip(self.trainers, obs)])
        return self.batch.learner.act(
            self.rows, deterministic=False, episode_start=np.full(len(self.rows), start)
        )

    def step_and_observe(self, obs: list[dict], actions: np.ndarray) -> list[dict]:
        trainers = self.trainers
        steps = []
        for k, t in enumerate(trainers):
            part = actions[k * len(t.agents) : (k + 1) * len(t.agents)]
            steps.append(t.env.step(dict(zip(t.agents, part, strict=True))))
        nxt = [s[0] for s in steps]

        def stacked(i: int, key: str) -> np.ndarray:
            return np.concatenate([t.pm.stack(s[i], key) for t, s in zip(trainers, steps)])

        self.batch.learner.observe(
            self.rows,
            actions,
            stacked(1, "rewards"),
            np.concatenate([t.pm.stack_obs(o) for t, o in zip(trainers, nxt)]),
            stacked(2, "terminations"),
            stacked(3, "truncations"),
        )
        return nxt

    def update(self) -> dict[str, float]:
        return self.batch.learner.update()

    def add_losses(self, losses: dict[str, float]) -> None:
        for k, t in enumerate(self.trainers):
            accumulate(self.sums[k], self.counts[k], self.batch.seed_losses(losses, k, t.agents))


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
    from multiswipt.orchestration.run.runner import start_run

    roots = list(out_root) if isinstance(out_root, list) else [out_root] * len(scenarios)
    if not batchable(scenarios):
        return [
            start_run(sc, root, quiet=quiet, console=console, plots=plots)
            for sc, root in zip(scenarios, roots, strict=True)
        ]
    # the seeds differ only in train.seed and train in this one process: all must fit at once
    plan_run(scenarios[0], copies=len(scenarios))
    network = build_network(scenarios[0])
    folders: list[_SeedFolder] = []
    try:
        for sc, root in zip(scenarios, roots, strict=True):
            folders.append(_SeedFolder.open(sc, root, network, len(scenarios)))
    except BaseException:
        for f in folders:
            f.close()
        raise
    return _train_and_evaluate(scenarios, network, folders, False, quiet, console, plots, progress)


def resume_seed_batch(
    run_dirs: list[Path],
    *,
    quiet: bool = True,
    console=None,
    plots: bool = True,
    progress: Progress | None = None,
) -> list[Any]:
    """Continue the unfinished runs ``run_dirs`` (seeds of one configuration, each stopped at
    the same checkpoint episode: a stopped batch) as one batch again, then evaluate each as its
    own run folder; the run outcomes, in order. Runs that cannot batch resume one by one."""
    from multiswipt.orchestration.run.folder import open_run
    from multiswipt.orchestration.run.runner import resume_run

    scenarios = [open_run(d)[1] for d in run_dirs]
    episodes = {checkpoint_episodes(d) for d in run_dirs}
    if not batchable(scenarios) or len(episodes) > 1 or None in episodes:
        return [resume_run(d, quiet=quiet, console=console, plots=plots) for d in run_dirs]
    plan_run(scenarios[0], copies=len(scenarios))
    network = build_network(scenarios[0])
    folders: list[_SeedFolder] = []
    try:
        for sc, d in zip(scenarios, run_dirs, strict=True):
            folders.append(_SeedFolder.reopen(sc, Path(d), network, len(scenarios)))
    except BaseException:
        for f in folders:
            f.close()
        raise
    return _train_and_evaluate(scenarios, network, folders, True, quiet, console, plots, progress)


def checkpoint_episodes(run_dir: Path) -> int | None:
    """The episode a one-job run's latest checkpoint stands at (None: no checkpoint)."""
    from multiswipt.orchestration.run.folder import latest_dir, read_json

    jobs = Path(run_dir) / "checkpoints"
    found = [p for p in jobs.iterdir() if p.is_dir()] if jobs.is_dir() else []
    finals = {jobs / p.name.partition(".")[0] for p in found}  # fleet, fleet.old, fleet.tmp
    if len(finals) != 1:
        return None
    where = latest_dir(finals.pop())
    if where is None or not (where / "trainer.json").is_file():
        return None
    try:
        episodes = read_json(where / "trainer.json").get("episodes")
    except (UserError, AttributeError):
        return None
    return episodes if isinstance(episodes, int) else None


def _train_and_evaluate(
    scenarios: list[Scenario],
    network: Network,
    folders: list[_SeedFolder],
    resume: bool,
    quiet: bool,
    console,
    plots: bool,
    progress: Progress | None,
) -> list[Any]:
    """Train the seeds in ``folders`` as one batch, then evaluate each as its own run."""
    from multiswipt.orchestration.run.runner import resume_run

    try:
        callbacks = [_both(f.bar, progress) for f in folders]
        jobs = [f.job for f in folders]
        results = SeedBatch(scenarios, network, jobs, callbacks, resume=resume).run()
    finally:
        for f in folders:  # each seed is then evaluated (or resumed) as a run of its own
            f.close()
    run_dirs = [f.run_dir for f in folders]
    if STOP or any(r.status != "done" for r in results):
        # the seeds keep their checkpoints, at one episode: ``resume_seed_batch`` joins them
        return [
            resume_run(d, quiet=quiet, console=console, plots=plots)
            if r.status == "done"
            else _unfinished(d, r)
            for d, r in zip(run_dirs, results, strict=True)
        ]
    return [resume_run(d, quiet=quiet, console=console, plots=plots) for d in run_dirs]


@dataclass
class _SeedFolder:
    """A seed's run folder while its batch trains: locked, its ``run.json`` saying "running",
    its job, and its ``run.log`` with the progress a lone run's would have."""

    run_dir: Path
    lock: RunLock
    job: Job
    log: Any
    bar: Any

    @classmethod
    def open(cls, sc: Scenario, root: str | Path, network: Network, batch: int) -> _SeedFolder:
        """A new run folder for seed ``sc`` of a batch of ``batch``."""
        from multiswipt import __version__

        run_dir = create_unique_dir(root, run_name(sc))
        a = sc.agent
        return cls._start(
            sc,
            run_dir,
            network,
            batch,
            lambda: atomic_write_text(run_dir / "scenario.yaml", scenario_to_yaml(sc)),
            f"multiswipt {__version__}: run: {sc.name} ({a.algorithm}, {a.sharing}, "
            f"train.seed {sc.train.seed}) in a batch of {batch} seeds, in {run_dir}",
        )

    @classmethod
    def reopen(cls, sc: Scenario, run_dir: Path, network: Network, batch: int) -> _SeedFolder:
        """An unfinished seed's folder, locked and cleaned, to train on in a batch."""
        from multiswipt.orchestration.run.folder import clean_temporaries, read_json
        from multiswipt.orchestration.run.runner import refuse_packed

        refuse_packed(run_dir)

        def prepare() -> None:
            info = read_json(run_dir / "run.json")
            if isinstance(info, dict) and info.get("status") == "done":
                raise UserError(f"{run_dir}: the run is already complete")
            clean_temporaries(run_dir)

        return cls._start(
            sc,
            run_dir,
            network,
            batch,
            prepare,
            f"resumed in a batch of {batch} seeds, from its last checkpoint",
        )

    @classmethod
    def _start(
        cls,
        sc: Scenario,
        run_dir: Path,
        network: Network,
        batch: int,
        prepare: Callable[[], None],
        first_line: str,
    ) -> _SeedFolder:
        """Lock ``run_dir``, ``prepare`` it, mark it "running" in a batch, open its job and log
        (whose first line is ``first_line``); the lock is released if any of it fails."""
        from multiswipt.orchestration.jobs import episodes_for, make_jobs
        from multiswipt.orchestration.run.log import RunLog, TrainProgress

        lock = RunLock(run_dir)
        try:
            prepare()
            a = sc.agent
            write_json(
                run_dir / "run.json",
                {
                    "scenario": sc.name,
                    "algorithm": a.algorithm,
                    "sharing": a.sharing,
                    "status": "running",
                    "seed_batch": batch,
                },
            )
            (job,) = make_jobs(sc, run_dir, network)
            log = RunLog(run_dir / "run.log")
        except BaseException:
            lock.release()
            raise
        log.line(first_line)
        horizon = sc.physics.horizon_slots
        steps = episodes_for(sc.train.steps, horizon) * horizon
        bar = TrainProgress(steps, 1, horizon, quiet=True, log=log)
        return cls(run_dir, lock, job, log, bar)

    def close(self) -> None:
        self.bar.stop()
        self.log.close()
        self.lock.release()


def _both(first: TrainProgress, second: Progress | None) -> Progress:
    return first if second is None else _Both(first, second)


class _Both:
    """A seed's own progress (its run log) and the caller's, as one training callback."""

    def __init__(self, first: TrainProgress, second: Progress) -> None:
        self.first, self.second = first, second

    def __call__(self, job: str, steps: int, total: int, ret: float) -> None:
        self.first(job, steps, total, ret)
        self.second(job, steps, total, ret)

    def cloning_for(self, job: str) -> Callable[[int, int], None]:
        return self.first.cloning_for(job)  # the caller's callback knows episodes only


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
