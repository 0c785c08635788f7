"""Where independent work runs: in this process (``local``) or as Ray tasks (``ray``).

``BACKENDS`` is the one table of them; ``backend(name, address)`` builds one. Each has one verb,
``map(fn, tasks)``, as ``concurrent.futures.Executor`` has: a run's training jobs, a scaling
experiment's UAV counts and a study's configurations all go through it, under one policy:

- **Results** come back as one ``Outcome`` per task, in the order of the tasks; ``on_result``
  sees each as it ends (in completion order on Ray).
- **Errors**: in this process an exception propagates, as in any code. On Ray a task that raises
  runs once more (``RETRIES``); a lasting failure is a ``failed`` outcome holding Ray's report,
  and the other tasks go on. Each attempt leaves a line in ``<stop_dir>/.<label>.attempts``, so
  a retry is counted (``Outcome.attempts``) rather than passing unseen.
- **Stop**: after a signal (``STOP``) no further task starts (``not started``). A running task is
  asked to stop the way it stops in this process: on Ray the driver writes ``<stop_dir>/.stop``,
  which a watcher in each task turns into that process's own ``STOP`` (a training finishes its
  episode and checkpoints); a task that has not ended within ``STOP_GRACE_S`` is cancelled.

This module imports nothing heavy at import time (the command line reads ``BACKENDS``).
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from multiswipt.orchestration.errors import UserError
from multiswipt.orchestration.stop import STOP

#: The driver's request to its Ray tasks to stop after their episode (``<stop_dir>/.stop``).
STOP_FILE = ".stop"
#: Seconds the driver waits for stopping tasks to end before it cancels them.
STOP_GRACE_S = 120.0
#: Further attempts of a Ray task that raised.
RETRIES = 1


@dataclass
class Outcome:
    """What one task of ``Backend.map`` came to."""

    status: str = "done"  # done | failed | not started | cancelled
    value: Any = None  # fn(task), when done
    error: str = ""  # failed: the line naming the error
    report: str = ""  # failed on Ray: Ray's whole report of it (its traceback)
    attempts: int = 1  # how many times the task ran


OnResult = Callable[[int, Outcome], None]


class Backend:
    """Where independent work runs (``map``)."""

    name: ClassVar[str]
    #: Whether the work runs in this process (so a warm-up here, e.g. numba's compilation, helps,
    #: and a task may report to the driver while it runs).
    in_process: ClassVar[bool]
    #: How many tasks are under way at once (for progress estimates).
    parallel: ClassVar[int]

    def __init__(self, address: str | None = None) -> None:
        self.address = address

    def map(
        self,
        fn: Callable[[Any], Any],
        tasks: Sequence[Any],
        *,
        on_result: OnResult | None = None,
        stop_dir: Path | None = None,
        labels: Sequence[str] | None = None,
    ) -> list[Outcome]:
        """``fn(task)`` for every task, under the module's policy; ``stop_dir`` is a folder the
        tasks can read (for the stop request and the attempt counts), ``labels`` name the tasks
        there (default ``task-<i>``)."""
        raise NotImplementedError


class LocalBackend(Backend):
    """Every task in this process, one after the other."""

    name = "local"
    in_process = True
    parallel = 1

    def map(
        self,
        fn: Callable[[Any], Any],
        tasks: Sequence[Any],
        *,
        on_result: OnResult | None = None,
        stop_dir: Path | None = None,
        labels: Sequence[str] | None = None,
    ) -> list[Outcome]:
        outcomes = []
        for i, task in enumerate(tasks):
            if STOP:
                outcomes.append(Outcome("not started", error="not started"))
                continue
            outcome = Outcome(value=fn(task))
            outcomes.append(outcome)
            if on_result is not None:
                on_result(i, outcome)
        return outcomes


class RayBackend(Backend):
    """Each task a Ray task, on a local Ray or the cluster at ``address``."""

    name = "ray"
    in_process = False
    parallel = 2

    def map(
        self,
        fn: Callable[[Any], Any],
        tasks: Sequence[Any],
        *,
        on_result: OnResult | None = None,
        stop_dir: Path | None = None,
        labels: Sequence[str] | None = None,
    ) -> list[Outcome]:
        if STOP:
            return [Outcome("not started", error="not started") for _ in tasks]
        ray = ray_init(self.address)
        labels = list(labels) if labels is not None else [f"task-{i}" for i in range(len(tasks))]
        stop_file = None if stop_dir is None else Path(stop_dir) / STOP_FILE
        counters = [
            None if stop_dir is None else Path(stop_dir) / f".{name}.attempts" for name in labels
        ]
        if stop_file is not None:
            stop_file.parent.mkdir(parents=True, exist_ok=True)
            stop_file.unlink(missing_ok=True)  # a request left by an earlier, interrupted driver
        for c in counters:  # and attempt counts that driver never collected
            if c is not None:
                c.unlink(missing_ok=True)
        remote = ray.remote(max_retries=RETRIES, retry_exceptions=True, num_cpus=1)(_task)
        refs = [
            remote.remote(
                fn,
                task,
                None if stop_file is None else str(stop_file),
                None if c is None else str(c),
            )
            for task, c in zip(tasks, counters)
        ]
        outcomes: list[Outcome | None] = [None] * len(tasks)
        STOP.deferring = True  # the loop below answers a signal itself
        try:
            _gather(ray, dict(zip(refs, range(len(tasks)))), outcomes, on_result, stop_file)
        finally:
            STOP.deferring = False
        for i, c in enumerate(counters):
            outcomes[i].attempts = _count_attempts(c)
        return outcomes


def _task(fn: Callable[[Any], Any], task: Any, stop_file: str | None, counter: str | None) -> Any:
    """One Ray task: count the attempt, watch for the driver's stop request, run ``fn``."""
    import torch

    torch.set_num_threads(1)  # a Ray task holds one CPU
    if counter is not None:  # one line per attempt, so the driver can report a retry
        Path(counter).parent.mkdir(parents=True, exist_ok=True)
        with open(counter, "a") as fh:
            fh.write("1\n")
    STOP.clear()  # a worker process runs task after task
    done = threading.Event()
    if stop_file is not None:
        threading.Thread(target=_watch, args=(Path(stop_file), done), daemon=True).start()
    try:
        return fn(task)
    finally:
        done.set()


