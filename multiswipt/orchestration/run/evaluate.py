"""``multiswipt evaluate RUN_DIR``: reload a run's checkpoints and evaluate them again.

Writes a new folder ``RUN_DIR/evaluations/<time>/`` (the run's own files are never touched):
``evaluation.json`` and ``clusters.csv``; with ``--cross`` the generalisation matrices
``cross_return.csv`` / ``cross_mean_energy_uj.csv`` and their heatmaps; with ``--render`` the first
episode's frames ``frames/frame_###.png`` and ``episode.gif``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from multiswipt.network import build_network
from multiswipt.orchestration.errors import UserError
from multiswipt.orchestration.jobs import make_jobs
from multiswipt.orchestration.run.choice import (
    chosen_factory,
    evaluate_fleet,
    make_choice,
    read_choice,
)
from multiswipt.orchestration.run.evaluation import (
    cluster_table,
    evaluate_baselines,
    evaluate_controller,
    margins,
    pop_plan_times,
)
from multiswipt.orchestration.run.folder import (
    create_unique_dir,
    latest_dir,
    open_run,
    run_status,
    write_csv,
    write_json,
)
from multiswipt.orchestration.run.policies import policy_factory, with_torch_threads

#: The colour-bar label of each cross-evaluation heatmap.
CROSS_UNITS = {"return": "return per episode (reward units)", "mean_energy_uj": "mean battery (uJ)"}


def _check_checkpoints(run_dir: Path, jobs) -> None:
    folder = run_dir / "checkpoints"
    held = sorted(p.name for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []
    for j in jobs:
        where = latest_dir(folder / j.name)
        if where is None and held and not set(held) & {x.name for x in jobs}:
            raise UserError(
                f"{folder}: checkpoints do not match the run's scenario.yaml (they hold "
                f"{', '.join(held)}; the scenario needs {', '.join(x.name for x in jobs)})"
            )
        if where is None:
            raise UserError(f"{folder / j.name}: missing checkpoint")


def cross_matrix(
    scenario, network, run_dir: Path, jobs, seeds: list[int], policy: dict[str, Any]
) -> dict[str, np.ndarray]:
    """Figures of cluster j's policy (rows) on cluster k (columns), each k simulated alone."""
    n = network.n_uavs
    keys = ("return", "mean_energy_uj")
    out = {k: np.full((n, n), np.nan) for k in keys}
    if not scenario.agent.learned or scenario.agent.sharing == "shared":
        # One policy for every cluster: every row is that policy's per-cluster result.
        for c in policy["clusters"]:
            for k in keys:
                out[k][:, c["cluster"]] = c[k]
        return out
    factory = policy_factory(scenario, network, run_dir, jobs)
    for src in range(n):
        # The controller of cluster src's policy, built once over a one-cluster env.
        src_ctrl = factory(_OneCore(src))
        for dst in range(n):
            # The one-row controller acts on cluster dst as it is (its row keeps src's policy).
            res = evaluate_controller(
                scenario, network, lambda core, c=src_ctrl: c, seeds, clusters=[dst]
            )
            for k in keys:
                out[k][src, dst] = res["clusters"][0][k]
    return out


def _write_cross(mats: dict[str, np.ndarray], labels: list[str], out: Path) -> None:
    """Each cross-evaluation matrix as ``cross_<figure>.csv`` (a row per policy's cluster) and
    its heatmap ``cross_<figure>.png``."""
    from multiswipt.orchestration.run import report

    for key, mat in mats.items():
        rows = [
            {"policy_cluster": j, **{labels[k]: float(mat[j, k]) for k in range(len(labels))}}
            for j in range(len(labels))
        ]
        write_csv(out / f"cross_{key}.csv", rows)
        report.heatmap(
            mat, labels, f"cross evaluation: {key}", out / f"cross_{key}.png", CROSS_UNITS[key]
        )


class _OneCore:
    """The minimal core a policy factory needs to build cluster ``k``'s controller."""

    def __init__(self, k: int) -> None:
        self.cluster_ids = np.array([k])
        self.n_uavs = 1


def render_episode(scenario, network, factory, seed: int, out_dir: Path) -> int:
    """Frames (PNG) and an animated GIF of one deterministic fleet episode."""
    from multiswipt.envs.render import top_view_rgb
    from multiswipt.orchestration.run import report

    frames: list[np.ndarray] = []
    evaluate_controller(
        scenario, network, factory, [seed], frames=lambda core: frames.append(top_view_rgb(core))
    )
    fdir = out_dir / "frames"
    fdir.mkdir()
    for i, f in enumerate(frames):
        report.write_png(f, fdir / f"frame_{i:03d}.png")
    report.write_gif(frames, out_dir / "episode.gif")
    return len(frames)


