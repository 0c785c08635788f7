"""The ``multiswipt`` command line: run, scale, study, evaluate, render, inspect.

Every command ends in one line on stderr and a documented exit status, never a traceback
(``multiswipt.cli_guard``).
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from multiswipt import __version__
from multiswipt.cli_guard import EXIT_INTERRUPTED, fail, guard
from multiswipt.config import HEURISTICS, LEARNERS, AgentConfig
from multiswipt.orchestration.backends import BACKENDS
from multiswipt.orchestration.storage import STORAGE_HELP, checked_storage
from multiswipt.search import SEARCH_HELP

if TYPE_CHECKING:  # the runner's imports are heavy: a command loads it only once its input is good
    from multiswipt.config import Scenario
    from multiswipt.orchestration.run.runner import RunOutcome

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Multi-UAV SWIPT-MEC: partition, train, evaluate, scale.",
)


def _choices(field: str) -> str:
    from typing import get_args

    return " | ".join(get_args(AgentConfig.model_fields[field].annotation))


#: What the --set keys most often set accept (from the schema), below each command's options
#: (``\\[`` keeps rich's help markup from eating the list's bracket).
KEYS_EPILOG = (
    f"Keys often set with --set KEY=VALUE: agent.algorithm = {' | '.join(LEARNERS)} (learners) or "
    f"{' | '.join(HEURISTICS)} (heuristics); agent.sharing = {_choices('sharing')}; "
    f"agent.profile = {_choices('profile')}; eval.baselines = a list of the heuristics, e.g. "
    f"\\[{','.join(HEURISTICS)}]; train.steps = env steps per UAV, rounded up to whole episodes. "
    "Every key with its default: multiswipt inspect SCENARIO --resolved (or docs/SCENARIOS.md)."
)

SetOpt = typer.Option(
    None, "--set", help="override a scenario key: KEY.PATH=VALUE (repeatable; keys below)"
)
OutOpt = typer.Option(Path("runs"), "--out", help="folder that holds the run folders")
QuietOpt = typer.Option(False, "--quiet", "-q", help="no progress bars or tables (for scripts)")
BackendOpt = typer.Option(
    "local",
    "--backend",
    help=f"where training runs: {' | '.join(BACKENDS)} (local: in this process; ray: Ray tasks)",
)
AddressOpt = typer.Option(None, "--address", help="join a running Ray cluster (host:port)")
StorageOpt = typer.Option(None, "--storage", metavar="PATH_OR_URI", help=STORAGE_HELP)
PlotsOpt = typer.Option(True, "--plots/--no-plots", help="write the PNG plots")


def _consoles(quiet: bool):
    from rich.console import Console

    return Console(quiet=quiet), Console(stderr=True, quiet=quiet)


#: Most slots ``evaluate --render`` and ``render`` draw (a frame each, and one of the start).
MAX_RENDER_FRAMES = 2000


def _evaluated(run_dir: Path, episodes: int | None, frames: str | None) -> None:
    """Refuse an evaluation of ``episodes`` that would not fit in memory, and with ``frames``
    (the option that draws a frame a slot) an episode of more than MAX_RENDER_FRAMES slots."""
    from multiswipt.orchestration.run.folder import open_run
    from multiswipt.orchestration.run.memory import check_memory

    _, sc = open_run(run_dir)
    if episodes is not None:
        update = {"episodes": episodes, "seeds": None}
        sc = sc.model_copy(update={"eval": sc.eval.model_copy(update=update)})
    check_memory(sc, training=False)
    if frames and sc.physics.horizon_slots > MAX_RENDER_FRAMES:
        fail(
            f"{frames}: an episode of {sc.physics.horizon_slots} slots would make as many "
            f"frames (at most {MAX_RENDER_FRAMES})"
        )


def _version(value: bool) -> None:
    if value:
        print(f"multiswipt {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="print the version and exit"
    ),
) -> None:
    """Multi-UAV SWIPT-MEC: partition, train, evaluate, scale."""


def _backend(backend: str, address: str | None = None) -> str:
    if backend not in BACKENDS:
        fail(f"--backend: unknown backend {backend!r} (choose from {', '.join(BACKENDS)})")
    if not BACKENDS[backend].in_process and address:
        from multiswipt.orchestration.backends import check_address

        check_address(address)  # Ray itself would retry an unreachable head for over a minute
    return backend


def _load(scenario: Path, overrides: list[str] | None):
    from multiswipt.config import load_scenario

    return load_scenario(scenario, overrides or [])


@contextmanager
def _stopping_on_signals() -> Iterator[None]:
    """Within the block, Ctrl-C and SIGTERM ask the work to stop at its next safe point (so
    checkpoints and metrics get written); the previous handlers come back after it."""
    from multiswipt.orchestration.stop import install_signal_handlers

    restore = install_signal_handlers()
    try:
        yield
    finally:
        restore()


def _run_scenario(
    scenario: Path | None,
    set_: list[str] | None,
    out: Path,
    resume: Path | None,
    without_buffer: bool,
) -> Scenario | None:
    """Check ``run``'s arguments; the scenario to start, or None with ``--resume``.

    The scenario and the output folder are checked before the heavy imports, so their errors
    come at once."""
    from multiswipt.orchestration.run.folder import open_run

    if resume is not None:
        if scenario is not None:
            fail("--resume: give the run folder only, no SCENARIO (its scenario.yaml is used)")
        open_run(resume)
    elif scenario is None:
        fail("run: missing SCENARIO (or --resume RUN_DIR)")
    if without_buffer and resume is None:
        fail("--without-buffer: only with --resume RUN_DIR")
    if resume is not None:
        return None
    sc = _load(scenario, set_)
    from multiswipt.orchestration.run.folder import check_root

    check_root(out)
    return sc


def _start_or_resume(
    sc: Scenario | None,
    out: Path,
    resume: Path | None,
    set_: list[str] | None,
    without_buffer: bool,
    **common: Any,
) -> RunOutcome:
    """Start a run of ``sc`` under ``out``, or go on with the one in ``resume``: to a larger
    budget when ``set_`` has overrides, else in place; ``common`` are the runner's options."""
    from multiswipt.orchestration.run.runner import continue_run, resume_run, start_run

    if resume is not None and set_:
        return continue_run(resume, set_, **common, without_buffer=without_buffer)
    if resume is not None:
        return resume_run(resume, **common, without_buffer=without_buffer)
    return start_run(sc, out, **common)


