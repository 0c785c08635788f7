"""The training loop: one job = one policy map trained over one FleetEnv (the whole fleet, or one
cluster simulated alone), in whole episodes of T slots.

* Episode ``e`` of a job is reset with ``episode_seed(train.seed, e)``, or with
  ``train.reset_seed`` every time when it is set (the paper's reset: the same episode each time);
  cluster streams are keyed by the cluster id, so cluster k sees the same episodes alone and
  inside the fleet.
* Checkpoints are taken at episode boundaries: the policy map with its replay buffers, the
  episode counter and the curves so far. Nothing else is needed to continue exactly.
* ``STOP`` is a flag set by SIGINT/SIGTERM and checked every step; the job finishes the episode
  under way (at most T steps), writes a checkpoint and returns ``interrupted``.
* A non-finite loss stops the job without writing a checkpoint, so the last good one stays.
"""

from __future__ import annotations

import math
import os
import random
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from multiswipt.config import Scenario
from multiswipt.metrics import FIGURES
from multiswipt.network import Network
from multiswipt.orchestration.errors import UserError, cause
from multiswipt.orchestration.files import replace_dir
from multiswipt.orchestration.jobs import (
    Job,
    JobResult,
    RowsCallback,
    episode_seed,
    episodes_for,
    interval_episodes,
)
from multiswipt.orchestration.run.folder import latest_dir, write_json
from multiswipt.orchestration.run.state import read_trainer_state, write_trainer_state
from multiswipt.orchestration.stop import STOP, StopFlag
from multiswipt.orchestration.storage import MIRROR, Storage

#: Per-episode figures written to curves.csv (return, every reward term, batteries, fairness).
CURVE_FIGURES = (
    "return",
    *[f for f in FIGURES if f.startswith("reward_")],
    "mean_energy_uj",
    "final_energy_uj",
    "jain",
    "final_jain",
    "energy_total_j",
    "served_slots",
    "out_of_bound_slots",
    "tasks_dropped",
)


def _seed_globals(seed: int) -> None:
    import torch

    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def _global_rng_state() -> dict[str, Any]:
    import torch

    return {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": torch.get_rng_state(),
    }


def _set_global_rng_state(state: dict[str, Any]) -> None:
    import torch

    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])


def accumulate(sums: dict[str, float], counts: dict[str, int], losses: dict[str, float]) -> None:
    """Add an update's losses to an episode's running sums."""
    for k, v in losses.items():
        sums[k] = sums.get(k, 0.0) + v
        counts[k] = counts.get(k, 0) + 1


def finite(losses: dict[str, float]) -> tuple[bool, str]:
    for k, v in losses.items():
        if not math.isfinite(v):
            return False, f"{k} = {v}"
    return True, ""


class EpisodeSteps(Protocol):
    """What a training episode steps, slot by slot: a lone trainer's policy map over its env
    (``LoneSteps``), or a seed batch's one batched learner over K envs."""

    def reset(self) -> Any: ...

    def act(self, obs: Any, start: bool) -> Any: ...

    def step_and_observe(self, obs: Any, actions: Any) -> Any: ...

    def update(self) -> dict[str, float]: ...

    def add_losses(self, losses: dict[str, float]) -> None: ...


def play_training_episode(steps: EpisodeSteps, horizon: int) -> tuple[bool, str]:
    """One training episode of ``horizon`` slots: act, step the env and store the transition,
    then update, at every slot; ``(False, why)`` at the first non-finite loss."""
    MIRROR.flush()  # the last boundary's checkpoints (every seed's, in a batch) to --storage
    obs = steps.reset()
    for t in range(horizon):
        actions = steps.act(obs, start=t == 0)
        next_obs = steps.step_and_observe(obs, actions)
        losses = steps.update()
        if losses:
            ok, why = finite(losses)
            if not ok:
                return False, why
            steps.add_losses(losses)
        obs = next_obs
    return True, ""


