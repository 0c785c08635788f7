"""A study folder on disk: each cell's folder and state, the moments study.json records, and the
code version that made a cell; read by the study's runner and by its report."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from multiswipt.orchestration.run.folder import run_status

#: Cell states that a later ``multiswipt study`` does not train again.
FINISHED = ("done", "failed", "partial")


def cell_root(out: Path, cell: Any) -> Path:
    """The folder of a cell (``scenario``, ``algorithm``, ``seed``) in the study folder ``out``."""
    return out / "cells" / cell.scenario / cell.algorithm / f"s{cell.seed}"


def cell_run(root: Path) -> tuple[str, Path | None]:
    """The state of a cell and its run folder: ``missing`` when it has none."""
    if not root.is_dir():
        return "missing", None
    runs = sorted(d for d in root.iterdir() if d.is_dir() and (d / "run.json").exists())
    if not runs:
        return "missing", None
    run = runs[-1]
    status = run_status(run)
    return ("running" if status == "missing" else status), run


#: How study.json writes a moment (local time, its zone's name after).
STAMP_FORMAT = "%Y-%m-%d %H:%M:%S"


def now_stamp() -> str:
    """This moment as study.json writes it."""
    return time.strftime(STAMP_FORMAT + " %Z")


def stamp_epoch(stamp: str) -> float:
    """Epoch seconds of a study.json or run.log stamp (local time; a zone name after is read
    as the local zone, the one the stamps were written in)."""
    return time.mktime(time.strptime(stamp[:19], STAMP_FORMAT))


def code_version(where: Path | None = None) -> str:
    """``git describe --always`` of the source tree (or of the checkout holding ``where``),
    ``-dirty`` when a tracked file outside ``results/`` differs (a study writing its results
    does not make the code dirty), or the package version outside a checkout."""
    import subprocess

    from multiswipt import __version__

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            ["git", *args],
            capture_output=True,
            text=True,
            timeout=10,
            cwd=where or Path(__file__).resolve().parent,
        )

    try:
        out = git("describe", "--always")
        if out.returncode == 0 and out.stdout.strip():
            changed = git(
                "status", "--porcelain", "--untracked-files=no", "--", ":/", ":(exclude,top)results"
            )
            dirty = "-dirty" if changed.returncode == 0 and changed.stdout.strip() else ""
            return f"{out.stdout.strip()}{dirty} (multiswipt {__version__})"
    except (OSError, subprocess.SubprocessError):
        pass
    return f"multiswipt {__version__}"


def duration_text(s: float) -> str:
    """Seconds as ``42 s``, ``3 min 05 s`` or ``2 h 53 min``."""
    s = int(round(s))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"
