"""Where training jobs run: in this process (``local``) or as Ray tasks (``ray``).

``BACKENDS`` is the one table of them: each is an object with the methods the orchestrator calls
(``run_jobs`` for a run's training jobs, ``run_points`` for scale points; a study's runner
sends its configurations itself); ``backend(name, address)`` builds one. Both backends run the very
same ``run_job`` on the very same ``Job``s (each independent cluster in its own
``FleetEnv(clusters=[k])``), so they give the same results. On Ray a task that fails is retried
once (``max_retries=1``); a lasting failure becomes a ``failed`` result for its job only, and its
traceback goes to the run's ``run.log``. Each attempt leaves a line in
``checkpoints/.<job>.attempts``, so a retry is recorded (``JobResult.attempts``, then
``run.json``'s ``retries``) rather than passing unseen. A signal to the driver writes
``checkpoints/.stop``: every task finishes its episode and checkpoints, exactly as a local job
does, and a resume continues from there.

This module imports nothing heavy at import time (the command line reads ``BACKENDS``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from multiswipt.orchestration.errors import UserError

if TYPE_CHECKING:
    from multiswipt.config import Scenario
    from multiswipt.network import Network
    from multiswipt.orchestration.jobs import Job, JobResult, RowsCallback

#: Comma-separated job names whose Ray task raises, every time (``cluster_1``) or only on its
#: first attempt (``cluster_1:once``): tests of the retry and failure paths.
FAIL_ENV = "MULTISWIPT_FAIL_JOBS"


#: The driver's request to its Ray tasks to stop after their episode (``checkpoints/.stop``).
STOP_FILE = ".stop"
#: Seconds the driver waits for stopping tasks to checkpoint before it cancels them.
STOP_GRACE_S = 120.0


class Backend:
    """Where independent work runs. Every method returns its results in the order of its input."""

    name: ClassVar[str]
    #: Whether the work runs in this process (so a warm-up here, e.g. numba's compilation, helps).
    in_process: ClassVar[bool]
    #: How many study cells are under way at once (for the study's progress estimate).
    parallel: ClassVar[int]

    def __init__(self, address: str | None = None) -> None:
        self.address = address

    def run_jobs(self, scenario: Scenario, network: Network, jobs: list[Job], resume: bool = False,
                 progress: Callable[[str, int, int, float], None] | None = None,
                 tb_dir: str | None = None, on_rows: RowsCallback | None = None) -> list[JobResult]:
        """Run every training job; ``on_rows`` gets each episode's rows as it ends (local) or
        each job's rows when its task returns (Ray)."""
        raise NotImplementedError

    def run_points(self, fn: Callable[..., Any], calls: list[tuple[tuple, dict]]) -> list[Any]:
        """Run independent calls ``fn(*args, **kwargs)`` (scale points); exceptions are returned."""
        raise NotImplementedError


def _stop_file(jobs: list[Job]) -> Path | None:
    return None if not jobs or jobs[0].ckpt_dir is None else Path(jobs[0].ckpt_dir) / STOP_FILE


def _attempts_file(job: Job) -> Path | None:
    return None if job.ckpt_dir is None else Path(job.ckpt_dir) / f".{job.name}.attempts"


def _job_task(scenario: Scenario, network: Network, job: Job, resume: bool, fail: str) -> JobResult:
    from multiswipt.orchestration.stop import FileStop
    from multiswipt.orchestration.training import run_job

    counter = _attempts_file(job)
    if counter is not None:  # one line per attempt, so the driver can report a retry
        counter.parent.mkdir(parents=True, exist_ok=True)
        with open(counter, "a") as fh:
            fh.write("1\n")
    if fail == "always":
        raise RuntimeError(f"{job.name}: injected failure ({FAIL_ENV})")
    if fail == "once" and job.ckpt_dir is not None:
        marker = Path(job.ckpt_dir) / f".{job.name}.failed-once"
        if not marker.exists():
            marker.parent.mkdir(parents=True, exist_ok=True)
            marker.write_text("1")
            raise RuntimeError(f"{job.name}: injected transient failure ({FAIL_ENV})")
    stop = None if job.ckpt_dir is None else FileStop(Path(job.ckpt_dir) / STOP_FILE)
    return run_job(scenario, network, job, resume=resume, carry_checkpoint=True, stop=stop)


def _failures() -> dict[str, str]:
    out = {}
    for item in filter(None, os.environ.get(FAIL_ENV, "").split(",")):
        name, _, mode = item.partition(":")
        out[name] = "once" if mode == "once" else "always"
    return out


