"""``multiswipt scale``: the same terminals re-partitioned for each UAV count, trained, evaluated.

Writes ``<root>/<scenario>__scale__<algo>__<sharing>__s<seed>__<time>/`` with ``scaling.csv``
(UAV count, seed, fleet and per-cluster figures, train wall seconds), one run folder per point
under ``points/``, and plots of each figure against the UAV count with 95 % t-intervals computed
from the seeds actually run, clipped to each figure's range. The seeds of one UAV count train
together, as one batched learner over one env per seed (``seed_batch``), so their
``train_wall_s`` is the batch's; each seed is still its own run folder. On the local backend a
short warm-up run comes first, so the first count's time has no start-up in it; on the Ray backend
every UAV count is one Ray task (and pays its process's start-up).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from multiswipt.config import MAX_SEED, Scenario, scenario_from_dict, scenario_to_yaml
from multiswipt.orchestration import backends
from multiswipt.orchestration.errors import UserError
from multiswipt.orchestration.run.folder import (
    atomic_write_text,
    create_unique_dir,
    write_csv,
    write_json,
)
from multiswipt.orchestration.stop import STOP
from multiswipt.orchestration.storage import Storage

_ANY = (-np.inf, np.inf)
_POSITIVE = (0.0, np.inf)
#: Most training seeds per UAV count (``--seeds``).
MAX_SEEDS = 1000
#: Figures plotted against the UAV count (column, label, the range its interval is clipped to).
PLOTTED = [
    ("fleet_return", "fleet return (reward units)", _ANY),
    ("fleet_mean_energy_uj", "fleet mean battery (uJ)", _POSITIVE),
    ("fleet_jain", "fleet Jain fairness", (0.0, 1.0)),
    ("fleet_energy_total_j", "fleet energy (J)", _POSITIVE),
    ("cluster_return_mean", "mean return per cluster (reward units)", _ANY),
    ("train_wall_s", "training time (s)", _POSITIVE),
]
#: The rules drawn beside the learned fleet's figures (their columns are ``<rule>_<figure>``).
REFERENCES = {"fleet_return": ("triage", "oracle"), "fleet_mean_energy_uj": ("triage", "oracle")}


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
        raise UserError(
            f"--uavs: {text[:40]!r} is not a comma-separated list of UAV counts"
        ) from None
    if not counts or min(counts) < 1:
        raise UserError(f"--uavs: {text[:40]!r} needs UAV counts >= 1")
    return sorted(set(counts))


def parse_seeds(text: str, first: int) -> list[int]:
    """``--seeds``: a count (``"3"``: ``first``, ``first + 1``, ``first + 2``) or a
    comma-separated list of training seeds (``"0,5,9"``); at most ``MAX_SEEDS`` of them, each
    in ``0..MAX_SEED``."""
    try:
        values = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise UserError(
            f"--seeds: {text[:40]!r} is neither a count nor a comma-separated list of seeds"
        ) from None
    if "," not in text:
        if len(values) != 1 or not 1 <= values[0] <= MAX_SEEDS:
            raise UserError(
                f"--seeds: {text[:40]!r} needs a count in 1..{MAX_SEEDS} (or a list such as 0,5,9)"
            )
        if first + values[0] - 1 > MAX_SEED:
            raise UserError(f"--seeds: {values[0]} seeds from train.seed={first} pass {MAX_SEED}")
        return [first + k for k in range(values[0])]
    if not values or min(values) < 0 or max(values) > MAX_SEED or len(set(values)) != len(values):
        raise UserError(f"--seeds: {text[:40]!r} needs distinct seeds in 0..{MAX_SEED}")
    if len(values) > MAX_SEEDS:
        raise UserError(f"--seeds: {len(values)} seeds, at most {MAX_SEEDS}")
    return values


def point_scenario(scenario: Scenario, n_uavs: int, seed: int) -> Scenario:
    data = scenario.model_dump(mode="json")
    data["fleet"]["n_uavs"] = n_uavs
    data["train"]["seed"] = seed
    data["name"] = scenario.name
    return scenario_from_dict(data, source=f"scale point n={n_uavs}")


def scale_seeds(scenarios: list[Scenario], points_dir: Path) -> list[dict[str, Any]]:
    """The points of one UAV count, one per training seed, trained together as one batched
    learner over one env per seed where the algorithm allows (``seed_batch``), each evaluated
    as its own run in ``points_dir``; their rows of scaling.csv."""
    from multiswipt.orchestration.run.seed_batch import resume_seed_batch, run_seed_batch

    stopped = stopped_runs(scenarios, Path(points_dir))
    if stopped is not None:  # ``scale --resume`` of a count whose batch a stop interrupted
        outcomes = resume_seed_batch(stopped, quiet=True, plots=False)
    else:
        outcomes = run_seed_batch(scenarios, points_dir, quiet=True, plots=False)
    return [point_row(sc, o) for sc, o in zip(scenarios, outcomes, strict=True)]


def stopped_runs(scenarios: list[Scenario], points_dir: Path) -> list[Path] | None:
    """The unfinished run folder of every point in ``points_dir`` (the newest of each, made
    with the point's scenario), or None unless every point has one."""
    from multiswipt.config import load_scenario
    from multiswipt.orchestration.run.folder import run_status

    found: dict[tuple[int, int], Path] = {}
    for run_dir in sorted(points_dir.iterdir()) if points_dir.is_dir() else []:
        if not (run_dir / "scenario.yaml").is_file():
            continue
        if run_status(run_dir) in ("done", "failed", "partial", "missing"):
            continue
        found[_key(load_scenario(run_dir / "scenario.yaml"))] = run_dir  # the later one wins
    runs = [found.get(_key(sc)) for sc in scenarios]
    if any(r is None for r in runs):
        return None
    same = all(
        load_scenario(r / "scenario.yaml").model_dump() == sc.model_dump()
        for r, sc in zip(runs, scenarios, strict=True)
        if r is not None
    )
    return [r for r in runs if r is not None] if same else None


class _ScalePoint:
    """One UAV count's points as a task (``scale_seeds``) in the folder the backend gives it
    (``points/``, or its copy on a Ray task's node): an error of the points, other than the
    user's, is its result, so one count's failure leaves the others' rows."""

    def __call__(self, scenarios: list[Scenario], folder: Path) -> list[dict[str, Any]] | Exception:
        try:
            return scale_seeds(scenarios, folder)
        except UserError:
            raise
        except Exception as err:  # reported per point
            return err


def point_row(scenario: Scenario, outcome: Any) -> dict[str, Any]:
    """A point's row of scaling.csv from its run outcome."""
    m = outcome.metrics
    row: dict[str, Any] = {
        "n_uavs": scenario.fleet.n_uavs,
        "seed": scenario.train.seed,
        "status": outcome.status,
        "run": outcome.run_dir.name,
        "train_wall_s": outcome.timing.get("train_wall_s", 0.0),
    }
    ev = m.get("eval")
    if ev:
        fleet = ev["policy"]["fleet"] or {}
        for k in (
            "return",
            "mean_energy_uj",
            "final_energy_uj",
            "jain",
            "energy_total_j",
            "tasks_offloaded",
            "tasks_dropped",
        ):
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
        row.update(_against_triage(m))
    return row


def _against_triage(metrics: dict[str, Any]) -> dict[str, Any]:
    """A point's margins over ``triage`` with their paired 95 % intervals, as flown and, with
    ``eval.choice``, the clusters the rule flies and the learned policy in every cluster."""
    from multiswipt.orchestration.run.choice import rule_clusters
    from multiswipt.orchestration.run.evaluation import RULE

    row: dict[str, Any] = {}
    for prefix, key in (("", "margins"), ("alone_", "margins_alone")):
        m = (metrics.get(key) or {}).get(RULE)
        if key == "margins_alone" and m is None and "choice" in metrics:
            m = (metrics.get("margins") or {}).get(RULE)  # the policy flies every cluster
        if m is None:
            continue
        for fig in ("return", "mean_energy_uj"):
            row[f"{prefix}vs_triage_{fig}"] = m[fig]
            row[f"{prefix}vs_triage_{fig}_ci95"] = m.get(f"{fig}_ci95")
    if "choice" in metrics:
        row["triage_clusters"] = " ".join(map(str, rule_clusters(metrics["choice"])))
    return row


def warm_up(scenario: Scenario) -> None:
    """A short throw-away run in this process before the timed points, so that the first point's
    training time holds none of the one-off start-up (compiled slot loaded, torch's first
    forward and backward passes) the later points do not pay."""
    import tempfile

    from multiswipt.orchestration.run.policies import hyperparameter_names
    from multiswipt.orchestration.run.runner import start_run

    horizon = scenario.physics.horizon_slots
    data = scenario.model_dump(mode="json")
    names = set(hyperparameter_names(scenario))
    hp = dict(data["agent"]["hyperparameters"])
    if "learning_starts" in names:
        hp["learning_starts"] = horizon  # updates in the second episode
    if "n_steps" in names:
        hp.update(n_steps=horizon, batch_size=horizon)
    # no demonstrations: their play and cloning are minutes of one-off work, not start-up
    for key in [k for k in hp if k.startswith("demo")]:
        del hp[key]
    data["agent"]["hyperparameters"] = hp
    data["train"].update(
        steps=2 * horizon, eval_interval=0, checkpoint_interval=0, tensorboard=False
    )
    data["eval"].update(episodes=1, seeds=None, baselines=[])
    with tempfile.TemporaryDirectory(prefix="multiswipt-warm-up-") as tmp:
        start_run(
            scenario_from_dict(data, source="scale warm-up"),
            tmp,
            backend="local",
            quiet=True,
            plots=False,
        )


def _checked_points(scenario: Scenario, counts: list[int], seeds: list[int]) -> list[Scenario]:
    """Every (UAV count, seed) point's scenario, count-major; refused before anything is
    written when a count has more UAVs than terminals or a point's plan (its learners, budget
    and memory, which depend on the UAV count and not on the seed) does not hold."""
    from multiswipt.orchestration.run.plan import plan_run

    n_terminals = scenario.layout.terminal_count
    too_many = [n for n in counts if n > n_terminals]
    if too_many:
        raise UserError(f"--uavs: {too_many[0]} UAVs for {n_terminals} terminals")
    points = [point_scenario(scenario, n, s) for n in counts for s in seeds]
    for i in range(0, len(points), len(seeds)):
        plan_run(points[i])
    return points


def _scale_folder(
    scenario: Scenario, out_root: str | Path, counts: list[int], seeds: list[int]
) -> Path:
    """A new scale folder under ``out_root`` holding the scenario, ``scale.json`` (the UAV
    counts and seeds, for ``--resume``) and an empty ``points/``."""
    a = scenario.agent
    name = (
        f"{scenario.name}__scale__{a.algorithm}__{a.sharing}__s{scenario.train.seed}__"
        f"{time.strftime('%Y%m%d-%H%M%S')}"
    )
    root = create_unique_dir(out_root, name)
    atomic_write_text(root / "scenario.yaml", scenario_to_yaml(scenario))
    write_json(root / "scale.json", {"uavs": counts, "seeds": seeds})
    (root / "points").mkdir()
    return root


def _per_point(
    by_count: list[list[Scenario]], outcomes: list[backends.Outcome]
) -> list[dict[str, Any] | Exception]:
    """The backend's outcome of each UAV count spread over its points: their rows, or the
    count's error for every one of them."""
    results: list[Any] = []
    for group, o in zip(by_count, outcomes):
        res = o.value if o.status == "done" else RuntimeError(o.error or o.status)
        results += res if isinstance(res, list) else [res] * len(group)
    return results


def _failed_row(point: Scenario, err: Exception) -> dict[str, Any]:
    """The row of scaling.csv of a point that raised: its first line says why."""
    return {
        "n_uavs": point.fleet.n_uavs,
        "seed": point.train.seed,
        "status": "failed",
        "error": str(err).splitlines()[0] if str(err) else type(err).__name__,
    }


def _point_line(row: dict[str, Any]) -> str:
    """A point's line on the console: its status, and its fleet return when it has one."""
    fleet_return = row.get("fleet_return")
    return f"  n={row['n_uavs']} seed={row['seed']}: {row['status']}" + (
        f", fleet return {fleet_return:.1f}" if fleet_return is not None else ""
    )


def run_scale(
    scenario: Scenario,
    counts: list[int],
    seeds: list[int],
    out_root: str | Path,
    backend: str = "local",
    address: str | None = None,
    quiet: bool = False,
    console=None,
    plots: bool = True,
    resume: Path | None = None,
    storage: str | None = None,
) -> ScaleOutcome:
    """Train and evaluate every (UAV count, seed) point into a new scale folder, or, with
    ``resume``, into that folder, keeping the UAV counts whose points all finished there;
    ``storage``: where the Ray tasks keep their checkpoints while they run (``--storage``)."""
    points = _checked_points(scenario, counts, seeds)
    root = resume if resume is not None else _scale_folder(scenario, out_root, counts, seeds)
    points_dir = root / "points"
    kept = finished_rows(points_dir) if resume is not None else {}
    by_count = [[p for p in points if p.fleet.n_uavs == n] for n in counts]
    todo = [g for g in by_count if any(_key(p) not in kept for p in g)]
    shown = console if not quiet else None  # the console the points are reported on, if any
    if shown is not None:
        shown.print(
            f"scale: {len(points)} points ({', '.join(map(str, counts))} UAVs "
            f"x seeds {', '.join(map(str, seeds))})"
            + (f"; {len(by_count) - len(todo)} UAV count(s) finished before" if kept else "")
        )
    where = backends.backend(backend, address)
    if where.in_process and todo:
        warm_up(todo[0][0])
    # a Ray task is sent the runs of its count that a stop left unfinished (to resume)
    sent = [stopped_runs(g, points_dir) or [] for g in todo]
    outcomes = where.map(
        _ScalePoint(),
        todo,
        labels=[f"n{g[0].fleet.n_uavs}" for g in todo],
        folders=[backends.TaskFolder(points_dir, tuple(r.name for r in s)) for s in sent],
        storage=None if storage is None else Storage(storage).child(root.name),
    )
    fresh = dict(zip([_key(p) for g in todo for p in g], _per_point(todo, outcomes)))
    rows = []
    code = 0
    for p in points:
        r = fresh[_key(p)] if _key(p) in fresh else kept[_key(p)]
        rows.append(_failed_row(p, r) if isinstance(r, Exception) else r)
        if rows[-1]["status"] != "done":
            code = 1
        if shown is not None:
            shown.print(_point_line(rows[-1]))
    if STOP:
        code = 130
    if storage is not None and code == 0:  # every point is here: nothing left to resume
        backends.forget(Storage(storage).child(root.name))
    _write_results(root, scenario, rows, plots)
    if shown is not None:
        shown.print(f"scale folder: {root}")
    return ScaleOutcome(root, code, rows)


def scale_inputs(
    scenario: Path | None,
    overrides: list[str] | None,
    uavs: str,
    seeds: str,
    resume: Path | None,
) -> tuple[Scenario, list[int], list[int]]:
    """``scale``'s scenario, UAV counts and seeds: from the arguments, or (``resume``) from the
    scale folder; a one-line ``UserError`` for a wrong combination."""
    if resume is not None:
        if scenario is not None or overrides:
            raise UserError("--resume: give the scale folder only (its scenario.yaml, scale.json)")
        return resumed_scale(resume)
    if scenario is None:
        raise UserError("scale: missing SCENARIO (or --resume SCALE_DIR)")
    from multiswipt.config import load_scenario

    sc = load_scenario(scenario, overrides or [])
    return sc, parse_counts(uavs), parse_seeds(seeds, sc.train.seed)


def resumed_scale(root: Path) -> tuple[Scenario, list[int], list[int]]:
    """The scenario, UAV counts and seeds of the scale folder ``root`` (``--resume``)."""
    import json

    from multiswipt.config import load_scenario

    spec = root / "scale.json"
    if not spec.is_file() or not (root / "points").is_dir():
        raise UserError(f"{root}: not a scale folder (no scale.json and points/)")
    try:
        data = json.loads(spec.read_text())
        counts, seeds = [int(n) for n in data["uavs"]], [int(s) for s in data["seeds"]]
    except (ValueError, KeyError, TypeError) as err:
        raise UserError(f"{spec}: unreadable ({type(err).__name__}: {err})") from None
    return load_scenario(root / "scenario.yaml"), counts, seeds


def _key(point: Scenario) -> tuple[int, int]:
    return point.fleet.n_uavs, point.train.seed


def _write_results(root: Path, scenario: Scenario, rows: list[dict[str, Any]], plots: bool) -> None:
    """scaling.csv, report.md and (``plots``) the plots of the finished points."""
    from multiswipt.orchestration.experiments.scale_report import scale_report
    from multiswipt.orchestration.run import report

    write_csv(root / "scaling.csv", rows)
    ok = [r for r in rows if r.get("status") == "done"]
    budget = (
        f"`{scenario.agent.algorithm}`, {scenario.agent.sharing}, {scenario.train.steps} env "
        f"steps per UAV, {scenario.eval.split} seeds {scenario.eval.seed_list[0]}-"
        f"{scenario.eval.seed_list[-1]}."
    )
    from multiswipt.orchestration.run.tables import rule_help

    if rule_help(scenario):
        budget += f" A rule helps the fleet: {rule_help(scenario)}."
    atomic_write_text(
        root / "report.md", scale_report(rows, f"Scaling: {scenario.name} over UAV count", budget)
    )
    if ok and plots:
        (root / "plots").mkdir(exist_ok=True)
        report.scaling_plots(ok, PLOTTED, root / "plots", references=REFERENCES)


def finished_rows(points_dir: Path) -> dict[tuple[int, int], dict[str, Any]]:
    """``{(UAV count, seed): row}`` of the points that finished in ``points_dir`` (the newest
    run folder of each), read back from their run folders."""
    import json
    from types import SimpleNamespace

    from multiswipt.config import load_scenario

    found: dict[tuple[int, int], tuple[str, dict[str, Any]]] = {}
    for run_dir in sorted(points_dir.iterdir()) if points_dir.is_dir() else []:
        metrics_path = run_dir / "metrics.json"
        if not metrics_path.is_file():
            continue
        metrics = json.loads(metrics_path.read_text())
        if metrics.get("status") != "done":
            continue
        sc = load_scenario(run_dir / "scenario.yaml")
        timing_path = run_dir / "timing.json"
        timing = json.loads(timing_path.read_text()) if timing_path.is_file() else {}
        outcome = SimpleNamespace(metrics=metrics, status="done", run_dir=run_dir, timing=timing)
        # Folder names end in their start time, so the later folder of a point wins.
        found[_key(sc)] = (run_dir.name, point_row(sc, outcome))
    return {k: row for k, (_, row) in found.items()}
