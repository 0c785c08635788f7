"""What a run tells while it works: ``run.log`` in the run folder, training progress (a rich bar on
a terminal, a plain line at a steady interval elsewhere), and the CSV files appended as episodes
finish (``curves.csv``, ``losses.csv``), so ``tail -f`` and pandas can follow a run.

The progress bar, the plain lines and the summary's training time all read one clock (the
``TrainProgress`` start), so they agree.
"""

from __future__ import annotations

import contextlib
import io
import os
import time
import traceback
import warnings
from collections import deque
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any, TextIO

from multiswipt.orchestration.run.folder import append_csv, write_csv

#: Seconds between two plain progress lines (off a terminal, and in run.log).
PROGRESS_INTERVAL_S = float(os.environ.get("MULTISWIPT_PROGRESS_S", "30"))
#: Seconds of the latest steps the shown rate and ETA are measured over.
RATE_WINDOW_S = 120.0


class RunLog:
    """``run.log``: timestamped lines, appended (a resumed run continues the same file)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fh: TextIO = open(path, "a", encoding="utf-8", buffering=1)

    def line(self, text: str) -> None:
        stamp = time.strftime("%Y-%m-%d %H:%M:%S")
        for part in str(text).rstrip("\n").splitlines() or [""]:
            self._fh.write(f"{stamp}  {part}\n")

    def block(self, render: Callable[[Any], None], width: int = 120) -> None:
        """Write what ``render(console)`` prints (a rich table ...) as plain text."""
        from rich.console import Console

        buf = io.StringIO()
        render(Console(file=buf, width=width, color_system=None, force_terminal=False))
        self.line(buf.getvalue())

    def close(self) -> None:
        self._fh.close()


@contextlib.contextmanager
def logging_to(log: RunLog) -> Iterator[RunLog]:
    """Copy warnings into ``log`` while the block runs; a traceback that ends it goes there too."""
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        log.line(f"warning: {warnings.formatwarning(message, category, filename, lineno, line)}")
        shown(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    try:
        yield log
    except BaseException as err:
        if isinstance(err, KeyboardInterrupt):
            log.line("interrupted (a second signal)")
        else:
            log.line(traceback.format_exc())
            try:  # the CLI's last word then names this log instead of writing the traceback again
                err.multiswipt_logged = True  # type: ignore[attr-defined]
            except AttributeError:
                pass
        raise
    finally:
        warnings.showwarning = shown


def tell(text: str, log: RunLog | None, console=None, quiet: bool = False) -> None:
    """A line for the user: in the run log, and on ``console`` unless quiet."""
    if log is not None:
        log.line(text)
    if console is not None and not quiet:
        console.print(text, markup=False, highlight=False, soft_wrap=True)


def _rate_text(steps_per_s: float) -> str:
    # a tenth below 10 steps/s: a slow run (minutes of cloning, many members) does not read 0
    return f"{steps_per_s:.1f}" if steps_per_s < 10 else f"{steps_per_s:.0f}"


def _clock(seconds: float) -> str:
    s = int(round(max(seconds, 0.0)))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class TrainProgress:
    """Steps done over every job, shown as a rich bar (terminal), a plain line every
    ``PROGRESS_INTERVAL_S`` seconds (elsewhere), and always a line in the run log."""

    def __init__(
        self,
        total_steps: int,
        n_jobs: int,
        horizon: int,
        console=None,
        quiet: bool = False,
        log: RunLog | None = None,
        interval_s: float | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.total = total_steps
        self.horizon = horizon
        self.n_jobs = n_jobs
        self.console = None if quiet else console
        self.log = log
        self.interval_s = PROGRESS_INTERVAL_S if interval_s is None else interval_s
        self.done: dict[str, int] = {}
        self.base: dict[str, int] = {}  # each job's steps before this process started
        self.finished: set[str] = set()
        self.last_line = -float("inf")
        self.clock = clock
        self.t0 = clock()
        # (time, steps made by this process): the window the rate is read over
        self._recent: deque[tuple[float, int]] = deque([(self.t0, 0)])
        self.bar = None
        if self.console is not None and self.console.is_terminal and total_steps > 0:
            self._start_bar()

    def _start_bar(self) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        # Narrow enough for 80 columns: rich cuts what does not fit.
        self.bar = Progress(
            TextColumn("train"),
            BarColumn(bar_width=10),
            MofNCompleteColumn(),
            TextColumn("{task.fields[jobs]}"),
            TextColumn("{task.fields[rate]} steps/s"),
            TextColumn("ret {task.fields[ret]}"),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
            console=self.console,
            transient=False,
            get_time=self.clock,
        )
        self._task = self.bar.add_task(
            "train", total=self.total, jobs=self._jobs(), rate="-", ret="-"
        )
        self.bar.start()

    def elapsed_s(self) -> float:
        return self.clock() - self.t0

    def _jobs(self) -> str:
        return f"jobs {len(self.finished)}/{self.n_jobs}"

    def steps(self) -> int:
        return sum(self.done.values())

    def _made(self) -> int:
        return self.steps() - sum(self.base.values())

    def mean_rate(self) -> float:
        """Steps per second that this process made, over its whole time."""
        return self._made() / max(self.elapsed_s(), 1e-9)

    def rate(self) -> float:
        """Steps per second over the last ``RATE_WINDOW_S``: a cloning of minutes, or a slow
        start, would otherwise hold the shown rate down and the ETA up long after."""
        (t_first, n_first), (t_last, n_last) = self._recent[0], self._recent[-1]
        if t_last - t_first <= 0:
            return self.mean_rate()
        return (n_last - n_first) / (t_last - t_first)

    def _mark(self, now: float, restart: bool = False) -> None:
        if restart:  # a span without steps (a cloning) ends: the rate starts again from here
            self._recent.clear()
        self._recent.append((now, self._made()))
        while len(self._recent) > 2 and self._recent[1][0] <= now - RATE_WINDOW_S:
            self._recent.popleft()

    def line(self, rate: float | None = None) -> str:
        n = self.steps()
        rate = self.rate() if rate is None else rate
        pct = 100.0 * n / self.total if self.total else 100.0
        eta = _clock((self.total - n) / rate) if rate > 0 else "-"
        return (
            f"train: {n}/{self.total} steps ({pct:.0f} %), {self._jobs()} done, "
            f"{_rate_text(rate)} steps/s, "
            f"elapsed {_clock(self.elapsed_s())}, ETA {eta}"
        )

    def __call__(self, job: str, steps: int, job_total: int, ret: float) -> None:
        """The training callback: ``job`` has done ``steps`` of its ``job_total``."""
        if job not in self.base:
            # A resumed job's first report includes the steps of its checkpoint, which this
            # process did not make (a Ray job reports once, when it ends).
            self.base[job] = max(steps - self.horizon, 0) if steps < job_total else 0
        self.done[job] = steps
        if steps >= job_total:
            self.finished.add(job)
        now = self.clock()
        self._mark(now)
        ret_text = f"{job} return {ret:.0f}"
        if self.bar is not None:
            self.bar.update(
                self._task,
                completed=self.steps(),
                jobs=self._jobs(),
                rate=_rate_text(self.rate()),
                ret=f"{ret:.0f}",
            )
        if now - self.last_line >= self.interval_s:
            self.last_line = now
            self._emit(f"{self.line()}, {ret_text}")

    def cloning_for(self, job: str) -> Callable[[int, int], None]:
        """``job``'s learner's ``long_work_progress``: its cloning of the demonstrations, minutes
        inside one update, shown on the bar and as a line every ``interval_s`` and at its end."""

        def tell(done: int, total: int) -> None:
            if self.bar is not None:
                self.bar.update(self._task, jobs=f"cloning {done}/{total}")
            now = self.clock()
            if done == total:
                self._mark(now, restart=True)
            if now - self.last_line >= self.interval_s or done == total:
                self.last_line = now
                self._emit(
                    f"train: {job} cloning the demonstrations, {done}/{total} steps "
                    f"({100.0 * done / total:.0f} %), elapsed {_clock(self.elapsed_s())}"
                )

        return tell

    def _emit(self, text: str) -> None:
        if self.log is not None:
            self.log.line(text)
        if self.bar is None and self.console is not None:
            self.console.print(text, markup=False, highlight=False, soft_wrap=True)

    def stop(self) -> float:
        """End the bar, write a last line with the rate over the whole run; the elapsed seconds
        (the training time of the summary)."""
        elapsed = self.elapsed_s()
        if self.bar is not None:
            self.bar.stop()
        if self.total > 0:
            last = self.line(self.mean_rate())
            if self.log is not None:
                self.log.line(last)
            if self.bar is None and self.console is not None:
                self.console.print(last, markup=False, highlight=False, soft_wrap=True)
        return elapsed


class LiveCsv:
    """A CSV file that grows row by row; new columns (a loss first seen later) rewrite it whole."""

    def __init__(self, path: Path, columns: list[str] | None = None) -> None:
        self.path = path
        self.columns = list(columns or [])
        self.rows: list[Mapping[str, Any]] = []
        if self.columns:
            write_csv(path, [], self.columns)
        else:
            path.unlink(missing_ok=True)

    def append(self, rows: list[Mapping[str, Any]]) -> None:
        if not rows:
            return
        self.rows.extend(rows)
        new = [k for r in rows for k in r if k not in self.columns]
        if new or not self.path.exists():
            self.columns += list(dict.fromkeys(new))
            write_csv(self.path, self.rows, self.columns)
        else:
            append_csv(self.path, rows, self.columns)
