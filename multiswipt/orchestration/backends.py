"""Where training jobs run: in this process (``local``) or as Ray tasks (``ray``).

Both backends run the very same ``run_job`` on the very same ``Job``s (each independent cluster
in its own ``FleetEnv(clusters=[k])``), so they give the same results. On Ray a task that fails is
retried once (``max_retries=1``); a lasting failure becomes a ``failed`` result for its job only.
Each attempt leaves a line in ``checkpoints/.<job>.attempts``, so a retry is recorded
(``JobResult.attempts``, then ``run.json``'s ``retries``) rather than passing unseen. A signal to
the driver writes ``checkpoints/.stop``: every task finishes its episode and checkpoints, exactly
as a local job does, and a resume continues from there.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from multiswipt.config import Scenario
from multiswipt.network import Network
from multiswipt.orchestration.run_dir import UserError
from multiswipt.orchestration.training import STOP, Job, JobResult, RowsCallback, StopFlag, run_job

BACKENDS = ("local", "ray")
#: Comma-separated job names whose Ray task raises, every time (``cluster_1``) or only on its
#: first attempt (``cluster_1:once``): tests of the retry and failure paths.
FAIL_ENV = "MULTISWIPT_FAIL_JOBS"


#: The driver's request to its Ray tasks to stop after their episode (``checkpoints/.stop``).
STOP_FILE = ".stop"
#: Seconds the driver waits for stopping tasks to checkpoint before it cancels them.
STOP_GRACE_S = 120.0


class FileStop(StopFlag):
    """A task's stop flag: set when the driver's stop file appears (the folder is shared on one
    machine; elsewhere the driver cancels the task after ``STOP_GRACE_S``)."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = path

    def __bool__(self) -> bool:
        return self.signum is not None or self.path.exists()


def _stop_file(jobs: list[Job]) -> Path | None:
    return None if not jobs or jobs[0].ckpt_dir is None else Path(jobs[0].ckpt_dir) / STOP_FILE


def _attempts_file(job: Job) -> Path | None:
    return None if job.ckpt_dir is None else Path(job.ckpt_dir) / f".{job.name}.attempts"


def _job_task(scenario: Scenario, network: Network, job: Job, resume: bool, fail: str) -> JobResult:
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


def run_jobs(scenario: Scenario, network: Network, jobs: list[Job], backend: str = "local",
             address: str | None = None, resume: bool = False,
             progress: Callable[[str, int, int, float], None] | None = None,
             tb_dir: str | None = None, on_rows: RowsCallback | None = None) -> list[JobResult]:
    """Run every job; results in job order. ``on_rows`` gets each episode's rows as it ends
    (local) or each job's rows when its task returns (Ray)."""
    if backend == "local" or len(jobs) <= 1:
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
    ray = ray_init(address)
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


def _gather(ray: Any, jobs: list[Job], pending: dict[Any, int], results: list[JobResult | None],
            progress: Callable[[str, int, int, float], None] | None,
            on_rows: RowsCallback | None = None) -> None:
    """Collect results as tasks end. On a signal the tasks are asked to stop (the stop file):
    each finishes its episode and checkpoints, as a local job does; a task that has not answered
    within ``STOP_GRACE_S`` is cancelled (a second signal stops the driver at once)."""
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
            except Exception as err:
                first = str(err).strip().splitlines()[-1] if str(err).strip() else type(err).__name__
                res = JobResult(jobs[i].name, jobs[i].clusters, status="failed",
                                message=f"{jobs[i].name}: Ray task failed twice ({first})")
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


def run_points(fn: Callable[..., Any], calls: list[tuple[tuple, dict]], backend: str,
               address: str | None = None) -> list[Any]:
    """Run independent calls ``fn(*args, **kwargs)`` (scale points); exceptions are returned."""
    if backend == "local":
        out = []
        for args, kwargs in calls:
            try:
                out.append(fn(*args, **kwargs))
            except UserError:
                raise
            except Exception as err:  # noqa: BLE001 - reported per point
                out.append(err)
            if STOP:
                break
        return out
    ray = ray_init(address)
    task = ray.remote(max_retries=1, retry_exceptions=True, num_cpus=1)(_point_task)
    refs = [task.remote(fn, *args, **kwargs) for args, kwargs in calls]
    out = []
    for ref in refs:
        try:
            out.append(ray.get(ref))
        except Exception as err:  # noqa: BLE001
            out.append(err)
    return out