def _print_run_outcome(outcome: RunOutcome, out_console) -> None:
    """The runner's messages on stderr, then how to continue an interrupted run, or the
    summary tables of a finished one."""
    from multiswipt.orchestration.run.tables import summary_table

    kind = "error" if outcome.status in ("failed", "partial") else "note"
    for m in outcome.messages:
        print(f"{kind}: {m}", file=sys.stderr)
    if outcome.status == "interrupted":
        kept = outcome.metrics.get("checkpoints", [])
        jobs = outcome.metrics.get("train", {})
        what = (
            f"checkpoints of {len(kept)} of {len(jobs)} training jobs and the metrics so far"
            if kept
            else "no checkpoint yet (a resume trains from the start), the metrics so far"
        )
        print(
            f"interrupted: {what} in {outcome.run_dir}; "
            f"continue with: multiswipt run --resume {outcome.run_dir}",
            file=sys.stderr,
        )
        return
    split = outcome.metrics.get("eval", {}).get("split", "test")
    title = "validation seeds" if split == "validation" else "held-out evaluation"
    summary_table(outcome.metrics, out_console, title=title, timing=outcome.timing)
    summary_table(
        outcome.metrics,
        out_console,
        title="training episode (train.reset_seed)",
        key="eval_training_seed",
    )
    t = outcome.timing
    out_console.print(
        f"run folder: {outcome.run_dir}  (train {t.get('train_elapsed_s', 0):.1f} s, "
        f"eval {t.get('eval_s', 0):.1f} s)"
    )


