"""``multiswipt run``: partition, build the fleet env, train, evaluate, report, into a run folder.

Run folder::

    scenario.yaml      the resolved scenario (every default filled in)
    run.json           status (running / interrupted / failed / partial / done), jobs, backend,
                       the reason of a failure, Ray retries, the run a continued run starts from
    run.lock           held (flock) by the process working in the folder: one at a time
    run.log            what the terminal shows (progress, messages, summary), warnings, tracebacks
                       (of internal errors too: the CLI prints one line)
    partition.csv      terminal -> cluster, positions, initial battery
    metrics.json       evaluation of the policy and the baselines, margins (no wall times)
    timing.json        wall seconds of training and evaluation (kept apart so metrics.json is
                       reproducible)
    clusters.csv       one row per cluster: policy figures and each baseline's
    curves.csv         per training episode and cluster: return and every reward term (appended
                       as episodes finish; sorted, with the fleet rows, at the end)
    losses.csv         per training episode and job: mean of each loss (appended likewise)
    evals.csv          periodic evaluations during training (train.eval_interval)
    checkpoints/<job>/ policy map (learners, replay buffers), trainer state
                       (trainer_state.json, trainer_rng.npz): data only, never pickle
    plots/             learning_curves, clusters_vs_baselines, fleet_top_view, cluster_trajectory
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from multiswipt.config import Scenario, scenario_to_yaml
from multiswipt.network import Network, build_network
from multiswipt.orchestration.errors import UserError
from multiswipt.orchestration.jobs import Job, JobResult, make_jobs
from multiswipt.orchestration.run.choice import (
    CHOICE_FILE,
    chosen_factory,
    evaluate_fleet,
    make_choice,
)
from multiswipt.orchestration.run.evaluation import (
    cluster_table,
    evaluate_baselines,
    evaluate_controller,
    margins,
    pop_plan_times,
)
from multiswipt.orchestration.run.folder import (
    STOPPED,
    RunLock,
    atomic_write_text,
    clean_temporaries,
    create_unique_dir,
    latest_dir,
    open_run,
    read_json,
    reading_run,
    run_name,
    run_status,
    set_active_run,
    write_csv,
    write_json,
)
from multiswipt.orchestration.run.log import RunLog, logging_to, tell
from multiswipt.orchestration.run.plan import plan_run
from multiswipt.orchestration.run.policies import policy_factory
from multiswipt.orchestration.run.state import read_trainer_state
from multiswipt.orchestration.run.tables import rule_help, summary_table, teacher_help
from multiswipt.orchestration.run.train_phase import job_reports, train_run
from multiswipt.orchestration.stop import STOP

EXIT_INTERRUPTED = 130
EXIT_FAILED = 1


@dataclass
class RunOutcome:
    """What a run ended with."""

    run_dir: Path
    status: str
    exit_code: int
    metrics: dict[str, Any] = field(default_factory=dict)
    messages: list[str] = field(default_factory=list)
    timing: dict[str, float] = field(default_factory=dict)


def write_partition(network: Network, path: Path) -> None:
    part = network.partition
    rows = [
        {
            "terminal": i,
            "cluster": int(part.labels[i]),
            "x_m": float(p[0]),
            "y_m": float(p[1]),
            "initial_battery_uj": float(network.initial_battery_j[i] * 1e6),
            "weight": float(part.weights[i]),
        }
        for i, p in enumerate(network.layout.positions_m)
    ]
    write_csv(path, rows)


def execute(
    scenario: Scenario,
    run_dir: Path,
    *,
    resume: bool,
    backend: str = "local",
    address: str | None = None,
    quiet: bool = False,
    console=None,
    plots: bool = True,
    network: Network | None = None,
    without_buffer: bool = False,
    parent: Path | None = None,
    storage: str | None = None,
) -> RunOutcome:
    """Train (or continue), evaluate and report in ``run_dir`` (``plots=False``: no PNGs);
    everything it tells, warnings and a traceback that ends it go to ``run_dir/run.log``.
    ``network``: the scenario's, when the caller has built it already; ``without_buffer``: a
    resume goes on when a replay buffer is missing (and says the result is no longer exact);
    ``parent``: the run this one continues (``continue_run``); ``storage``: ``--storage``."""
    from multiswipt import __version__

    log = RunLog(run_dir / "run.log")
    try:
        with logging_to(log):
            how = (
                f"continue {parent} to {scenario.train.steps} steps"
                if parent is not None
                else "resume"
                if resume
                else "run"
            )
            log.line(
                f"multiswipt {__version__}: {how}: {scenario.name} ({scenario.agent.algorithm}, "
                f"{scenario.agent.sharing}, {backend} backend) in {run_dir}"
            )
            outcome = _execute(
                scenario,
                run_dir,
                resume=resume,
                backend=backend,
                address=address,
                quiet=quiet,
                console=console,
                plots=plots,
                log=log,
                parent=parent,
                network=network,
                without_buffer=without_buffer,
                storage=storage,
            )
            for m in outcome.messages:
                log.line(m)
            if outcome.metrics.get("eval"):
                log.block(
                    lambda c: summary_table(
                        outcome.metrics, c, title="held-out evaluation", timing=outcome.timing
                    )
                )
                log.block(
                    lambda c: summary_table(
                        outcome.metrics,
                        c,
                        key="eval_training_seed",
                        title="training episode (train.reset_seed)",
                    )
                )
            log.line(f"status: {outcome.status}; run folder: {run_dir}")
            return outcome
    finally:
        log.close()


def _execute(
    scenario: Scenario,
    run_dir: Path,
    *,
    resume: bool,
    backend: str,
    address: str | None,
    quiet: bool,
    console,
    plots: bool,
    log: RunLog,
    parent: Path | None,
    network: Network | None,
    without_buffer: bool,
    storage: str | None,
) -> RunOutcome:
    """Train, evaluate and record one run in ``run_dir`` (the folder is locked)."""
    STOP.clear()
    network = build_network(scenario) if network is None else network
    jobs = make_jobs(scenario, run_dir, network)
    for j in jobs:
        j.without_buffer = without_buffer
    run_info = _record_start(scenario, network, jobs, run_dir, backend, parent)
    results, curves, train_s = train_run(
        scenario,
        network,
        jobs,
        run_dir,
        resume=resume,
        backend=backend,
        address=address,
        quiet=quiet,
        console=console,
        plots=plots,
        log=log,
        storage=storage,
    )
    statuses, messages, notes = job_reports(results, network, log, run_info)
    base = _run_record(scenario, network, results)
    timing: dict[str, Any] = {
        "train_wall_s": sum(r.wall_s for r in results),
        "train_elapsed_s": train_s,
    }
    if any(r.status == "interrupted" for r in results) or STOP:
        base["status"] = "interrupted"
        base["curves_so_far"] = {"episodes": len({int(c["episode"]) for c in curves})}
        base["checkpoints"] = [
            j.name for j in jobs if latest_dir(run_dir / "checkpoints" / j.name) is not None
        ]
        _write_figures(run_dir, base, timing)
        _write_status(run_dir, run_info, "interrupted", messages + notes)
        return RunOutcome(run_dir, "interrupted", EXIT_INTERRUPTED, base, messages + notes, timing)

    t_eval = time.perf_counter()
    ev = _evaluate(scenario, network, run_dir, jobs, results)
    timing["eval_s"] = time.perf_counter() - t_eval
    timing["plan_s"] = pop_plan_times(ev["baselines"])
    ok = sum(r.status == "done" for r in results)
    base["status"] = "done" if ok == len(results) else ("failed" if not ok else "partial")
    metrics = _metrics(scenario, base, ev, messages)
    _write_figures(run_dir, metrics, timing)
    write_csv(run_dir / "clusters.csv", cluster_table(ev["policy"], ev["baselines"], statuses))
    if plots:
        _plots(
            scenario,
            network,
            ev["policy"],
            ev["baselines"],
            ev["trails"],
            ev["batteries"],
            run_dir / "plots",
        )
    status = metrics["status"]
    _write_status(run_dir, run_info, status, messages + notes)
    code = 0 if status == "done" else EXIT_FAILED
    return RunOutcome(run_dir, status, code, metrics, messages + notes, timing)


def _run_record(scenario: Scenario, network: Network, results: list) -> dict[str, Any]:
    """What ``metrics.json`` says of the run before its figures: who, where, each job's state."""
    record = {
        "scenario": scenario.name,
        "algorithm": scenario.agent.algorithm,
        "sharing": scenario.agent.sharing,
        "n_uavs": network.n_uavs,
        "n_terminals": int(network.layout.n_terminals),
        "train_seed": scenario.train.seed,
        "train": {
            r.name: {"status": r.status, "episodes": r.episodes, "steps": r.steps} for r in results
        },
    }
    if rule_help(scenario):
        # A fleet that a rule helps is labelled as such wherever it is shown.
        record["rule_help"] = rule_help(scenario)
    if teacher_help(scenario):  # a fleet that distils a search over a policy, so too
        record["teacher"] = teacher_help(scenario)
    return record


