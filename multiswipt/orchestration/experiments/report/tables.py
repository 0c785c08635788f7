"""A study's tables: ``cells.csv`` (a row per cell) and ``summary.csv`` (means and
t-intervals per configuration, not clipped to a figure's range), and the wall time and code
version of each cell."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from multiswipt.metrics import FIGURES
from multiswipt.orchestration.run.folder import read_json

#: Training-episode figures carry this prefix in cells.csv (the paper's reset evaluates there).
TRAIN_EP = "train_episode_"
# -- cells.csv and summary.csv ------------------------------------------------------------------


def cell_rows(
    study, out: Path, commands: list[dict[str, Any]] | None = None
) -> list[dict[str, Any]]:
    """One row per cell: its state and, when done, the code version that finished it (from
    ``commands``, study.json's) and every evaluation figure (held-out seeds, and the training
    episode under ``train.reset_seed`` with the ``train_episode_`` prefix)."""
    from multiswipt.orchestration.experiments.cells import cell_root, cell_run

    rows = []
    for c in study.cells:
        status, run = cell_run(cell_root(out, c))
        row: dict[str, Any] = {
            "scenario": c.scenario,
            "algorithm": c.algorithm,
            "learner": c.spec.agent.algorithm,
            "seed": c.seed,
            "status": status,
            "n_uavs": c.spec.fleet.n_uavs,
            "train_steps": c.spec.train.steps,
            "run": "" if run is None else str(run.relative_to(out)),
        }
        if run is not None and status == "done":
            m = read_json(run / "metrics.json")
            timing = read_json(run / "timing.json") if (run / "timing.json").exists() else {}
            row["train_wall_s"] = timing.get("train_wall_s")
            row["version"] = cell_version(commands or [], finished_at(run / "run.log"))
            fleet = m["eval"]["policy"]["fleet"] or {}
            row.update({k: fleet.get(k) for k in FIGURES})
            own = (m.get("eval_training_seed") or {}).get("policy", {}).get("fleet") or {}
            row.update({TRAIN_EP + k: own.get(k) for k in FIGURES if own})
        rows.append(row)
    return rows


def cell_columns(rows: list[dict[str, Any]]) -> list[str]:
    head = [
        "scenario",
        "algorithm",
        "learner",
        "seed",
        "status",
        "n_uavs",
        "train_steps",
        "train_wall_s",
        "version",
        "run",
    ]
    tail = [*FIGURES, *(TRAIN_EP + k for k in FIGURES)]
    have = {k for r in rows for k in r}
    return head + [k for k in tail if k in have]


def done_values(
    rows: list[dict[str, Any]], scenario: str, algorithm: str, figure: str
) -> dict[int, float]:
    """``{seed: value}`` of a figure over the done cells of one configuration."""
    return {
        int(r["seed"]): float(r[figure])
        for r in rows
        if r["scenario"] == scenario
        and r["algorithm"] == algorithm
        and r["status"] == "done"
        and r.get(figure) is not None
    }


def fmt_value(v: float) -> str:
    """A figure as the report writes it: one decimal, three below 10 (a Jain index, 5 uJ)."""
    return f"{v:.1f}" if abs(v) >= 10 else f"{v:.3f}"


def floor_seeds(
    rows: list[dict[str, Any]], scenario: str, algorithm: str, prefix: str = ""
) -> tuple[set[int], int]:
    """(the seeds whose batteries all end at the floor, the done cells) of one configuration,
    on one condition's figures (``prefix``): final Jain 1 with no terminal alive, the fairness of
    an emptied network."""
    done = [
        r
        for r in rows
        if r["scenario"] == scenario
        and r["algorithm"] == algorithm
        and r["status"] == "done"
        and r.get(prefix + "final_jain") not in (None, "")
    ]
    floor = {
        int(r["seed"])
        for r in done
        if float(r[prefix + "final_jain"]) > 1.0 - 1e-9 and float(r[prefix + "alive_share"]) == 0.0
    }
    return floor, len(done)


def floor_cells(
    rows: list[dict[str, Any]], scenario: str, algorithm: str, prefix: str = ""
) -> tuple[int, int]:
    """(cells whose batteries all end at the floor, done cells) of one configuration, on one
    condition's figures (``prefix``)."""
    floor, done = floor_seeds(rows, scenario, algorithm, prefix)
    return len(floor), done


