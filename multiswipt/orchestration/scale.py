"""``multiswipt scale``: the same terminals re-partitioned for each UAV count, trained, evaluated.

Writes ``<root>/<scenario>__scale__<algo>__<sharing>__s<seed>__<time>/`` with ``scaling.csv``
(UAV count, seed, fleet and per-cluster figures, train wall seconds), one run folder per point
under ``points/``, and plots of each figure against the UAV count with 95 % t-intervals computed
from the seeds actually run. On the Ray backend every point is one Ray task.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from multiswipt.config import Scenario, scenario_from_dict, scenario_to_yaml
from multiswipt.orchestration import backends
from multiswipt.orchestration.run_dir import (
    UserError,
    atomic_write_text,
    create_unique_dir,
    write_csv,
)
from multiswipt.orchestration.training import STOP

#: Figures plotted against the UAV count (column, label).
PLOTTED = [("fleet_return", "fleet return"), ("fleet_mean_energy_uj", "fleet mean battery (uJ)"),
           ("fleet_jain", "fleet Jain fairness"), ("fleet_energy_total_j", "fleet energy (J)"),
           ("cluster_return_mean", "mean return per cluster"), ("train_wall_s", "training time (s)")]


@dataclass
class ScaleOutcome:
    run_dir: Path
    exit_code: int
    rows: list[dict[str, Any]]


def parse_counts(text: str) -> list[int]:
    """``"1,2,4"`` -> [1, 2, 4], with a one-line error for anything else."""
    try:
        counts = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise UserError(f"--uavs: {text[:40]!r} is not a comma-separated list of UAV counts") from None
    if not counts or min(counts) < 1:
        raise UserError(f"--uavs: {text[:40]!r} needs UAV counts >= 1")
    return sorted(set(counts))


def point_scenario(scenario: Scenario, n_uavs: int, seed_offset: int) -> Scenario:
    data = scenario.model_dump(mode="json")
    data["fleet"]["n_uavs"] = n_uavs
    data["train"]["seed"] = scenario.train.seed + seed_offset
    data["name"] = scenario.name
    return scenario_from_dict(data, source=f"scale point n={n_uavs}")


def scale_point(scenario: Scenario, points_dir: str) -> dict[str, Any]:
    """Run one point (a whole ``run`` on the local backend); its row of scaling.csv."""
    from multiswipt.orchestration.run import start_run

    outcome = start_run(scenario, points_dir, backend="local", quiet=True, plots=False)
    m = outcome.metrics
    row: dict[str, Any] = {"n_uavs": scenario.fleet.n_uavs, "seed": scenario.train.seed,
                           "status": outcome.status, "run": outcome.run_dir.name,
                           "train_wall_s": outcome.timing.get("train_wall_s", 0.0)}
    ev = m.get("eval")
    if ev:
        fleet = ev["policy"]["fleet"] or {}
        for k in ("return", "mean_energy_uj", "final_energy_uj", "jain", "energy_total_j",
                  "tasks_offloaded", "tasks_dropped"):
            row[f"fleet_{k}"] = fleet.get(k)
        cl = ev["policy"]["clusters"]
        for k in ("return", "mean_energy_uj", "jain"):
            vals = np.array([c[k] for c in cl])
            row[f"cluster_{k}_mean"] = float(vals.mean())
            row[f"cluster_{k}_min"] = float(vals.min())
            row[f"cluster_{k}_max"] = float(vals.max())
        for name, b in ev["baselines"].items():
            row[f"{name}_fleet_return"] = b["fleet"]["return"]
            row[f"{name}_fleet_mean_energy_uj"] = b["fleet"]["mean_energy_uj"]
    return row


def run_scale(scenario: Scenario, counts: list[int], seeds: int, out_root: str | Path,
              backend: str = "local", address: str | None = None, quiet: bool = False,
              console=None, plots: bool = True) -> ScaleOutcome:
    from multiswipt import report
    from multiswipt.orchestration.policies import check_agent

    n_terminals = scenario.layout.terminal_count
    too_many = [n for n in counts if n > n_terminals]
    if too_many:
        raise UserError(f"--uavs: {too_many[0]} UAVs for {n_terminals} terminals")
    points = [point_scenario(scenario, n, s) for n in counts for s in range(seeds)]
    check_agent(scenario)
    a = scenario.agent
    name = (f"{scenario.name}__scale__{a.algorithm}__{a.sharing}__s{scenario.train.seed}__"
            f"{time.strftime('%Y%m%d-%H%M%S')}")
    root = create_unique_dir(out_root, name)
    atomic_write_text(root / "scenario.yaml", scenario_to_yaml(scenario))
    points_dir = root / "points"
    points_dir.mkdir()
    calls = [((p, str(points_dir)), {}) for p in points]
    progress = None
    if not quiet and console is not None:
        console.print(f"scale: {len(points)} points ({', '.join(map(str, counts))} UAVs x {seeds} seed(s))")
        progress = console
    results = backends.run_points(scale_point, calls, backend, address)
    rows = []
    code = 0
    for p, r in zip(points, results):
        if isinstance(r, Exception):
            rows.append({"n_uavs": p.fleet.n_uavs, "seed": p.train.seed, "status": "failed",
                         "error": str(r).splitlines()[0] if str(r) else type(r).__name__})
            code = 1
        else:
            rows.append(r)
            if r["status"] != "done":
                code = 1
        if progress is not None:
            last = rows[-1]
            progress.print(f"  n={last['n_uavs']} seed={last['seed']}: {last['status']}"
                           + (f", fleet return {last['fleet_return']:.1f}" if last.get("fleet_return") is not None else ""))
    if STOP:
        code = 130
    write_csv(root / "scaling.csv", rows)
    ok = [r for r in rows if r.get("status") == "done"]
    if ok and plots:
        (root / "plots").mkdir()
        report.scaling_plots(ok, PLOTTED, root / "plots")
    if progress is not None:
        progress.print(f"scale folder: {root}")
    return ScaleOutcome(root, code, rows)