def _record_start(
    scenario: Scenario,
    network: Network,
    jobs: list[Job],
    run_dir: Path,
    backend: str,
    parent: Path | None,
) -> dict[str, Any]:
    """``run.json`` as "running", the partition and the plots folder; the run record."""
    run_info = {
        "scenario": scenario.name,
        "algorithm": scenario.agent.algorithm,
        "sharing": scenario.agent.sharing,
        "n_uavs": network.n_uavs,
        "backend": backend,
        "status": "running",
        "jobs": [j.name for j in jobs],
    }
    if parent is not None:
        run_info["parent"] = str(parent)  # the run this one continues
    write_json(run_dir / "run.json", run_info)
    if not (run_dir / "partition.csv").exists():
        write_partition(network, run_dir / "partition.csv")
    (run_dir / "plots").mkdir(exist_ok=True)
    return run_info


def _metrics(
    scenario: Scenario, base: dict[str, Any], ev: dict[str, Any], messages: list[str]
) -> dict[str, Any]:
    """``metrics.json``: the run's record, the evaluation and the margins; a non-finite figure
    fails the run (``messages`` gets why)."""
    policy, baselines = ev["policy"], ev["baselines"]
    metrics = dict(base)
    bad = _non_finite(
        {"policy": policy["fleet"] or {}, **{name: res["fleet"] for name, res in baselines.items()}}
    )
    if bad:
        # A figure that overflowed is never reported as a result.
        metrics["status"] = "failed"
        messages.append(
            f"evaluation: {bad} is not finite (the scenario's values overflow a figure)"
        )
    metrics["eval"] = {
        "seeds": scenario.eval.seed_list,
        "split": scenario.eval.split,
        "policy": policy,
        "baselines": baselines,
    }
    if ev["training_seed"] is not None:
        metrics["eval_training_seed"] = ev["training_seed"]
    if policy["fleet"] is not None:
        metrics["margins"] = margins(policy["fleet"], baselines)
    if ev["choice"] is not None:
        # The fleet flies the choice; the learned policy in every cluster is reported beside it.
        metrics["choice"] = ev["choice"]
        metrics["rule_help"] = rule_help(scenario, ev["choice"])
    if ev["policy_alone"] is not None:
        metrics["eval"]["policy_alone"] = ev["policy_alone"]
        metrics["margins_alone"] = margins(ev["policy_alone"]["fleet"], baselines)
    if messages:
        metrics["messages"] = messages
    return metrics