def _watch(stop_file: Path, done: threading.Event) -> None:
    """Hold this process's ``STOP`` set while the driver's stop file is there and the task runs
    (set again after a run in the task clears it at its start)."""
    while not done.wait(0.2):
        if stop_file.exists():
            STOP.signum = signal.SIGTERM


def _gather(
    ray: Any,
    pending: dict[Any, int],
    outcomes: list[Outcome | None],
    on_result: OnResult | None,
    stop_file: Path | None,
) -> None:
    """Collect outcomes as tasks end; on a signal, ask the tasks to stop (the stop file) and
    cancel those that have not ended within ``STOP_GRACE_S`` (a second signal stops the driver
    at once)."""
    deadline = None
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
        if STOP and deadline is None:
            deadline = time.monotonic() + STOP_GRACE_S
            if stop_file is not None:
                stop_file.write_text("stop\n")
        if deadline is not None and not done and time.monotonic() > deadline:
            for ref, i in pending.items():
                ray.cancel(ref, force=True)
                outcomes[i] = Outcome(
                    "cancelled",
                    error=f"cancelled after {STOP_GRACE_S:.0f} s without answering the stop",
                )
            break
        for ref in done:
            i = pending.pop(ref)
            try:
                outcome = Outcome(value=ray.get(ref))
            except Exception as err:  # one task's failure, reported with its cause
                outcome = Outcome("failed", error=task_error(err), report=str(err))
            outcomes[i] = outcome
            if on_result is not None:
                on_result(i, outcome)


def _count_attempts(counter: Path | None) -> int:
    """Attempts a task recorded (1 when the folder is not shared with the workers)."""
    if counter is None or not counter.is_file():
        return 1
    try:
        n = len(counter.read_text().split())
        counter.unlink()
    except OSError:
        return 1
    return max(n, 1)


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
        raise UserError(
            "--backend ray: Ray is not installed (pip install 'multiswipt[ray]')"
        ) from None
    if ray.is_initialized():
        return ray
    if address:
        check_address(address)
    kwargs: dict[str, Any] = {
        "include_dashboard": False,
        "log_to_driver": False,
        "configure_logging": False,
    }
    try:
        if address:
            ray.init(address=address, **kwargs)
        else:
            cpus = num_cpus or int(os.environ.get("MULTISWIPT_RAY_CPUS", "0")) or None
            ray.init(num_cpus=cpus, **kwargs)
    except Exception as err:  # ConnectionError, RuntimeError, ValueError from a bad address
        where = address or "a local instance"
        raise UserError(
            f"--address: cannot start or join Ray at {where} ({str(err).splitlines()[0]})"
        ) from None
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
        with socket.create_connection(
            (host.strip("[]") or "127.0.0.1", int(port)), timeout=CONNECT_TIMEOUT_S
        ):
            pass
    except (OSError, ValueError, OverflowError) as err:
        why = (
            "timed out"
            if isinstance(err, TimeoutError)
            else (getattr(err, "strerror", None) or str(err))
        )
        raise UserError(
            f"--address: no Ray head answers at {hostport} ({str(why).lower()})"
        ) from None


#: Every backend, by the name ``--backend`` gives.
BACKENDS: dict[str, type[Backend]] = {b.name: b for b in (LocalBackend, RayBackend)}


def backend(name: str, address: str | None = None) -> Backend:
    """The backend called ``name`` (one of ``BACKENDS``), joining ``address`` where it has one."""
    if name not in BACKENDS:
        raise UserError(f"--backend: unknown backend {name!r} (choose from {', '.join(BACKENDS)})")
    return BACKENDS[name](address)