@app.command(epilog=KEYS_EPILOG)
def run(
    scenario: Path | None = typer.Argument(None, help="scenario YAML file"),
    set_: list[str] | None = SetOpt,
    out: Path = OutOpt,
    quiet: bool = QuietOpt,
    backend: str = BackendOpt,
    address: str | None = AddressOpt,
    storage: str | None = StorageOpt,
    resume: Path | None = typer.Option(
        None,
        "--resume",
        help="continue the run in RUN_DIR (stopped by a signal: in place; with "
        "--set train.steps=N: to a larger budget, into a new run folder beside it)",
    ),
    without_buffer: bool = typer.Option(
        False,
        "--without-buffer",
        help="with --resume: go on when a replay buffer is missing "
        "(the result is then no longer exact)",
    ),
    plots: bool = PlotsOpt,
) -> None:
    """Partition, train, evaluate and report into a new run folder."""

    def body() -> int:
        b = _backend(backend, address)
        sc = _run_scenario(scenario, set_, out, resume, without_buffer)
        out_console, err_console = _consoles(quiet)
        with _stopping_on_signals():
            outcome = _start_or_resume(
                sc,
                out,
                resume,
                set_,
                without_buffer,
                backend=b,
                address=address,
                quiet=quiet,
                console=err_console,
                plots=plots,
                storage=checked_storage(storage, BACKENDS[b].in_process),
            )
        _print_run_outcome(outcome, out_console)
        if quiet:
            print(outcome.run_dir)
        return outcome.exit_code

    guard(body)


@app.command(epilog=KEYS_EPILOG)
def scale(
    scenario: Path | None = typer.Argument(None, help="scenario YAML file"),
    uavs: str = typer.Option("1,2,4,8,16", "--uavs", help="comma-separated UAV counts"),
    seeds: str = typer.Option(
        "1",
        "--seeds",
        help="training seeds per UAV count: a count (3: "
        "train.seed, +1, +2) or a comma-separated list of seeds (0,5,9)",
    ),
    set_: list[str] | None = SetOpt,
    out: Path = OutOpt,
    quiet: bool = QuietOpt,
    backend: str = BackendOpt,
    address: str | None = AddressOpt,
    storage: str | None = StorageOpt,
    plots: bool = PlotsOpt,
    resume: Path | None = typer.Option(
        None,
        "--resume",
        metavar="SCALE_DIR",
        help="go on in SCALE_DIR: its UAV counts whose points all finished are kept, a count "
        "whose seed batch a stop interrupted continues from its checkpoints, the others train "
        "(scenario, --uavs and --seeds from the folder)",
    ),
) -> None:
    """Re-partition the same terminals for each UAV count, train, evaluate; scaling.csv,
    report.md and plots."""

    def body() -> int:
        b = _backend(backend, address)
        from multiswipt.orchestration.experiments.scale import run_scale, scale_inputs

        # before the output folder is made: a typo leaves nothing
        sc, counts, seed_list = scale_inputs(scenario, set_, uavs, seeds, resume)
        from multiswipt.orchestration.run.folder import check_root

        check_root(out)
        out_console, err_console = _consoles(quiet)
        with _stopping_on_signals():
            outcome = run_scale(
                sc,
                counts,
                seed_list,
                out,
                backend=b,
                address=address,
                quiet=quiet,
                console=out_console,
                plots=plots,
                resume=resume,
                storage=checked_storage(storage, BACKENDS[b].in_process),
            )
        if quiet:
            print(outcome.run_dir)
        return outcome.exit_code

    guard(body)


def _study_command(
    study_file: Path, set_: list[str] | None, where: Path, **flags: str | None
) -> str:
    """This invocation as one shell-quoted line for study.json's list of commands, with the
    study folder as resolved (a --report-only invocation records none, so it has no flag)."""
    import shlex

    parts = [
        "multiswipt",
        "study",
        str(study_file),
        *(f"--set={s}" for s in set_ or []),
        f"--out={where}",
        *(f"--{k}={v}" for k, v in flags.items() if v and v != "local"),  # local: the default
    ]
    return shlex.join(parts)