def _write_figures(run_dir: Path, metrics: dict[str, Any], timing: dict[str, Any]) -> None:
    write_json(run_dir / "metrics.json", metrics)
    write_json(run_dir / "timing.json", timing)


def _write_status(
    run_dir: Path, run_info: dict[str, Any], status: str, messages: list[str]
) -> None:
    write_json(run_dir / "run.json", {**run_info, "status": status, "messages": messages})


def _evaluate(
    scenario: Scenario, network: Network, run_dir: Path, jobs: list[Job], results: list[JobResult]
) -> dict[str, Any]:
    """The trained policy and the baselines on the evaluation seeds (and on the training episode
    with ``train.reset_seed``): ``policy``, ``baselines``, ``training_seed``, and the first
    episode's ``trails`` and ``batteries`` for the plots."""
    seeds = scenario.eval.seed_list
    ok_jobs = [j for j, r in zip(jobs, results) if r.status == "done"]
    failed = len(ok_jobs) < len(jobs)
    trails = batteries = choice = alone = None
    if not failed:
        learned = policy_factory(scenario, network, run_dir, jobs)
        if scenario.agent.learned and scenario.eval.choice.rule is not None:
            choice = make_choice(scenario, network, learned)
            write_json(run_dir / CHOICE_FILE, choice)
        policy, alone = evaluate_fleet(scenario, network, learned, seeds, choice, keep_trails=True)
        trails, batteries = policy.pop("trails"), policy.pop("batteries")
    else:
        # Some clusters have no policy: evaluate the others, each on its own cluster.
        rows = []
        for j in ok_jobs:
            ids = j.clusters if j.clusters is not None else list(range(network.n_uavs))
            r = evaluate_controller(
                scenario,
                network,
                policy_factory(scenario, network, run_dir, ok_jobs),
                seeds,
                clusters=ids,
            )
            rows += r["clusters"]
        policy = {"clusters": rows, "fleet": None}
    baselines = evaluate_baselines(scenario, network, seeds)
    on_training_seed = None
    if scenario.train.reset_seed is not None:
        # The paper's reset trains on one episode: report on it too, labelled apart from the
        # held-out evaluation seeds.
        train_seeds = [scenario.train.reset_seed]
        own = (
            evaluate_controller(scenario, network, chosen_factory(learned, choice), train_seeds)
            if not failed
            else {"clusters": [], "fleet": None}
        )
        on_training_seed = {
            "seeds": train_seeds,
            "policy": own,
            "baselines": evaluate_baselines(scenario, network, train_seeds),
        }
        pop_plan_times(on_training_seed["baselines"])
    return {
        "policy": policy,
        "policy_alone": alone,
        "choice": choice,
        "baselines": baselines,
        "training_seed": on_training_seed,
        "trails": trails,
        "batteries": batteries,
    }