class LoneSteps:
    """``EpisodeSteps`` of one trainer: its policy map acting on its env's observation dicts; the
    episode's loss sums and counts."""

    def __init__(self, trainer: Trainer) -> None:
        self.trainer = trainer
        self.sums: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def reset(self) -> dict:
        return self.trainer.reset_episode()

    def act(self, obs: dict, start: bool) -> dict:
        return self.trainer.pm.act(obs, deterministic=False, episode_start=start)

    def step_and_observe(self, obs: dict, actions: dict) -> dict:
        next_obs, rewards, terms, truncs, _ = self.trainer.env.step(actions)
        self.trainer.pm.observe(obs, actions, rewards, next_obs, terms, truncs)
        return next_obs

    def update(self) -> dict[str, float]:
        return self.trainer.pm.update()

    def add_losses(self, losses: dict[str, float]) -> None:
        accumulate(self.sums, self.counts, losses)


class Trainer:
    """Runs one job to the end (or to a stop), checkpointing at episode boundaries."""

    def __init__(
        self,
        scenario: Scenario,
        network: Network,
        job: Job,
        progress: Callable[[str, int, int, float], None] | None = None,
        stop: StopFlag | None = None,
        tb_dir: str | None = None,
        on_rows: RowsCallback | None = None,
    ) -> None:
        from multiswipt.envs.fleet_v0 import FleetEnv
        from multiswipt.orchestration.run.policies import make_policy_map, use_torch_threads

        use_torch_threads(scenario)
        _seed_globals(job.seed)
        self.scenario = scenario
        self.network = network
        self.job = job
        self.progress = progress
        self.on_rows = on_rows
        self.stop = STOP if stop is None else stop
        clusters = None if job.clusters is None else np.asarray(job.clusters, dtype=np.int64)
        self.env = FleetEnv(scenario, network=network, clusters=clusters)
        self.agents = list(self.env.possible_agents)
        self.pm = make_policy_map(
            scenario,
            self.agents,
            self.env.observation_space(self.agents[0]),
            self.env.action_space(self.agents[0]),
            seed=job.seed,
        )
        tell = getattr(progress, "cloning_for", None)  # a progress line while it clones
        self.pm.set_interrupt(lambda: bool(self.stop), tell and tell(job.name))  # a signal too
        self.horizon = scenario.physics.horizon_slots
        self.n_episodes = episodes_for(scenario.train.steps, self.horizon)
        self.ckpt_every = interval_episodes(scenario.train.checkpoint_interval, self.horizon)
        self.eval_every = interval_episodes(scenario.train.eval_interval, self.horizon)
        self.result = JobResult(job.name, job.clusters)
        self.tb = _tensorboard(tb_dir, job.name) if tb_dir else None

    # -- checkpoints -----------------------------------------------------------------------
    @property
    def ckpt_path(self) -> Path | None:
        return None if self.job.ckpt_dir is None else Path(self.job.ckpt_dir) / self.job.name

    def save_checkpoint(self) -> None:
        final = self.ckpt_path
        if final is None:
            return
        tmp = final.with_name(final.name + ".tmp")
        if tmp.exists():
            import shutil

            shutil.rmtree(tmp)
        try:
            tmp.mkdir(parents=True)
            self.pm.save(tmp, include_buffer=True)
            r = self.result
            state = {
                "episodes": r.episodes,
                "steps": r.steps,
                "wall_s": r.wall_s,
                "curves": r.curves,
                "losses": r.losses,
                "evals": r.evals,
                "rng": _global_rng_state(),
            }
            write_trainer_state(tmp, state)
            write_json(
                tmp / "trainer.json",
                {
                    "job": self.job.name,
                    "clusters": self.job.clusters,
                    "episodes": r.episodes,
                    "steps": r.steps,
                    "of_episodes": self.n_episodes,
                },
            )
            replace_dir(tmp, final)
            MIRROR.changed()
        except (OSError, UserError) as err:
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)  # the last complete checkpoint stays as it was
            why = err.strerror if isinstance(err, OSError) and err.strerror else err
            raise UserError(f"{final}: cannot write the checkpoint ({why})") from None

    def try_resume(self) -> bool:
        """Continue from this job's checkpoint if there is one; True when one was loaded."""
        final = self.ckpt_path
        where = None if final is None else latest_dir(final)
        if where is None:
            return False
        state = read_trainer_state(where)
        from multiswipt.orchestration.run.policies import missing_buffers, restore_policy_map

        lost = missing_buffers(self.pm, where)
        restore_policy_map(self.pm, where, need_buffers=not self.job.without_buffer)
        if lost:
            self.result.message = (
                f"{self.job.name}: resumed without its replay buffer, so the result "
                "is no longer the one an uninterrupted run gives"
            )
        try:
            _set_global_rng_state(state["rng"])
        except (TypeError, ValueError, RuntimeError) as err:
            raise UserError(f"{where}: corrupt trainer state (rng): {cause(err)}") from err
        r = self.result
        r.episodes, r.steps, r.wall_s = state["episodes"], state["steps"], state["wall_s"]
        r.curves, r.losses, r.evals = state["curves"], state["losses"], state["evals"]
        return True

    # -- the loop --------------------------------------------------------------------------
    def demonstration_steps(self) -> list[tuple] | None:
        """The scenario's demonstrations played on this trainer's env, again on a resume (None:
        none, or nothing left to train)."""
        from multiswipt.demonstrations import scenario_demonstrations
        from multiswipt.orchestration.run.policies import search_teacher

        done, stop = self.result.episodes >= self.n_episodes, lambda: bool(STOP or self.stop)
        teacher = None if done else search_teacher(self.scenario, self.env.core.network)
        return None if done else scenario_demonstrations(self.scenario, self.env, stop, teacher)

    def run(self) -> JobResult:
        r = self.result
        t0 = time.perf_counter() - r.wall_s
        steps = self.demonstration_steps()
        if steps is not None:
            self.pm.set_demonstrations(steps)
        if self.on_rows is not None and r.curves:
            self.on_rows(self.job.name, r.curves, r.losses)  # the rows of a resumed checkpoint
        while r.episodes < self.n_episodes:
            n_rows = (len(r.curves), len(r.losses))
            ok, why = self._episode()
            r.wall_s = time.perf_counter() - t0
            if not ok:
                self.fail(why)
                return r
            if self.after_episode(n_rows):
                return r
        return self.finish()

    def fail(self, why: str) -> None:
        r = self.result
        r.status = "failed"
        r.message = (
            f"{self.job.name}: non-finite loss ({why}) in episode {r.episodes + 1}; "
            f"stopped, {self._kept()}"
        )

    def finish(self) -> JobResult:
        self.result.status = "done"
        if self.tb is not None:
            self.tb.close()
        return self.result

    def _due(self, episodes: int) -> tuple[bool, bool]:
        """Whether ending episode ``episodes`` (counted from 1) brings an evaluation, and a
        checkpoint."""
        evaluate = bool(self.eval_every and episodes % self.eval_every == 0)
        checkpoint = bool(
            episodes >= self.n_episodes
            or self.stop
            or (self.ckpt_every and episodes % self.ckpt_every == 0)
        )
        return evaluate, checkpoint

    def policy_due(self) -> bool:
        """Whether the episode under way ends with an evaluation or a checkpoint (so the
        policy map must hold the current policy then)."""
        return any(self._due(self.result.episodes + 1))

    def after_episode(self, n_rows: tuple[int, int]) -> bool:
        """The bookkeeping of a finished episode (counters, evaluation, rows, progress,
        checkpoint); True when a stop signal ends the job here, as ``interrupted``."""
        r = self.result
        r.episodes += 1
        r.steps += self.horizon
        evaluate, checkpoint = self._due(r.episodes)
        if evaluate:
            self._evaluate()
        if self.on_rows is not None:
            self.on_rows(self.job.name, r.curves[n_rows[0] :], r.losses[n_rows[1] :])
        if self.progress is not None:
            self.progress(
                self.job.name, r.steps, self.n_episodes * self.horizon, r.curves[-1]["return"]
            )
        if checkpoint:
            self.save_checkpoint()
        if self.stop and r.episodes < self.n_episodes:
            r.status = "interrupted"
            r.message = f"{self.job.name}: stopped by signal after episode {r.episodes}"
            return True
        return False

    def reset_episode(self) -> dict:
        """Reset the env for the next training episode (the paper's fixed seed, or a fresh one)."""
        tr = self.scenario.train
        seed = (
            tr.reset_seed
            if tr.reset_seed is not None
            else episode_seed(tr.seed, self.result.episodes)
        )
        return self.env.reset(seed=seed)[0]

    def _kept(self) -> str:
        """What a stop leaves on disk, said as it is."""
        final = self.ckpt_path
        where = None if final is None else latest_dir(final)
        if where is None:
            return "no checkpoint was written"
        try:
            episodes = read_trainer_state(where)["episodes"]
        except UserError:
            return f"the checkpoint in {where} is kept"
        return f"the checkpoint after episode {episodes} is kept"

    def _episode(self) -> tuple[bool, str]:
        steps = LoneSteps(self)
        ok, why = play_training_episode(steps, self.horizon)
        if ok:
            self.record_episode(steps.sums, steps.counts)
        return ok, why

    def record_episode(self, sums: dict[str, float], counts: dict[str, int]) -> None:
        """Curves (per cluster) and mean losses of the episode just played, and TensorBoard."""
        env = self.env
        ep = self.result.episodes
        per = env.core.metrics.clusters()
        for n, c in enumerate(env.core.cluster_ids.tolist()):
            row = {"episode": ep + 1, "step": (ep + 1) * self.horizon, "cluster": c}
            row.update({k: float(per[k][n]) for k in CURVE_FIGURES})
            self.result.curves.append(row)
        if sums:
            row = {"episode": ep + 1, "job": self.job.name}
            row.update({k: sums[k] / counts[k] for k in sums})
            self.result.losses.append(row)
        if self.tb is not None:
            step = (ep + 1) * self.horizon
            fleet = env.core.metrics.fleet()
            self.tb.add_scalar("charts/episodic_return", fleet["return"], step)
            self.tb.add_scalar("charts/mean_energy_uj", fleet["mean_energy_uj"], step)
            for k in sums:
                self.tb.add_scalar(k, sums[k] / counts[k], step)

    def _evaluate(self) -> None:
        from multiswipt.orchestration.run.evaluation import evaluate_controller
        from multiswipt.orchestration.run.policies import PolicyController

        sc = self.scenario
        # validation seeds: a curve read while choosing must not read the test seeds
        seeds = sc.eval.validation_seed_list[: sc.train.eval_episodes]
        res = evaluate_controller(
            sc,
            self.network,
            lambda core: PolicyController(self.pm, self.agents),
            seeds,
            clusters=self.job.clusters,
        )
        step = self.result.steps
        for c in res["clusters"]:
            self.result.evals.append(
                {
                    "episode": self.result.episodes,
                    "step": step,
                    "cluster": c["cluster"],
                    "return": c["return"],
                    "mean_energy_uj": c["mean_energy_uj"],
                    "jain": c["jain"],
                }
            )
        if self.tb is not None:
            self.tb.add_scalar("eval/episodic_return", res["fleet"]["return"], step)