@app.command(
    epilog="Keys of a study file: scenarios, algorithms, variants, seeds, train, agent, "
    "eval, report (docs/STUDIES.md); --set works on them (--set train.steps=3000, "
    "--set seeds=5, --set agent.profile=cpu)."
)
def study(
    study_file: Path = typer.Argument(..., help="study YAML file"),
    set_: list[str] | None = typer.Option(
        None, "--set", help="override a study key: KEY.PATH=VALUE (repeatable)"
    ),
    out: Path | None = typer.Option(
        None,
        "--out",
        help="the study folder (default: "
        "studies_out/<study name>); a stopped study continues there",
    ),
    only: str | None = typer.Option(
        None,
        "--only",
        help="re-make the chosen cells only: "
        "scenario=NAME,algorithm=NAME,seed=N (a key given twice "
        "matches either value)",
    ),
    backend: str = typer.Option(
        "local",
        "--backend",
        help="local: cells in turn; ray: the "
        "configurations (scenario x algorithm) in parallel Ray tasks",
    ),
    address: str | None = AddressOpt,
    storage: str | None = StorageOpt,
    report_only: bool = typer.Option(
        False, "--report-only", help="rewrite the report from the finished cells, train nothing"
    ),
) -> None:
    """Train and evaluate a grid of scenarios x algorithms x seeds, then report with intervals
    and a verdict on each of the paper's claims."""

    def body() -> int:
        b = _backend(backend)
        kept = checked_storage(storage, BACKENDS[b].in_process)
        from multiswipt.orchestration.experiments.spec import load_study, parse_only

        st = load_study(study_file, set_ or [])
        chosen = parse_only(only, st)
        if chosen is not None and report_only:
            fail("--only and --report-only: choose one")
        where = out if out is not None else Path("studies_out") / st.spec.name
        from multiswipt.orchestration.run.folder import check_root

        check_root(where)
        from multiswipt.orchestration.experiments.study import run_study

        with _stopping_on_signals():
            outcome = run_study(
                st,
                where,
                only=chosen,
                backend=b,
                address=address,
                report_only=report_only,
                command=_study_command(study_file, set_, where, only=only, backend=b, storage=kept),
                storage=kept,
            )
        if outcome.exit_code == 130:
            print(
                f"interrupted: continue with: multiswipt study {study_file} --out {where}",
                file=sys.stderr,
            )
        return outcome.exit_code

    guard(body)


@app.command(
    epilog=f"Beside the policy, the run's eval.baselines are evaluated on the same seeds "
    f"(any of {' | '.join(HEURISTICS)})."
)
def evaluate(
    run_dir: Path = typer.Argument(..., help="a run folder"),
    episodes: int | None = typer.Option(
        None, "--episodes", min=1, max=100_000, help="episodes per evaluation"
    ),
    cross: bool = typer.Option(False, "--cross", help="every cluster's policy on every cluster"),
    render: bool = typer.Option(False, "--render", help="write an episode's frames (PNG, GIF)"),
    paper: bool = typer.Option(False, "--paper", help="our figures beside the paper's Fig. 8 row"),
    baselines: str | None = typer.Option(
        None,
        "--baselines",
        help="rules to evaluate besides the "
        "run's eval.baselines, comma-separated, e.g. triage,oracle",
    ),
    threads: int | None = typer.Option(
        None,
        "--threads",
        min=1,
        max=1024,
        help="torch threads (default: the run's train.torch_threads)",
    ),
    split: str | None = typer.Option(
        None,
        "--split",
        help="test | validation: the seeds read (default: the run's eval.split; test seeds "
        "are for a fixed configuration's figures, validation seeds for choosing one)",
    ),
    search: int | None = typer.Option(
        None, "--search", min=1, max=1024, metavar="SAMPLES", help=SEARCH_HELP
    ),
    quiet: bool = QuietOpt,
) -> None:
    """Load a run's checkpoints and evaluate every cluster's policy on its cluster."""

    def body() -> int:
        _evaluated(run_dir, episodes, "--render" if render else None)
        from multiswipt.orchestration.run.evaluate import evaluate_run

        out_console, _ = _consoles(quiet)
        extra = [b.strip() for b in baselines.split(",") if b.strip()] if baselines else None
        outcome = evaluate_run(
            run_dir,
            episodes=episodes,
            cross=cross,
            render=render,
            console=out_console,
            paper=paper,
            baselines=extra,
            torch_threads=threads,
            split=split,
            search=search,
        )
        if quiet:
            print(outcome)
        return 0

    guard(body)


