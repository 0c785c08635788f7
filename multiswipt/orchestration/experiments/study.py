"""``multiswipt study``: a grid of scenarios x algorithms (or named variants) x training seeds,
every cell trained and evaluated exactly as ``multiswipt run`` does, then one report.

Study folder::

    study.yaml                  the study as resolved (``--set`` applied)
    study.json                  the commands that worked on it, code versions, cell count
    baselines/<scenario>.json   the heuristics, evaluated once per scenario on the cells' seeds
    cells/<scenario>/<algorithm>/s<seed>/<run folder>/   one ``run`` folder per cell
    report.md, cells.csv, summary.csv, plots/            written by ``experiments.report``

A cell's state is read off its run folder (``run.json``): ``done`` / ``failed`` / ``partial``
cells are finished and never run again (``--only`` re-makes chosen ones); a cell left
``running`` or ``interrupted`` resumes from its last checkpoint (``resume_run``); a cell with
no run folder starts (``start_run``). Cells evaluate with no baselines of their own: the
heuristics of a scenario are evaluated once, on the same seeds, and shared by its cells.
"""

from __future__ import annotations

import contextlib
import copy
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import Field, ValidationError, field_validator, model_validator

from multiswipt.config import (
    LEARNERS,
    Scenario,
    ScenarioError,
    _deep_merge,
    _format_error,
    _key_text,
    _Section,
    apply_overrides,
    did_you_mean,
    read_scenario_file,
    scenario_from_dict,
)
from multiswipt.orchestration import backends
from multiswipt.orchestration.errors import UserError
from multiswipt.orchestration.experiments.cells import (
    FINISHED,
    cell_root,
    cell_run,
    code_version,
    duration_text,
    now_stamp,
)
from multiswipt.orchestration.run.folder import atomic_write_text, read_json, write_json

#: Where shipped scenarios live (a name in ``scenarios:`` is ``<name>.yaml`` here).
SHIPPED_SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
#: Cell states that are finished: never run again unless ``--only`` chooses them.
ONLY_KEYS = ("scenario", "algorithm", "seed")


class VariantSpec(_Section):
    """A named agent override: ``sac_sk_w1: {algorithm: sac_sk, hyperparameters: {window: 1}}``."""

    algorithm: str = Field(..., description="the learner this variant configures")
    sharing: str | None = None
    profile: str | None = None
    id_in_obs: bool | None = None
    hyperparameters: dict[str, Any] = Field(default_factory=dict)

    @field_validator("algorithm")
    @classmethod
    def _learner(cls, v: str) -> str:
        if v not in LEARNERS:
            raise ValueError(f"unknown algorithm {v!r} (choose from {', '.join(LEARNERS)})")
        return v


class ReportSpec(_Section):
    """What the report compares besides the paper's claims."""

    comparisons: list[tuple[str, str]] = Field(
        default_factory=list, description="pairs [a, b] of algorithms: a's paired difference to b")


class StudySpec(_Section):
    """A whole study file."""

    name: str = "study"
    scenarios: list[str] = Field(..., min_length=1, description="scenario files or shipped names")
    algorithms: list[str] = Field(..., min_length=1, description="learners or variant names")
    variants: dict[str, VariantSpec] = Field(default_factory=dict)
    seeds: int | list[int] = Field(1, description="a count (0 .. n-1) or a list of training seeds")
    train: dict[str, Any] = Field(default_factory=dict, description="train overrides, every cell")
    agent: dict[str, Any] = Field(default_factory=dict, description="agent overrides, every cell")
    eval: dict[str, Any] = Field(default_factory=dict, description="eval overrides, every cell")
    report: ReportSpec = Field(default_factory=ReportSpec)

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v: int | list[int]) -> int | list[int]:
        if isinstance(v, int) and v < 1:
            raise ValueError("a count of seeds must be >= 1")
        if isinstance(v, list) and (not v or min(v) < 0 or len(set(v)) != len(v)):
            raise ValueError("a list of seeds needs distinct seeds >= 0")
        return v

    @model_validator(mode="after")
    def _names(self) -> StudySpec:
        known = [*LEARNERS, *self.variants]
        for a in self.algorithms:
            if a not in known:
                raise ValueError(f"@algorithms: unknown algorithm {a!r}{did_you_mean(a, known)} "
                                 f"(a learner: {', '.join(LEARNERS)}; or a name under variants)")
        if len(set(self.algorithms)) != len(self.algorithms):
            raise ValueError("@algorithms: an algorithm is listed twice")
        for a, b in self.report.comparisons:
            for x in (a, b):
                if x not in self.algorithms:
                    raise ValueError(f"@report.comparisons: {x!r} is not in algorithms")
        return self

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.seeds)) if isinstance(self.seeds, int) else list(self.seeds)

    def base_algorithm(self, label: str) -> str:
        """The learner behind ``label`` (a variant's algorithm, or the label itself)."""
        return self.variants[label].algorithm if label in self.variants else label