def _paper_comparison(
    scenario, network, factory, seeds: list[int], policy: dict[str, Any]
) -> list[dict[str, Any]]:
    """The rows of paper.csv: the paper's Fig. 8 row beside our fleet figures on the held-out
    seeds and, with ``train.reset_seed``, on the training episode (the paper's figures come
    from one training run)."""
    from multiswipt.orchestration.run.paper_table import paper_rows

    columns = {f"ours, held-out seeds {seeds[0]}..{seeds[-1]}": policy["fleet"]}
    reset_seed = scenario.train.reset_seed
    if reset_seed is not None:
        own = evaluate_controller(scenario, network, factory, [reset_seed])
        columns[f"ours, training episode (seed {reset_seed})"] = own["fleet"]
    return paper_rows(scenario.agent.algorithm, network.n_uavs, columns)


def evaluate_run(
    run_dir: str | Path,
    episodes: int | None = None,
    cross: bool = False,
    render: bool = False,
    console=None,
    paper: bool = False,
    baselines: list[str] | None = None,
    torch_threads: int | None = None,
    split: str | None = None,
    search: int | None = None,
) -> Path:
    """Evaluate a finished (or interrupted, with checkpoints) run; returns the output folder.

    ``split``: ``test`` or ``validation``, the seeds read (default: the run's ``eval.split``);
    ``episodes``: the first so many seeds of that split.

    ``paper``: also write ``paper.csv`` (and print it): our figures beside the paper's Fig. 8
    row, on the evaluation seeds and, with ``train.reset_seed``, on the training episode.
    ``baselines``: rules evaluated besides the run's own ``eval.baselines`` (e.g. ``triage`` and
    ``oracle`` for a run made before they existed). ``torch_threads``: instead of the run's
    ``train.torch_threads``. ``search``: also fly the learned policy with decision-time search
    (``multiswipt.search``, this many sampled futures per choice), labelled as such."""
    run_dir, scenario = open_run(run_dir)
    scenario = with_evaluation(scenario, baselines, torch_threads, split)
    network = build_network(scenario)
    seeds = evaluation_seeds(scenario.eval, episodes)
    learned, choice, factory = flown_fleet(scenario, network, run_dir, seeds)
    t0 = time.perf_counter()
    policy, alone = evaluate_fleet(scenario, network, learned, seeds, choice)
    policy_s = time.perf_counter() - t0
    found = evaluate_baselines(scenario, network, seeds)
    timing: dict[str, Any] = {"policy_s": policy_s, "plan_s": pop_plan_times(found)}
    # before the folder is made: what the search cannot use leaves no folder
    searched = searched_fleet(scenario, network, learned, seeds, search, timing) if search else None
    out = create_unique_dir(run_dir / "evaluations", time.strftime("%Y%m%d-%H%M%S"))
    result: dict[str, Any] = {
        "run": run_dir.name,
        "run_status": run_status(run_dir),
        "seeds": seeds,
        "policy": policy,
        "baselines": found,
        "margins": margins(policy["fleet"], found),
    }
    if choice is not None:
        result["choice"] = choice
    if searched is not None:
        result["search"], result["margins_search"] = searched, margins(searched["fleet"], found)
    if alone is not None:
        result["policy_alone"], result["margins_alone"] = alone, margins(alone["fleet"], found)
    same = against_metrics(run_dir, seeds, policy)
    if same is not None:
        result["reproduces_metrics"] = same != "differs"
        result["reproduces_metrics_to_the_bit"] = same == "exact"
    write_csv(out / "clusters.csv", cluster_table(policy, found, {}))
    labels = [f"c{k}" for k in range(network.n_uavs)]
    if cross:
        t_cross = time.perf_counter()
        jobs = make_jobs(scenario, run_dir, network)
        mats = cross_matrix(scenario, network, run_dir, jobs, seeds, policy)
        _write_cross(mats, labels, out)
        result["cross"] = {k: v.tolist() for k, v in mats.items()}
        timing["cross_s"] = time.perf_counter() - t_cross
    if render:
        result["rendered_frames"] = render_episode(scenario, network, factory, seeds[0], out)
    paper_rows_ = None
    if paper:
        paper_rows_ = _paper_comparison(scenario, network, factory, seeds, policy)
        write_csv(out / "paper.csv", paper_rows_)
        result["paper"] = paper_rows_
    write_json(out / "evaluation.json", result)
    write_json(out / "timing.json", timing)
    if console is not None:
        _print(console, scenario, policy, found, result, labels, out, timing)
        if paper_rows_ is not None:
            from multiswipt.orchestration.run.paper_table import print_paper_table

            print_paper_table(console, scenario.agent.algorithm, network.n_uavs, paper_rows_)
    return out


