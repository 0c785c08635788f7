"""``Backend.map``: the one verb of both backends, and its policy (order, errors, retries, stop)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from multiswipt.orchestration import backends
from multiswipt.orchestration.stop import STOP


@pytest.fixture(autouse=True)
def _no_stop_left():
    STOP.clear()
    yield
    STOP.clear()


def test_local_map_keeps_the_order_and_reports_each_result():
    seen = []
    out = backends.LocalBackend().map(
        lambda x: x * x, [3, 1, 2], on_result=lambda i, o: seen.append((i, o.value))
    )
    assert [o.value for o in out] == [9, 1, 4] and {o.status for o in out} == {"done"}
    assert seen == [(0, 9), (1, 1), (2, 4)]


def test_local_map_lets_an_error_through():
    def boom(x):
        raise ValueError(f"task {x}")

    with pytest.raises(ValueError, match="task 1"):
        backends.LocalBackend().map(boom, [1, 2])


def test_local_map_starts_no_task_after_a_stop():
    def task(x):
        if x == 1:
            STOP.signum = 2  # as the SIGINT handler does
        return x

    out = backends.LocalBackend().map(task, [0, 1, 2, 3])
    assert [o.status for o in out] == ["done", "done", "not started", "not started"]


@pytest.mark.slow
def test_ray_map_order_retries_failures_and_a_cooperative_stop(tmp_path):
    marker = tmp_path / "failed-once"

    def task(x):
        import time as t

        from multiswipt.orchestration.stop import STOP as stop

        if x == "flaky":
            if not marker.exists():
                marker.write_text("1")
                raise RuntimeError("transient")
            return x
        if x == "broken":
            raise ValueError("broken for good")
        if x == "long":  # a training loop: it ends when its process's STOP is set
            start = t.monotonic()
            while not stop and t.monotonic() - start < 60:
                t.sleep(0.05)
            return "stopped" if stop else "timed out"
        t.sleep(x)
        return x

    where = backends.RayBackend()
    seen = []
    out = where.map(
        task,
        [0.5, 0.0, "flaky", "broken"],
        stop_dir=tmp_path,
        on_result=lambda i, o: seen.append(i),
        labels=["slow", "fast", "flaky", "broken"],
    )
    assert [o.status for o in out] == ["done", "done", "done", "failed"], [o.error for o in out]
    assert [o.value for o in out[:3]] == [0.5, 0.0, "flaky"]
    assert sorted(seen) == [0, 1, 2, 3]
    assert [o.attempts for o in out] == [1, 1, 2, 2]  # each failure ran once more
    assert out[3].error == "ValueError: broken for good" and 'File "' in out[3].report

    def stop_soon(i, o):
        STOP.signum = 2  # a signal reaches the driver once the quick task has ended

    t0 = time.monotonic()
    out = where.map(task, [0.0, "long"], stop_dir=tmp_path, on_result=stop_soon)
    assert [o.value for o in out] == [0.0, "stopped"]  # the driver's stop file reached the task
    assert time.monotonic() - t0 < 30
    assert (Path(tmp_path) / backends.STOP_FILE).exists()
    assert backends.RayBackend().map(task, [0.0]) == [
        backends.Outcome("not started", error="not started")
    ]