@dataclass(frozen=True)
class Cell:
    """One (scenario, algorithm, seed) of the grid, with its resolved scenario."""

    scenario: str
    algorithm: str
    seed: int
    spec: Scenario

    @property
    def key(self) -> str:
        return f"{self.scenario}/{self.algorithm}/s{self.seed}"


@dataclass
class SeedOutcome:
    """What the training of one seed of a configuration ended with."""

    status: str
    run_dir: Path | None
    wall_s: float = 0.0


@dataclass
class CellResult:
    """A cell and how its training ended."""

    cell: Cell
    outcome: SeedOutcome


@dataclass
class Study:
    """A loaded study: its spec, source, the base scenario of each name, every cell."""

    spec: StudySpec
    source: Path
    scenarios: dict[str, Scenario]
    cells: list[Cell]
    raw: dict[str, Any] = field(default_factory=dict)


# -- loading ------------------------------------------------------------------------------------

def _study_error(err: ValidationError, source: str) -> ScenarioError:
    """``_format_error``'s one line, with the nearest key of the study's own sections."""
    first = err.errors()[0]
    loc = [_key_text(p) for p in first["loc"]]
    if first["type"] == "extra_forbidden" and loc:
        model = {"variants": VariantSpec, "report": ReportSpec}.get(loc[0], StudySpec)
        keys = list(model.model_fields) if len(loc) > 1 or model is StudySpec else []
        return ScenarioError(f"{source}: {'.'.join(loc)}: unknown key"
                             f"{did_you_mean(loc[-1], keys)}")
    return ScenarioError(_format_error(err, source))


def _scenario_path(entry: str, study_dir: Path) -> Path:
    """A ``scenarios:`` entry: a file (relative to the study file), else a shipped name."""
    if entry.endswith((".yaml", ".yml")) or "/" in entry:
        p = Path(entry)
        return p if p.is_absolute() else study_dir / p
    return SHIPPED_SCENARIOS / f"{entry}.yaml"


def _agent_section(spec: StudySpec, label: str) -> dict[str, Any]:
    """The agent overrides of a cell: the study's ``agent``, then the variant's (hyperparameters
    merged key by key)."""
    out = copy.deepcopy(spec.agent)
    if label in spec.variants:
        v = spec.variants[label].model_dump(exclude_none=True)
        out = _deep_merge(out, v)
    out["algorithm"] = spec.base_algorithm(label)
    return out


def cell_scenario_data(base: dict[str, Any], spec: StudySpec, label: str, seed: int
                       ) -> dict[str, Any]:
    """The raw scenario of a cell: the scenario file, the study's sections, the variant, the
    seed; no baselines (the study evaluates them once per scenario)."""
    data = copy.deepcopy(base)
    for section in ("train", "eval"):
        data[section] = _deep_merge(data.get(section) or {}, getattr(spec, section))
    agent = copy.deepcopy(data.get("agent") or {})
    ours = _agent_section(spec, label)
    if agent.get("algorithm") != ours["algorithm"] and agent.get("hyperparameters"):
        # The scenario's hyperparameters were written for another learner: keep those this
        # one has too (learning_starts, gamma ...), so every algorithm gets the same.
        names = _hyperparameter_names(ours["algorithm"])
        agent["hyperparameters"] = {k: v for k, v in agent["hyperparameters"].items() if k in names}
    data["agent"] = _deep_merge(agent, ours)
    data["train"]["seed"] = seed
    return data