def _point_task(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    import torch

    torch.set_num_threads(1)
    return fn(*args, **kwargs)


def task_error(err: BaseException) -> str:
    """The line that names a Ray task's error: the last of Ray's report (the remote exception
    comes after its traceback), or the class of ``err``."""
    text = str(err).strip()
    return text.splitlines()[-1] if text else type(err).__name__


def ray_init(address: str | None, num_cpus: int | None = None) -> Any:
    """Start (or join) Ray; one-line errors when it is missing or unreachable."""
    try:
        import ray
    except ImportError:
        raise UserError("--backend ray: Ray is not installed (pip install 'multiswipt[ray]')") from None
    if ray.is_initialized():
        return ray
    if address:
        check_address(address)
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                              "configure_logging": False}
    try:
        if address:
            ray.init(address=address, **kwargs)
        else:
            cpus = num_cpus or int(os.environ.get("MULTISWIPT_RAY_CPUS", "0")) or None
            ray.init(num_cpus=cpus, **kwargs)
    except Exception as err:  # ConnectionError, RuntimeError, ValueError from a bad address
        where = address or "a local instance"
        raise UserError(f"--address: cannot start or join Ray at {where} ({str(err).splitlines()[0]})") from None
    return ray


#: Seconds to wait for a TCP answer from a Ray head before giving up (Ray itself retries ~a minute).
CONNECT_TIMEOUT_S = 3.0


def check_address(address: str) -> None:
    """A ``host:port`` (or ``ray://host:port``) that answers a TCP connection within seconds;
    ``auto`` and other forms are left to Ray."""
    import socket

    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        if address in ("auto", "local"):
            return
        raise UserError(f"--address: {address!r} is not host:port")
    try:
        with socket.create_connection((host.strip("[]") or "127.0.0.1", int(port)),
                                      timeout=CONNECT_TIMEOUT_S):
            pass
    except (OSError, ValueError, OverflowError) as err:
        why = "timed out" if isinstance(err, TimeoutError) else (getattr(err, "strerror", None) or str(err))
        raise UserError(f"--address: no Ray head answers at {hostport} ({str(why).lower()})") from None


def _gather(ray: Any, jobs: list[Job], pending: dict[Any, int], results: list[JobResult | None],
            progress: Callable[[str, int, int, float], None] | None,
            on_rows: RowsCallback | None = None) -> None:
    """Collect results as tasks end. On a signal the tasks are asked to stop (the stop file):
    each finishes its episode and checkpoints, as a local job does; a task that has not answered
    within ``STOP_GRACE_S`` is cancelled (a second signal stops the driver at once)."""
    from multiswipt.orchestration.jobs import JobResult
    from multiswipt.orchestration.stop import STOP

    stop_file = _stop_file(jobs)
    deadline = None
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
        if STOP and deadline is None:
            deadline = time.monotonic() + STOP_GRACE_S
            if stop_file is not None:
                stop_file.parent.mkdir(parents=True, exist_ok=True)
                stop_file.write_text("stop\n")
        if deadline is not None and not done and time.monotonic() > deadline:
            for ref in pending:
                ray.cancel(ref, force=True)
            for i in pending.values():
                results[i] = JobResult(jobs[i].name, jobs[i].clusters, status="interrupted",
                                       message=f"{jobs[i].name}: cancelled after {STOP_GRACE_S:.0f} s "
                                               "without answering the stop (its last checkpoint is kept)")
            break
        for ref in done:
            i = pending.pop(ref)
            try:
                res = ray.get(ref)
            except Exception as err:  # one job's failure, reported with its cause
                res = JobResult(jobs[i].name, jobs[i].clusters, status="failed",
                                message=f"{jobs[i].name}: Ray task failed twice ({task_error(err)})",
                                traceback=str(err))
            _materialise(res, jobs[i])
            res.attempts = _count_attempts(jobs[i])
            results[i] = res
            if on_rows is not None:
                on_rows(res.name, res.curves, res.losses)
            if progress is not None and res.curves:
                progress(res.name, res.steps, res.steps, res.curves[-1]["return"])


def _count_attempts(job: Job) -> int:
    """Attempts the task of ``job`` recorded (1 when the folder is not shared with the workers)."""
    counter = _attempts_file(job)
    if counter is None or not counter.is_file():
        return 1
    try:
        n = len(counter.read_text().split())
        counter.unlink()
    except OSError:
        return 1
    return max(n, 1)