def summary_rows(
    study, rows: list[dict[str, Any]], baselines: dict[str, dict[str, Any]]
) -> list[dict[str, Any]]:
    """Long format: per scenario, algorithm and figure the mean over seeds, its 95 % t-interval
    and n; the heuristics as references (their mean over the evaluation episodes, n blank)."""
    from multiswipt.orchestration.run.report import mean_interval

    figures = [k for k in cell_columns(rows) if k in FIGURES or k.startswith(TRAIN_EP)]
    out = []
    for name in study.scenarios:
        for label in study.spec.algorithms:
            for k in figures:
                v = np.array(list(done_values(rows, name, label, k).values()), float)
                # not clipped to the figure's range: a lower end below 0 says how wide it is
                m, lo, hi = mean_interval(v, (-math.inf, math.inf))
                out.append(
                    {
                        "scenario": name,
                        "algorithm": label,
                        "kind": "learner",
                        "figure": k,
                        "n": int(v.size),
                        "mean": m,
                        "ci95_low": lo,
                        "ci95_high": hi,
                        "std": float(v.std(ddof=1)) if v.size > 1 else None,
                    }
                )
        b = baselines.get(name, {})
        held_out = b.get("baselines", {})
        on_training = (b.get("training_episode") or {}).get("baselines", {})
        for prefix, found in (("", held_out), (TRAIN_EP, on_training)):
            for h, res in found.items():
                for k in FIGURES:
                    if k in res["fleet"]:
                        out.append(
                            {
                                "scenario": name,
                                "algorithm": h,
                                "kind": "heuristic",
                                "figure": prefix + k,
                                "n": "",
                                "mean": res["fleet"][k],
                                "ci95_low": "",
                                "ci95_high": "",
                                "std": "",
                            }
                        )
    return out


# -- time and code versions ---------------------------------------------------------------------

#: The run.log line that closes a finished cell: its stamp is when the cell was done.
_DONE_LINE = re.compile(r"^(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d)  status: done")


def finished_at(log: Path) -> float | None:
    """Epoch seconds of a cell's last ``status: done`` line in its run.log, if any."""
    from multiswipt.orchestration.experiments.cells import stamp_epoch

    if not log.exists():
        return None
    found = None
    for line in log.read_text(encoding="utf-8", errors="replace").splitlines():
        m = _DONE_LINE.match(line)
        if m:
            found = m.group(1)
    return None if found is None else stamp_epoch(found)


def cell_version(commands: list[dict[str, Any]], done_s: float | None) -> str:
    """The code version of the invocation under way when a cell finished ("" if unknown)."""
    from multiswipt.orchestration.experiments.cells import stamp_epoch

    if done_s is None:
        return ""
    version = ""
    for c in commands:  # in the order they ran
        if stamp_epoch(c["started"]) <= done_s:
            version = c["version"]
    return version


def logged_ends(commands: list[dict[str, Any]], out: Path) -> None:
    """Give each invocation without a recorded end (a process killed outright, or one under
    way) ``ended_logged``: the last stamp a cell's ``run.log`` in ``out`` wrote after its start
    and before the next invocation's, where there is one."""
    from multiswipt.orchestration.experiments.cells import stamp_epoch

    stamps = sorted(
        (stamp_epoch(line[:19]), line[:19])
        for log in out.glob("cells/*/*/*/*/run.log")
        for line in log.read_text(errors="replace").splitlines()
        if line[:4].isdigit() and line[4:5] == "-"
    )
    starts = [stamp_epoch(c["started"]) for c in commands]
    for k, c in enumerate(commands):
        if c.get("ended"):
            continue
        nxt = min((s for s in starts if s > starts[k]), default=float("inf"))
        inside = [stamp for at, stamp in stamps if starts[k] <= at < nxt]
        if inside:
            c["ended_logged"] = f"{inside[-1]} UTC"


def study_wall(commands: list[dict[str, Any]]) -> tuple[float, int, int]:
    """``(seconds, parts, parts without an end)`` over the invocations that trained: the union
    of their spans, each from its start to its recorded end (else to the last write of a cell's
    log in it, ``logged_ends``), so the time between parts does not count and parts that ran
    side by side (``--only`` in copies of the folder) count once."""
    from multiswipt.orchestration.experiments.cells import stamp_epoch

    timed = [c for c in commands if c.get("ended") or c.get("ended_logged")]
    spans = sorted(
        (stamp_epoch(c["started"]), stamp_epoch(c.get("ended") or c["ended_logged"])) for c in timed
    )
    wall, reached = 0.0, -float("inf")
    for start, end in spans:
        wall += max(end - max(start, reached), 0.0)
        reached = max(reached, end)
    return wall, len(timed), len(commands) - len(timed)