@app.command(
    epilog="--episode N flies the N-th of the run's evaluation seeds (eval.seed_list: eval.seed, "
    "eval.seed + 1, ...: 10000-10049 by default, or the validation seeds under eval.split: "
    "validation), numbered as multiswipt evaluate numbers its episodes."
)
def render(
    run_dir: Path = typer.Argument(..., help="a run folder or a pack (pretrained/large_area)"),
    episode: int = typer.Option(0, "--episode", help="the N-th evaluation episode (0: the first)"),
    out: Path | None = typer.Option(
        None,
        "--out",
        help="FILE.gif (Pillow) or FILE.mp4 (needs ffmpeg); default: <run>_episode<N>.gif here",
    ),
    policy: str | None = typer.Option(
        None,
        "--policy",
        help=f"fly a rule in every cluster instead of the run's fleet: {' | '.join(HEURISTICS)}",
    ),
    quiet: bool = QuietOpt,
) -> None:
    """Animate one evaluation episode of a run or pack (GIF, MP4): flight regions, terminals by
    battery, trails, served terminals, the slot and the fleet's return; the fleet flies its
    eval.choice as evaluate flies it."""

    def body() -> int:
        _evaluated(run_dir, None, "render")
        from multiswipt.orchestration.run.animation import render_run

        done = render_run(run_dir, episode, out, policy)
        if quiet:
            print(done.path)
        else:
            print(
                f"{done.path}: {len(done.frames.views)} frames of episode {episode} "
                f"(seed {done.frames.seed}), {done.frames.label}, in {done.seconds:.1f} s"
            )
        return 0

    guard(body)


@app.command(epilog=KEYS_EPILOG)
def inspect(
    scenario: Path = typer.Argument(..., help="scenario YAML file"),
    set_: list[str] | None = SetOpt,
    resolved: bool = typer.Option(
        False,
        "--resolved",
        help="print the whole scenario with every "
        "default filled in, as YAML that run accepts back unchanged",
    ),
) -> None:
    """Link budget, derived figures and partition summary of a scenario (or, with --resolved, the
    scenario itself)."""

    def body() -> int:
        if resolved:
            from multiswipt.config import scenario_to_yaml

            print(f"# {scenario} resolved, every default filled in (multiswipt {__version__})")
            print(scenario_to_yaml(_load(scenario, set_)), end="")
            return 0
        from rich.console import Console

        from multiswipt.inspect import print_inspect

        sc = _load(scenario, set_)
        print_inspect(sc, Console())
        return 0

    guard(body)


def _unprinted_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` of the CLI: nothing on the terminal."""


def main(argv: list[str] | None = None) -> Any:
    """Console-script entry point: command-line mistakes are one line and exit 2, like the rest.

    Python warnings (numpy overflow, scikit-learn convergence) are not printed: a figure they
    concern is checked where it is made, and the promise of one line holds. A run still copies
    them into its ``run.log`` (``orchestration.run.log.logging_to``)."""
    import warnings

    warnings.showwarning = _unprinted_warning
    try:
        code = app(args=argv, prog_name="multiswipt", standalone_mode=False)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        code = EXIT_INTERRUPTED
    except Exception as err:  # the vendored click's usage errors have format_message/exit_code
        if type(err).__name__ == "Abort":  # end of input at a prompt
            code = EXIT_INTERRUPTED
        elif not hasattr(err, "format_message") or not hasattr(err, "exit_code"):
            raise
        elif type(err).__name__ == "NoArgsIsHelpError":
            err.show()  # the help text: asked for by giving no arguments
            code = err.exit_code
        else:
            print(f"error: {' '.join(err.format_message().split())}", file=sys.stderr)
            code = err.exit_code
    raise SystemExit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