def _hyperparameter_names(algorithm: str) -> set[str]:
    import dataclasses

    from agents.config import REGISTRY

    return {f.name for f in dataclasses.fields(REGISTRY[algorithm].config)}


def without_baselines(scenario: Scenario) -> Scenario:
    data = scenario.model_dump(mode="json")
    data["eval"]["baselines"] = []
    return Scenario.model_validate(data)


def load_study(path: str | Path, overrides: list[str] | None = None) -> Study:
    """Read, override (``--set``) and validate a study file and every cell's scenario."""
    source = Path(path)
    raw = read_scenario_file(source)  # the same one-line errors for a missing or bad file
    raw.setdefault("name", source.stem)
    if overrides:
        raw = apply_overrides(raw, overrides)
    try:
        spec = StudySpec.model_validate(raw)
    except ValidationError as err:
        raise _study_error(err, str(source)) from None
    scenarios: dict[str, Scenario] = {}
    bases: dict[str, dict[str, Any]] = {}
    for entry in spec.scenarios:
        p = _scenario_path(entry, source.parent)
        if not p.exists():
            where = f"no such file {p}" if p.parent != SHIPPED_SCENARIOS else (
                f"no such scenario file or shipped scenario (shipped: "
                f"{', '.join(sorted(x.stem for x in SHIPPED_SCENARIOS.glob('*.yaml')))})")
            raise ScenarioError(f"{source}: scenarios: {entry!r}: {where}")
        data = read_scenario_file(p)
        name = str(data.get("name", p.stem))
        if name in bases:
            raise ScenarioError(f"{source}: scenarios: two scenarios are named {name!r}")
        bases[name] = data
    cells = []
    for name, base in bases.items():
        for label in spec.algorithms:
            for seed in spec.seed_list:
                data = cell_scenario_data(base, spec, label, seed)
                sc = scenario_from_dict(data, source=f"{source}: cell {name}/{label}/s{seed}")
                cells.append(Cell(name, label, seed, sc))
        # The scenario the heuristics see: the study's sections, the scenario's own baselines.
        scenarios[name] = scenario_from_dict(cell_scenario_data(base, spec, spec.algorithms[0],
                                                                spec.seed_list[0]),
                                             source=f"{source}: scenario {name}")
    _check_cells(cells, source)
    return Study(spec, source, scenarios, cells, raw)


def _check_cells(cells: list[Cell], source: Path) -> None:
    """Hyperparameter names and budgets of every configuration (the seed changes neither),
    before anything trains."""
    from multiswipt.orchestration.run.policies import check_agent, check_budget

    for c in {(c.scenario, c.algorithm): c for c in cells}.values():
        try:
            check_agent(c.spec)
            check_budget(c.spec, c.spec.fleet.n_uavs)
        except UserError as err:
            raise ScenarioError(f"{source}: cell {c.key}: {err}") from None


def parse_only(text: str | None, study: Study) -> list[Cell] | None:
    """``--only scenario=a,algorithm=sac,algorithm=td3,seed=1``: the cells matching every key
    (a key given twice matches either value); None without ``--only``."""
    if text is None:
        return None
    wanted: dict[str, set[str]] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, sep, value = part.partition("=")
        if not sep or key not in ONLY_KEYS or not value:
            raise UserError(f"--only: {part!r} is not KEY=VALUE with KEY one of {', '.join(ONLY_KEYS)}")
        wanted.setdefault(key, set()).add(value.removeprefix("s") if key == "seed" else value)
    known = {"scenario": {c.scenario for c in study.cells},
             "algorithm": {c.algorithm for c in study.cells},
             "seed": {str(c.seed) for c in study.cells}}
    for key, values in wanted.items():
        for v in values - known[key]:
            raise UserError(f"--only: {key}={v} is not in the study (choose from "
                            f"{', '.join(sorted(known[key]))})")
    return [c for c in study.cells
            if all(str({"scenario": c.scenario, "algorithm": c.algorithm, "seed": c.seed}[k]) in v
                   for k, v in wanted.items())]


# -- cells on disk ------------------------------------------------------------------------------