def _non_finite(figures: dict[str, dict[str, Any]]) -> str:
    """The first ``who.figure`` whose value is a non-finite number, or ''."""
    for who, fig in figures.items():
        for key, value in fig.items():
            if isinstance(value, (float, np.floating)) and not np.isfinite(value):
                return f"{who}.{key} = {float(value)}"
    return ""


def _plots(
    scenario: Scenario, network: Network, policy, baselines, trails, batteries, where: Path
) -> None:
    from multiswipt.orchestration.run import report

    if policy["clusters"]:
        report.cluster_bars(
            policy, baselines, scenario.agent.algorithm, where / "clusters_vs_baselines.png"
        )
    _curves_against_the_rules(baselines, where)
    all_ids = list(range(network.n_uavs))
    report.fleet_top_view(network, trails, all_ids, where / "fleet_top_view.png")
    sizes = network.partition.sizes()
    focus = (
        scenario.eval.cluster_3d if scenario.eval.cluster_3d is not None else int(np.argmax(sizes))
    )
    p = scenario.physics
    report.cluster_trajectory(
        network,
        trails,
        batteries,
        all_ids,
        min(focus, network.n_uavs - 1),
        p.battery_min_j,
        p.slot_s,
        where / "cluster_trajectory.png",
    )


def _curves_against_the_rules(baselines: dict[str, Any], where: Path) -> None:
    """The learning curves drawn again once the rules are evaluated, with ``triage``'s and the
    oracle's fleet return as references."""
    from multiswipt.heuristics import HEURISTIC_LABELS
    from multiswipt.orchestration.run import report
    from multiswipt.orchestration.run.folder import read_csv

    refs = {
        HEURISTIC_LABELS.get(n, n): float(b["fleet"]["return"])
        for n, b in baselines.items()
        if n in ("triage", "oracle")
    }
    run_dir = where.parent
    if not refs or not (run_dir / "curves.csv").is_file():
        return
    evals = read_csv(run_dir / "evals.csv") if (run_dir / "evals.csv").is_file() else []
    curves = read_csv(run_dir / "curves.csv")
    report.learning_curves(curves, where / "learning_curves.png", evals, references=refs)


def _locked_execute(
    scenario: Scenario, run_dir: Path, lock: RunLock, resume: bool, **kwargs: Any
) -> RunOutcome:
    """``execute`` while holding the folder's lock; the folder is the CLI's to mark on failure."""
    set_active_run(run_dir)
    try:
        outcome = execute(scenario, run_dir, resume=resume, **kwargs)
    finally:
        lock.release()
    set_active_run(None)
    return outcome


def start_run(scenario: Scenario, out_root: str | Path, **kwargs: Any) -> RunOutcome:
    """A new run folder for ``scenario`` (never an existing one), then ``execute``."""
    plan_run(scenario)
    network = build_network(scenario)  # a layout or partition that cannot be made leaves no folder
    run_dir = create_unique_dir(out_root, run_name(scenario))
    lock = RunLock(run_dir)
    atomic_write_text(run_dir / "scenario.yaml", scenario_to_yaml(scenario))
    return _locked_execute(scenario, run_dir, lock, resume=False, network=network, **kwargs)