def searched_fleet(
    scenario, network, learned, seeds: list[int], samples: int, timing: dict[str, Any]
) -> dict[str, Any]:
    """The learned policy with decision-time search on ``seeds``, ``samples`` futures a choice
    (its seconds into ``timing``); what the search cannot use is a one-line error naming
    ``--search``."""
    from multiswipt.search import SEARCH_LABEL, search_factory

    start = time.perf_counter()
    try:
        res = evaluate_controller(scenario, network, search_factory(learned, samples), seeds)
    except ValueError as err:
        if not str(err).startswith("search:"):
            raise
        raise UserError(f"--search: {str(err).removeprefix('search: ')}") from None
    timing["search_s"] = time.perf_counter() - start
    return {"label": f"{scenario.agent.algorithm} {SEARCH_LABEL}", "samples": samples, **res}


def evaluation_seeds(ev, episodes: int | None) -> list[int]:
    """The seeds of ``eval.split`` (``ev``: the run's ``eval``), the first ``episodes`` of them
    where given; test seeds that reach the validation seeds are refused."""
    first = ev.validation_seed if ev.split == "validation" else ev.seed
    seeds = ev.seed_list if episodes is None else [first + k for k in range(episodes)]
    if ev.split == "test" and set(seeds) & set(ev.validation_seed_list):
        raise UserError(
            f"--episodes: test seeds {seeds[0]}-{seeds[-1]} reach the validation seeds "
            f"{ev.validation_seed}-{ev.validation_seed_list[-1]}"
        )
    return seeds


def flown_fleet(scenario, network, run_dir: Path, seeds: list[int]):
    """The run's fleet as every evaluation of it flies on ``seeds``: ``(learned, choice,
    factory)``, its policy (``core -> controller``, from checked checkpoints), its ``eval.choice``
    (None without one) and the controller that flies the choice."""
    jobs = make_jobs(scenario, run_dir, network)
    _check_checkpoints(run_dir, jobs)
    learned = policy_factory(scenario, network, run_dir, jobs)
    choice = run_choice(scenario, network, run_dir, learned, seeds)
    return learned, choice, chosen_factory(learned, choice)


def run_choice(scenario, network, run_dir: Path, learned, seeds: list[int]):
    """The run's ``eval.choice`` (its ``choice.json``; made anew for a run that predates the
    file), or None; its selection seeds must lie apart from ``seeds``."""
    if not scenario.agent.learned or scenario.eval.choice.rule is None:
        return None
    shared = sorted(set(scenario.eval.choice.seeds) & set(seeds))
    if shared:
        raise UserError(
            f"--episodes: evaluation seed {shared[0]} is one of eval.choice's selection seeds"
        )
    choice = read_choice(run_dir, network.n_uavs)
    return make_choice(scenario, network, learned) if choice is None else choice


#: Relative difference within which an evaluation reproduces a run's figures made on another
#: CPU: numpy's vector maths (exp, log, power) takes other SIMD paths on other instruction sets
#: (AVX2 against AVX-512), a last-bit difference in the world's link table.
REPRODUCE_RTOL = 1e-9
CPU_NOTE = "numpy's vector maths differs in the last bit between CPUs"


def against_metrics(run_dir: Path, seeds: list[int], policy: dict[str, Any]) -> str | None:
    """Whether this evaluation's figures equal those in the run's ``metrics.json``: ``exact``
    (to the bit), ``close`` (within ``REPRODUCE_RTOL``, as on another CPU) or ``differs``; None
    when it has none, or was made on other seeds. Figures added to evaluations after the run
    was made (``episode_mean_energy_uj``) are not in its file, so only the figures it holds
    are compared."""
    path = run_dir / "metrics.json"
    try:
        shipped = json.loads(path.read_text(encoding="utf-8")).get("eval") or {}
    except (OSError, ValueError, AttributeError):  # none, or not a record: nothing to compare
        return None
    if not isinstance(shipped, dict):
        return None
    if shipped.get("seeds") != seeds or not shipped.get("policy"):
        return None
    ours = json.loads(json.dumps(policy))
    if _holds(shipped["policy"], ours, 0.0):
        return "exact"
    return "close" if _holds(shipped["policy"], ours, REPRODUCE_RTOL) else "differs"