def _first_difference(a: Any, b: Any, path: str = "") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            d = _first_difference(a.get(k), b.get(k), f"{path}.{k}" if path else k)
            if d:
                return d
        return None
    return None if a == b else f"{path}: {b!r} there, {a!r} now"


def check_same_settings(cell: Cell, run: Path) -> None:
    """A cell's existing run must have been made with the cell's settings now."""
    from multiswipt.config import load_scenario

    then = load_scenario(run / "scenario.yaml").model_dump(mode="json")
    now = without_baselines(cell.spec).model_dump(mode="json")
    diff = _first_difference(now, then)
    if diff:
        raise UserError(f"cell {cell.key}: its run {run} was made with other settings ({diff}); "
                        f"use another --out, or --only to re-make it")


# -- training -----------------------------------------------------------------------------------

def _train_configuration(scenarios: list[Scenario], roots: list[Path],
                         on_cell=None) -> list[SeedOutcome | None]:
    """Train and evaluate the seeds of one (scenario, algorithm) configuration: one scenario and
    one cell folder per seed in, one ``(status, run folder, wall s)`` per seed out (None for a
    seed not reached because a signal stopped the study). Each seed resumes its run when one is
    left unfinished in its folder, else starts one. ``on_cell(i, None)`` is called as seed i
    starts and ``on_cell(i, outcome)`` as it ends. Seeds with no run yet train together as one
    batch (``seed_batch``) when the configuration allows; the others one after another."""
    from multiswipt.orchestration.run.runner import resume_run, start_run
    from multiswipt.orchestration.run.seed_batch import batchable, run_seed_batch
    from multiswipt.orchestration.stop import STOP

    out: list[SeedOutcome | None] = []
    # seeds with no run yet train together, as one batched learner over one env per seed
    fresh = [i for i, root in enumerate(roots) if cell_run(root)[1] is None]
    batched: dict[int, SeedOutcome] = {}
    if len(fresh) > 1 and not STOP and batchable([scenarios[i] for i in fresh]):
        for i in fresh:
            roots[i].mkdir(parents=True, exist_ok=True)
            if on_cell is not None:
                on_cell(i, None)
        t0 = time.perf_counter()
        outcomes = run_seed_batch([without_baselines(scenarios[i]) for i in fresh],
                                  [roots[i] for i in fresh], quiet=True, plots=False)
        wall = time.perf_counter() - t0  # the batch's: every seed trained in it
        for i, outcome in zip(fresh, outcomes, strict=True):
            batched[i] = SeedOutcome(outcome.status, outcome.run_dir, wall)
    for sc, root in zip(scenarios, roots, strict=True):
        if len(out) in batched:
            out.append(batched[len(out)])
            if on_cell is not None:
                on_cell(len(out) - 1, out[-1])
            continue
        if STOP:
            out.append(None)
            continue
        if on_cell is not None:
            on_cell(len(out), None)
        t0 = time.perf_counter()
        status, run = cell_run(root)
        if run is not None and status not in FINISHED:
            outcome = resume_run(run, quiet=True, plots=False)
        else:
            root.mkdir(parents=True, exist_ok=True)
            outcome = start_run(without_baselines(sc), root, quiet=True, plots=False)
        out.append(SeedOutcome(outcome.status, outcome.run_dir, time.perf_counter() - t0))
        if on_cell is not None:
            on_cell(len(out) - 1, out[-1])
    return out


def evaluate_study_baselines(study: Study, out: Path) -> dict[str, dict[str, Any]]:
    """Each scenario's heuristics on the cells' evaluation seeds (and on the training episode
    with ``train.reset_seed``), computed once and kept in ``baselines/<scenario>.json``."""
    from multiswipt.network import build_network
    from multiswipt.orchestration.run.evaluation import evaluate_baselines

    found = {}
    (out / "baselines").mkdir(parents=True, exist_ok=True)
    for name, sc in study.scenarios.items():
        path = out / "baselines" / f"{name}.json"
        key = {"eval": sc.eval.model_dump(mode="json"), "reset_seed": sc.train.reset_seed,
               "scenario": {k: v for k, v in sc.model_dump(mode="json").items()
                            if k not in ("agent", "train", "eval")}}
        if path.exists():
            old = read_json(path)
            if old.get("key") == key:
                found[name] = old
                continue
        network = build_network(sc)
        seeds = sc.eval.seed_list
        res: dict[str, Any] = {"key": key, "seeds": seeds, "n_uavs": network.n_uavs,
                               "baselines": {n: {"fleet": r["fleet"]} for n, r in
                                             evaluate_baselines(sc, network, seeds).items()}}
        if sc.train.reset_seed is not None:
            res["training_episode"] = {
                "seeds": [sc.train.reset_seed],
                "baselines": {n: {"fleet": r["fleet"]} for n, r in
                              evaluate_baselines(sc, network, [sc.train.reset_seed]).items()}}
        write_json(path, res)
        found[name] = res
    return found