def _tensorboard(tb_dir: str, name: str):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        raise UserError(
            "train.tensorboard: TensorBoard is not installed "
            "(pip install 'multiswipt[tensorboard]')"
        ) from None
    return SummaryWriter(str(Path(tb_dir) / name))


def run_job(
    scenario: Scenario,
    network: Network,
    job: Job,
    resume: bool = False,
    progress: Callable[[str, int, int, float], None] | None = None,
    stop: StopFlag | None = None,
    tb_dir: str | None = None,
    on_rows: RowsCallback | None = None,
) -> JobResult:
    """Build the trainer of ``job``, resume it when asked and a checkpoint exists, run it."""
    trainer = Trainer(
        scenario, network, job, progress=progress, stop=stop, tb_dir=tb_dir, on_rows=on_rows
    )
    if resume:
        trainer.try_resume()
    STOP.deferring = True
    try:
        return trainer.run()
    finally:
        STOP.deferring = False


#: Comma-separated job names whose Ray task raises, every time (``cluster_1``) or only on its
#: first attempt (``cluster_1:once``): tests of the retry and failure paths.
FAIL_ENV = "MULTISWIPT_FAIL_JOBS"


def train_jobs(
    where: Any,
    scenario: Scenario,
    network: Network,
    jobs: list[Job],
    resume: bool = False,
    progress: Callable[[str, int, int, float], None] | None = None,
    tb_dir: str | None = None,
    on_rows: RowsCallback | None = None,
    storage: Storage | None = None,
    note: Callable[[str], None] | None = None,
) -> list[JobResult]:
    """Every training job of a run through the backend ``where`` (``Backend.map``), one result
    each in the order of ``jobs``. In this process (or a single job) each episode's rows and
    progress reach the driver as the episode ends; on Ray, each job's as its task returns, with
    its checkpoint folder (written under the run's ``checkpoints/`` by the backend); a task's
    checkpoints are kept in ``storage`` while it runs. ``note`` hears each Ray attempt start."""
    from multiswipt.orchestration import backends

    if where.in_process or len(jobs) <= 1:  # nothing to run side by side: no Ray start-up for it
        outcomes = backends.LocalBackend().map(
            lambda job: run_job(
                scenario,
                network,
                job,
                resume=resume,
                progress=progress,
                tb_dir=tb_dir,
                on_rows=on_rows,
            ),
            jobs,
        )
        return [_job_result(job, o) for job, o in zip(jobs, outcomes)]

    def on_result(i: int, outcome: Any) -> None:
        res = outcome.value
        if outcome.status != "done":
            return
        if on_rows is not None:
            on_rows(res.name, res.curves, res.losses)
        if progress is not None and res.curves:
            progress(res.name, res.steps, res.steps, res.curves[-1]["return"])

    def on_start(i: int, attempt: int, node: str) -> None:
        if note is not None:
            note(f"{jobs[i].name}: Ray task attempt {attempt} started on {node}")

    ckpt = Path(str(jobs[0].ckpt_dir))  # every job's: the run's checkpoints/
    kept = None if storage is None else storage.child(ckpt.parent.name)
    outcomes = where.map(
        _RemoteJob(scenario, network, _failures()),
        jobs,
        on_result=on_result,
        on_start=on_start,
        labels=[j.name for j in jobs],
        folders=[backends.TaskFolder(ckpt, _sent(j) if resume else ()) for j in jobs],
        storage=kept,
    )
    if all(o.status == "done" for o in outcomes):
        backends.forget(kept)  # every job's folder is in the run: nothing left to resume
    return [_job_result(job, o) for job, o in zip(jobs, outcomes)]