def _holds(shipped: Any, ours: Any, rtol: float) -> bool:
    """``ours`` has every value of ``shipped``, numbers within ``rtol`` of it (0: to the bit;
    nested dicts by key, lists in order); keys only ``ours`` has are not compared."""
    if isinstance(shipped, dict):
        return isinstance(ours, dict) and all(
            k in ours and _holds(v, ours[k], rtol) for k, v in shipped.items()
        )
    if isinstance(shipped, list):
        return (
            isinstance(ours, list)
            and len(ours) == len(shipped)
            and all(_holds(a, b, rtol) for a, b in zip(shipped, ours, strict=True))
        )
    if rtol and isinstance(shipped, float) and isinstance(ours, (int, float)):
        return abs(ours - shipped) <= rtol * max(abs(shipped), 1.0)
    return shipped == ours


def with_evaluation(
    scenario, baselines: list[str] | None, torch_threads: int | None, split: str | None = None
):
    """The run's scenario with ``baselines`` added to its own (in order, each once), torch on
    ``torch_threads`` and the evaluation on ``split``'s seeds; names are checked as the schema
    checks ``eval.baselines``."""
    from multiswipt.config import EVAL_SPLITS, HEURISTICS

    ev = scenario.eval
    if split is not None:
        if split not in EVAL_SPLITS:
            raise UserError(f"--split: {split!r} is not one of {', '.join(EVAL_SPLITS)}")
        ev = ev.model_copy(update={"split": split})
    if baselines:
        bad = [b for b in baselines if b not in HEURISTICS]
        if bad:
            raise UserError(
                f"--baselines: unknown baseline {bad[0]!r} (choose from {', '.join(HEURISTICS)})"
            )
        ev = ev.model_copy(update={"baselines": list(dict.fromkeys([*ev.baselines, *baselines]))})
    return with_torch_threads(scenario.model_copy(update={"eval": ev}), torch_threads)


def _print(console, scenario, policy, baselines, result, labels, out: Path, timing) -> None:
    from multiswipt.heuristics import HEURISTIC_LABELS
    from multiswipt.orchestration.run.tables import (
        alone_lines,
        fitted_table,
        margin_lines,
        search_lines,
    )

    def of(b, c):
        return next(x for x in b["clusters"] if x["cluster"] == c["cluster"])

    rows = [
        (
            str(c["cluster"]),
            str(c["n_terminals"]),
            f"{c['return']:.1f}",
            f"{c['mean_energy_uj']:.1f}",
            *[f"{of(b, c)['return']:.1f}" for b in baselines.values()],
        )
        for c in policy["clusters"]
    ]
    console.print(
        fitted_table(
            console,
            f"{scenario.name}: {scenario.agent.algorithm} per cluster",
            (
                "cluster",
                "terminals",
                "return",
                "mean uJ",
                *[f"{HEURISTIC_LABELS.get(b, b)} return" for b in baselines],
            ),
            rows,
            keep=3,
        )
    )
    for line in (
        margin_lines(result["margins"], timing) + alone_lines(result) + search_lines(result)
    ):
        console.print(line)
    if result["run_status"] != "done":
        console.print(f"run status: {result['run_status']} (its latest checkpoints were evaluated)")
    if "reproduces_metrics" in result:
        said = (
            "NOT reproduced"
            if not result["reproduces_metrics"]
            else "reproduced exactly"
            if result["reproduces_metrics_to_the_bit"]
            else f"reproduced to {REPRODUCE_RTOL:g} (not to the bit: {CPU_NOTE})"
        )
        console.print(f"the run's metrics.json (same seeds): {said}")
    cross = result.get("cross")
    if cross is not None:
        rows = [(labels[j], *[f"{v:.0f}" for v in row]) for j, row in enumerate(cross["return"])]
        console.print(
            fitted_table(
                console,
                "cross evaluation: return (row: policy of cluster, column: cluster)",
                ("policy", *labels),
                rows,
            )
        )
        console.print(
            f"cross evaluation: {timing['cross_s']:.1f} s on "
            f"{scenario.train.torch_threads} torch thread(s)"
        )
    console.print(f"evaluation folder: {out}")