class StudyProgress:
    """Plain lines: cells done of the total, the running cell, an ETA from this session's cells."""

    def __init__(self, total: int, done: int, parallel: int, emit=None) -> None:
        self.total, self.done, self.parallel = total, done, max(parallel, 1)
        self.walls: list[float] = []
        self.emit = emit or (lambda s: print(s, file=sys.stderr, flush=True))

    def eta(self) -> str:
        if not self.walls:
            return "ETA after the first cell"
        left = (self.total - self.done) * (sum(self.walls) / len(self.walls)) / self.parallel
        return f"ETA {duration_text(left)}"

    def start(self, key: str) -> None:
        self.emit(f"[{self.done}/{self.total}] running {key} ({self.eta()})")

    def finish(self, key: str, status: str, wall_s: float) -> None:
        self.done += 1
        self.walls.append(wall_s)
        self.emit(f"[{self.done}/{self.total}] {key}: {status} in {duration_text(wall_s)} ({self.eta()})")


@dataclass
class StudyOutcome:
    out: Path
    exit_code: int
    results: list[CellResult]
    states: dict[str, str]


def _cells_done(study: Study, out: Path) -> int:
    """How many of the study's cells have a finished (done) run in ``out`` now."""
    return sum(cell_run(cell_root(out, c))[0] == "done" for c in study.cells)


def _configurations(cells: list[Cell]) -> list[list[Cell]]:
    groups: dict[tuple[str, str], list[Cell]] = {}
    for c in cells:
        groups.setdefault((c.scenario, c.algorithm), []).append(c)
    return list(groups.values())


def run_study(study: Study, out: str | Path, *, only: list[Cell] | None = None,
              backend: str = "local", address: str | None = None, report_only: bool = False,
              command: str | None = None, emit=None) -> StudyOutcome:
    """Train the cells still to do (or the ``only`` ones, anew), then write the report."""
    from multiswipt.orchestration.run.folder import check_root
    from multiswipt.orchestration.stop import STOP

    out = check_root(out)
    STOP.clear()
    with _lock(out):
        return _run_locked(study, out, only=only, backend=backend, address=address,
                           report_only=report_only, command=command, emit=emit)


@contextlib.contextmanager
def _lock(out: Path):
    """One study process per folder: an exclusive ``flock`` on ``.lock`` (the kernel drops it
    when the process ends, however it ends; the file stays, ignored by git)."""
    from multiswipt.orchestration.run.folder import RunLock

    lock = RunLock(out, file=".lock", what="study folder")
    try:
        yield
    finally:
        lock.release()