def _materialise(res: JobResult, job: Job) -> None:
    """Write a remote job's final checkpoint where the driver expects it, if it is not there."""
    if not res.checkpoint or job.ckpt_dir is None:
        return
    where = Path(job.ckpt_dir) / job.name
    if not where.is_dir():
        where.mkdir(parents=True)
        for name, data in res.checkpoint.items():
            (where / name).write_bytes(data)
    res.checkpoint = {}


class LocalBackend(Backend):
    """Everything in this process, one job (or point, or configuration) after the other."""

    name = "local"
    in_process = True
    parallel = 1

    def run_jobs(self, scenario: Scenario, network: Network, jobs: list[Job], resume: bool = False,
                 progress: Callable[[str, int, int, float], None] | None = None,
                 tb_dir: str | None = None, on_rows: RowsCallback | None = None) -> list[JobResult]:
        from multiswipt.orchestration.jobs import JobResult
        from multiswipt.orchestration.stop import STOP
        from multiswipt.orchestration.training import run_job

        results = []
        for job in jobs:
            results.append(run_job(scenario, network, job, resume=resume, progress=progress,
                                   tb_dir=tb_dir, on_rows=on_rows))
            if STOP:
                # Jobs not yet started are left as they are; a resume starts them.
                results.extend(JobResult(j.name, j.clusters, status="interrupted",
                                         message=f"{j.name}: not started")
                               for j in jobs[len(results):])
                break
        return results

    def run_points(self, fn: Callable[..., Any], calls: list[tuple[tuple, dict]]) -> list[Any]:
        from multiswipt.orchestration.stop import STOP

        out = []
        for args, kwargs in calls:
            try:
                out.append(fn(*args, **kwargs))
            except UserError:
                raise
            except Exception as err:  # reported per point
                out.append(err)
            if STOP:
                break
        return out


class RayBackend(Backend):
    """Each job (point, configuration) a Ray task, on a local Ray or the cluster at ``address``."""

    name = "ray"
    in_process = False
    parallel = 2

    def run_jobs(self, scenario: Scenario, network: Network, jobs: list[Job], resume: bool = False,
                 progress: Callable[[str, int, int, float], None] | None = None,
                 tb_dir: str | None = None, on_rows: RowsCallback | None = None) -> list[JobResult]:
        from multiswipt.orchestration.stop import STOP

        if len(jobs) <= 1:  # nothing to run side by side: no Ray start-up for it
            return LocalBackend().run_jobs(scenario, network, jobs, resume=resume,
                                           progress=progress, tb_dir=tb_dir, on_rows=on_rows)
        ray = ray_init(self.address)
        stop_file = _stop_file(jobs)
        if stop_file is not None:
            stop_file.unlink(missing_ok=True)  # a request left by an earlier, interrupted run
        for job in jobs:  # and attempt counts of tasks that driver never collected
            counter = _attempts_file(job)
            if counter is not None:
                counter.unlink(missing_ok=True)
        task = ray.remote(max_retries=1, retry_exceptions=True, num_cpus=1)(_job_task)
        failing = _failures()
        refs = [task.remote(scenario, network, job, resume, failing.get(job.name, "")) for job in jobs]
        results: list[JobResult | None] = [None] * len(jobs)
        pending = dict(zip(refs, range(len(jobs))))
        STOP.deferring = True  # the loop below answers a signal itself
        try:
            _gather(ray, jobs, pending, results, progress, on_rows)
        finally:
            STOP.deferring = False
        return [r for r in results if r is not None]

    def run_points(self, fn: Callable[..., Any], calls: list[tuple[tuple, dict]]) -> list[Any]:
        ray = ray_init(self.address)
        task = ray.remote(max_retries=1, retry_exceptions=True, num_cpus=1)(_point_task)
        refs = [task.remote(fn, *args, **kwargs) for args, kwargs in calls]
        out = []
        for ref in refs:
            try:
                out.append(ray.get(ref))
            except Exception as err:
                out.append(err)
        return out


#: Every backend, by the name ``--backend`` gives.
BACKENDS: dict[str, type[Backend]] = {b.name: b for b in (LocalBackend, RayBackend)}


def backend(name: str, address: str | None = None) -> Backend:
    """The backend called ``name`` (one of ``BACKENDS``), joining ``address`` where it has one."""
    if name not in BACKENDS:
        raise UserError(f"--backend: unknown backend {name!r} (choose from {', '.join(BACKENDS)})")
    return BACKENDS[name](address)