def refuse_packed(run_dir: Path) -> None:
    """Refuse to train on in a packed run folder (one-line error)."""
    if (run_dir / "pack.json").is_file():
        raise UserError(
            f"{run_dir}: a packed run (its replay buffers and trainer state were left out): it "
            "evaluates and loads, but does not train on; start a new run from its scenario.yaml"
        )


def resume_run(run_dir: str | Path, **kwargs: Any) -> RunOutcome:
    """Continue an interrupted run in its own folder, from its checkpoints.

    The folder is locked first (a second resume of it is refused), then what an interrupted
    write left behind is removed."""
    run_dir, scenario = open_run(run_dir)
    refuse_packed(run_dir)
    before = run_status(run_dir)
    lock = RunLock(run_dir)
    if before == STOPPED:
        tell(
            f"{run_dir}: {STOPPED}: its process ended without recording it; resuming from its "
            "last checkpoints",
            None,
            kwargs.get("console"),
            kwargs.get("quiet", False),
        )
    try:
        info = read_json(run_dir / "run.json")
        if not isinstance(info, dict) or not isinstance(info.get("status"), str):
            raise UserError(f"{run_dir / 'run.json'}: corrupt (not a run record)")
        if info["status"] == "done":
            raise UserError(
                f"{run_dir}: the run is already complete; to train it further, add "
                f"--set train.steps=N with N above {scenario.train.steps} (a new run folder)"
            )
        parent = info.get("parent")
        if parent is not None and not isinstance(parent, str):
            raise UserError(f"{run_dir / 'run.json'}: corrupt (parent is not a folder name)")
        plan_run(scenario)
        clean_temporaries(run_dir)
    except BaseException:
        lock.release()
        raise
    return _locked_execute(
        scenario,
        run_dir,
        lock,
        resume=True,
        parent=None if parent is None else Path(parent),
        **kwargs,
    )


def continue_run(parent: str | Path, overrides: list[str], **kwargs: Any) -> RunOutcome:
    """Continue a run to a larger ``train.steps`` in a new run folder beside it (the parent is
    only read): its checkpoints are copied, then training resumes from them, so the result equals
    a run trained to the new budget from the start. ``run.json`` names the parent."""
    import shutil

    from multiswipt.config import load_scenario, parse_override
    from multiswipt.orchestration.jobs import episodes_for

    parent, old = open_run(parent)
    refuse_packed(parent)
    keys = {".".join(parse_override(o)[0]) for o in overrides}
    if keys != {"train.steps"}:
        other = sorted(keys - {"train.steps"}) or ["(none)"]
        raise UserError(
            f"--resume --set: only train.steps can change when continuing a run "
            f"(got {', '.join(other)})"
        )
    scenario = load_scenario(parent / "scenario.yaml", overrides)
    horizon = scenario.physics.horizon_slots
    if episodes_for(scenario.train.steps, horizon) <= episodes_for(old.train.steps, horizon):
        raise UserError(
            f"--set train.steps={scenario.train.steps}: the run in {parent} already has "
            f"{old.train.steps} steps; give a larger budget to continue it"
        )
    if not (parent / "checkpoints").is_dir():
        raise UserError(f"{parent}: no checkpoints to continue from")
    plan_run(scenario)
    network = build_network(scenario)
    with reading_run(parent):  # refused while another process works in the parent
        for job in make_jobs(scenario, parent, network):
            where = latest_dir(parent / "checkpoints" / job.name)
            if where is not None:
                read_trainer_state(where)  # an old (pickled) or corrupt state leaves no new folder
        run_dir = create_unique_dir(parent.parent, run_name(scenario))
        lock = RunLock(run_dir)
        try:
            atomic_write_text(run_dir / "scenario.yaml", scenario_to_yaml(scenario))
            for name in ("partition.csv", "run.log"):
                src = parent / name
                if src.is_file() and not src.is_symlink():
                    shutil.copy2(src, run_dir / name)
            shutil.copytree(parent / "checkpoints", run_dir / "checkpoints", symlinks=True)
            clean_temporaries(run_dir)
        except BaseException:
            lock.release()
            raise
    return _locked_execute(
        scenario, run_dir, lock, resume=True, parent=parent, network=network, **kwargs
    )