def _run_locked(study: Study, out: Path, *, only: list[Cell] | None, backend: str,
                address: str | None, report_only: bool, command: str | None, emit
                ) -> StudyOutcome:
    from multiswipt.orchestration.experiments import report as study_report
    from multiswipt.orchestration.stop import STOP

    runs = {c.key: cell_run(cell_root(out, c)) for c in study.cells}
    states = {key: status for key, (status, _) in runs.items()}
    for c in study.cells:  # before anything is written: a refused invocation leaves no trace
        run = runs[c.key][1]
        if run is not None and (only is None or c not in only):
            check_same_settings(c, run)
    info_path = out / "study.json"
    info = read_json(info_path) if info_path.exists() else {"commands": []}
    remade = set() if only is None else {c.key for c in only}  # --only cells are made anew
    done_at_start = sum(v == "done" for k, v in states.items() if k not in remade)
    entry: dict[str, Any] | None = None
    if not report_only:
        entry = {"command": command or "", "version": code_version(), "started": now_stamp()}
        info["commands"].append(entry)
    info.update(name=study.spec.name, cells=len(study.cells))
    write_json(info_path, info)
    atomic_write_text(out / "study.yaml", _yaml(study.raw))
    todo: list[Cell] = []
    if not report_only:
        if only is not None:
            for c in only:
                shutil.rmtree(cell_root(out, c), ignore_errors=True)  # re-made from scratch
                states[c.key] = "missing"
            todo = list(only)
        else:
            todo = [c for c in study.cells if states[c.key] not in FINISHED]
    evaluate_study_baselines(study, out)
    results: list[CellResult] = []
    emit = emit or (lambda s: print(s, file=sys.stderr, flush=True))
    try:
        if todo:
            where = backends.backend(backend, address)
            done_before = sum(states[c.key] in FINISHED for c in study.cells)
            progress = StudyProgress(len(study.cells), done_before, where.parallel, emit)
            emit(f"study {study.spec.name}: {len(todo)} of {len(study.cells)} cells to train "
                 f"({backend} backend) into {out}")
            groups = _configurations(todo)
            results = run_configurations(where, groups, out, progress)
            for r in results:
                states[r.cell.key] = r.outcome.status
    finally:
        if entry is not None:  # the part's end, for the study's wall time (also when stopped)
            entry.update(ended=now_stamp(), cells_done=_cells_done(study, out) - done_at_start)
            write_json(info_path, info)
    study_report.write_report(study, out, emit=emit)
    code = 1 if any(s in ("failed", "partial") for s in states.values()) else 0
    if STOP or any(r.outcome.status == "interrupted" for r in results):
        code = 130
    return StudyOutcome(out, code, results, states)


def run_configurations(where: Any, groups: list[list[Cell]], out: Path,
                       progress: StudyProgress) -> list[CellResult]:
    """Each configuration (the seeds of one scenario x algorithm) one task of the backend
    ``where`` (``Backend.map``: its stop and retry policy). In this process each cell is reported
    as it starts and ends; on Ray as its configuration's task returns (a configuration that failed
    is read from its cells' folders)."""
    results: list[CellResult] = []
    if where.in_process:
        def one(group: list[Cell]) -> None:
            def on_cell(i: int, r: SeedOutcome | None) -> None:
                if r is None:
                    progress.start(group[i].key)
                else:
                    results.append(CellResult(group[i], r))
                    progress.finish(group[i].key, r.status, r.wall_s)

            _train_configuration([c.spec for c in group], [cell_root(out, c) for c in group], on_cell)

        where.map(one, groups)
        return results

    def on_result(i: int, outcome: Any) -> None:
        group = groups[i]
        if outcome.status == "done":
            res = outcome.value
        else:
            progress.emit(f"{group[0].scenario}/{group[0].algorithm}: Ray task failed "
                          f"({outcome.error})")
            res = [SeedOutcome(*cell_run(cell_root(out, c))) for c in group]
        for c, r in zip(group, res, strict=True):
            if r is not None:
                results.append(CellResult(c, r))
                progress.finish(c.key, r.status, r.wall_s)

    for g in groups:
        progress.emit(f"queued {g[0].scenario}/{g[0].algorithm} ({len(g)} seeds)")
    where.map(_ConfigurationTask(), [([c.spec for c in g], [str(cell_root(out, c)) for c in g])
                                     for g in groups],
              on_result=on_result, stop_dir=out, labels=[f"{g[0].scenario}-{g[0].algorithm}"
                                                         for g in groups])
    return results


class _ConfigurationTask:
    """A configuration as a Ray task: its seeds' scenarios and cell folders in, their outcomes
    out."""

    def __call__(self, task: tuple[list[Scenario], list[str]]) -> list[SeedOutcome | None]:
        scenarios, roots = task
        return _train_configuration(scenarios, [Path(r) for r in roots])


def _yaml(data: dict[str, Any]) -> str:
    import yaml

    return yaml.safe_dump(data, sort_keys=False)


__all__ = ["Cell", "CellResult", "SeedOutcome", "Study", "StudySpec", "VariantSpec", "load_study",
           "parse_only", "run_study"]