def _job_result(job: Job, outcome: Any) -> JobResult:
    """A job's result from its task's outcome (``backends.Outcome``)."""
    from multiswipt.orchestration.backends import RETRIES, STOP_GRACE_S

    if outcome.status == "done":
        outcome.value.attempts = outcome.attempts
        return outcome.value
    if outcome.status == "failed":
        return JobResult(
            job.name,
            job.clusters,
            status="failed",
            attempts=outcome.attempts,
            message=f"{job.name}: Ray task failed "
            f"{'twice' if RETRIES == 1 else f'{RETRIES + 1} times'} ({outcome.error})",
            traceback=outcome.report,
        )
    if outcome.status == "cancelled":
        return JobResult(
            job.name,
            job.clusters,
            status="interrupted",
            message=f"{job.name}: cancelled after {STOP_GRACE_S:.0f} s without "
            "answering the stop (its last checkpoint is kept)",
        )
    return JobResult(
        job.name, job.clusters, status="interrupted", message=f"{job.name}: not started"
    )


class _RemoteJob:
    """A run's job as a Ray task in its folder (the run's ``checkpoints/`` on the task's node):
    ``run_job`` from the checkpoint found there (sent by the driver, or the storage's after a
    lost node), and the failures ``FAIL_ENV`` injects for the tests."""

    def __init__(self, scenario: Scenario, network: Network, failing: dict[str, str]) -> None:
        self.scenario, self.network, self.failing = scenario, network, failing

    def __call__(self, job: Job, folder: Path) -> JobResult:
        from dataclasses import replace

        from multiswipt.orchestration.backends import attempt

        fail = self.failing.get(job.name, "")
        if fail == "always" or (fail == "once" and attempt() == 1):
            raise RuntimeError(f"{job.name}: injected failure ({FAIL_ENV})")
        job = replace(job, ckpt_dir=str(folder))
        return run_job(self.scenario, self.network, job, resume=True)


def _sent(job: Job) -> tuple[str, ...]:
    """A resumed job's checkpoint folders that its Ray task is sent (``replace_dir``'s two)."""
    return job.name, f"{job.name}.old"


def _failures() -> dict[str, str]:
    out = {}
    for item in filter(None, os.environ.get(FAIL_ENV, "").split(",")):
        name, _, mode = item.partition(":")
        out[name] = "once" if mode == "once" else "always"
    return out
