"""BenchMARL's MAPPO and MASAC as reference rows: trained at our env-step budget, judged on the
scenario's held-out evaluation seeds by our evaluator, beside its rules and oracle.

    python benchmarks/benchmarl_reference.py                    # large_area, mappo,masac x 0,1,2
    python benchmarks/benchmarl_reference.py --algorithms masac --seeds 0 --steps 6000 \\
        --set train.seed=3 --setting off_policy_train_batch_size=128 --out /tmp/bm

Needs the ``marl`` extra. Each cell (algorithm, seed) is trained by
``multiswipt.integrations.benchmarl.train_reference`` (its docstring and ``REFERENCE_SETTINGS``
say which BenchMARL settings and why) and written to ``<out>/<algo>/s<seed>/result.json``
beside BenchMARL's csv logs and the policy's weights; a cell whose result.json exists is
skipped, so a run resumes where it stopped. At the end ``<out>/summary.csv`` (one row per
finished cell) and ``<out>/report.md`` (per algorithm: each seed, the mean with a 95 %
t-interval over the seeds run, triage and the oracle on the same seeds, the cost) are written
from every result.json in ``<out>``. The baselines are evaluated once per session, when a cell
is to be trained. One torch thread.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

#: The columns of summary.csv.
COLUMNS = (
    "algorithm",
    "seed",
    "env_steps",
    "return",
    "mean_energy_uj",
    "final_energy_uj",
    "jain",
    "train_wall_s",
    "setup_s",
    "s_per_env_step",
    "triage_return",
    "triage_mean_energy_uj",
    "oracle_return",
    "oracle_mean_energy_uj",
)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="scenarios/large_area.yaml", help="scenario YAML")
    p.add_argument("--algorithms", default="mappo,masac", help="comma-separated: mappo, masac")
    p.add_argument("--seeds", default="0,1,2", help="comma-separated experiment seeds")
    p.add_argument("--steps", type=int, default=36000, help="env steps (fleet slots) per run")
    p.add_argument("--out", default="results/benchmarl_reference", help="output folder")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override, as multiswipt run --set (repeatable)",
    )
    p.add_argument(
        "--setting",
        dest="settings",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="BenchMARL ExperimentConfig field over REFERENCE_SETTINGS, VALUE as JSON (repeatable)",
    )
    return p.parse_args(argv)


def parse_settings(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs, each VALUE read as JSON (a bare word stays a string)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"--setting {item!r}: expected KEY=VALUE")
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError:
            out[key] = text
    return out


def check_grid(args: argparse.Namespace, algorithms: list[str]) -> None:
    """Refuse an unknown algorithm, setting or budget before anything runs."""
    from multiswipt.integrations.benchmarl import reference_settings

    settings = parse_settings(args.settings)
    for algorithm in algorithms:
        try:
            reference_settings(algorithm, args.steps, settings)
        except ValueError as err:
            raise SystemExit(f"{algorithm}: {err}") from err


def cell_path(out: Path, algorithm: str, seed: int) -> Path:
    """Where a cell's result.json lives."""
    return out / algorithm / f"s{seed}" / "result.json"


def scenario_digest(sc: Any) -> str:
    """SHA-256 of the resolved scenario (every default filled in)."""
    text = json.dumps(sc.model_dump(mode="json"), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def check_folder(out: Path, digest: str) -> None:
    """Refuse to add cells to a folder whose finished cells (of any algorithm) were made on
    another scenario: a folder's report and a study compare one env's references."""
    for path in sorted(out.glob("*/s*/result.json")):
        if json.loads(path.read_text()).get("scenario_sha256") != digest:
            raise SystemExit(
                f"{path}: made with another scenario than this run's (its --scenario and --set);"
                " use another --out (or remove the cell to redo it)"
            )


def check_done(path: Path, steps: int, settings: dict[str, Any]) -> None:
    """Refuse to resume over a finished cell of another budget or settings."""
    res = json.loads(path.read_text())
    same = res.get("env_steps") == steps and res.get("settings") == json.loads(json.dumps(settings))
    if not same:
        raise SystemExit(
            f"{path}: made with another budget or settings than this run's;"
            " use another --out (or remove the cell to redo it)"
        )


def run_cells(args: argparse.Namespace, cells: list[tuple[str, int]]) -> None:
    """Train and evaluate every cell whose result.json is missing (after checking that the
    folder's finished cells were made with this run's scenario, and this grid's with its budget
    and settings)."""
    from multiswipt.config import load_scenario
    from multiswipt.integrations.benchmarl import reference_settings, train_reference
    from multiswipt.network import build_network
    from multiswipt.orchestration.experiments.report.references import env_of
    from multiswipt.orchestration.run.evaluation import evaluate_baselines

    sc = load_scenario(args.scenario, args.overrides)
    settings, digest = parse_settings(args.settings), scenario_digest(sc)
    check_folder(args.out, digest)
    todo = []
    for algorithm, seed in cells:
        path = cell_path(args.out, algorithm, seed)
        if not path.exists():
            todo.append((algorithm, seed))
            continue
        check_done(path, args.steps, reference_settings(algorithm, args.steps, settings))
        print(f"{algorithm} s{seed}: done already, skipped", flush=True)
    if not todo:
        return
    seeds = sc.eval.seed_list
    print(f"baselines {list(sc.eval.baselines)} on {len(seeds)} eval seeds ...", flush=True)
    network = build_network(sc)
    baselines = {n: r["fleet"] for n, r in evaluate_baselines(sc, network, seeds).items()}
    for algorithm, seed in todo:
        path = cell_path(args.out, algorithm, seed)
        print(f"{algorithm} s{seed}: training {args.steps} env steps ...", flush=True)
        res = train_reference(sc, algorithm, seed, args.steps, path.parent, settings, baselines)
        res.update(
            scenario_file=str(args.scenario),
            overrides=list(args.overrides),
            scenario_sha256=digest,
            env=env_of(sc),  # what a study's report compares with its cells' envs
        )
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(res, indent=1))
        tmp.replace(path)  # a cell is done only once its whole result is written
        fleet = res["fleet"]
        print(
            f"{algorithm} s{seed}: return {fleet['return']:.1f}, mean battery "
            f"{fleet['mean_energy_uj']:.2f} uJ, {res['train_wall_s']:.0f} s "
            f"({res['s_per_env_step'] * 1e3:.2f} ms/env step)",
            flush=True,
        )


def summary_rows(out: Path) -> list[dict[str, Any]]:
    """One row per finished cell in ``out``, this run's grid or an earlier one's (a later run of
    one algorithm keeps the others' rows)."""
    rows = []
    for path in sorted(out.glob("*/s*/result.json")):
        res = json.loads(path.read_text())
        algorithm, seed = res["algorithm"], res["seed"]
        row: dict[str, Any] = {
            "algorithm": algorithm,
            "seed": seed,
            **{k: res[k] for k in ("env_steps", "train_wall_s", "setup_s", "s_per_env_step")},
            **{k: res["fleet"][k] for k in ("return", "mean_energy_uj", "final_energy_uj", "jain")},
        }
        for name in ("triage", "oracle"):
            base = res["baselines"].get(name)
            for k in ("return", "mean_energy_uj"):
                row[f"{name}_{k}"] = None if base is None else base[k]
        rows.append(row)
    return rows


def t_interval(values: list[float]) -> tuple[float, float | None]:
    """The mean and the half-width of its 95 % Student-t interval (None under two values)."""
    from scipy import stats

    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return float(v.mean()), None
    half = float(stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))
    return float(v.mean()), half


def _pm(mean: float, half: float | None, digits: int) -> str:
    return f"{mean:.{digits}f}" + ("" if half is None else f" ± {half:.{digits}f}")


def _num(value: float | None, digits: int) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def report_lines(rows: list[dict[str, Any]], args: argparse.Namespace) -> list[str]:
    """report.md: per algorithm, each seed, the mean with a 95 % t-interval, the cost."""
    lines = [
        f"# BenchMARL reference rows: {args.scenario}",
        "",
        f"Budget {args.steps} env steps (fleet slots) per run; scenario overrides "
        f"{args.overrides or 'none'}; settings over REFERENCE_SETTINGS {args.settings or 'none'}.",
        "Figures: our evaluator, deterministic policy, the scenario's eval seeds (means over "
        "them). Intervals: mean ± half-width of the 95 % Student-t interval over the seeds run.",
        "",
    ]
    if not rows:
        return [*lines, "No cell has finished yet."]
    first = rows[0]
    lines += [
        f"Triage: return {_num(first['triage_return'], 1)}, mean battery "
        f"{_num(first['triage_mean_energy_uj'], 2)} µJ. Oracle: return "
        f"{_num(first['oracle_return'], 1)}, mean battery "
        f"{_num(first['oracle_mean_energy_uj'], 2)} µJ.",
        "",
    ]
    for algorithm in dict.fromkeys(r["algorithm"] for r in rows):
        mine = [r for r in rows if r["algorithm"] == algorithm]
        lines += [
            f"## {algorithm}",
            "",
            "| seed | env steps | return | mean battery (µJ) | train s | ms / env step |",
            "|---:|---:|---:|---:|---:|---:|",
        ]
        for r in mine:
            lines.append(
                f"| {r['seed']} | {r['env_steps']} | {r['return']:.1f} | "
                f"{r['mean_energy_uj']:.2f} | {r['train_wall_s']:.0f} | "
                f"{r['s_per_env_step'] * 1e3:.2f} |"
            )
        ret, bat = (t_interval([r[k] for r in mine]) for k in ("return", "mean_energy_uj"))
        cost = t_interval([r["train_wall_s"] for r in mine])
        step = t_interval([r["s_per_env_step"] * 1e3 for r in mine])
        lines += [
            f"| mean (n={len(mine)}) | | {_pm(*ret, 1)} | {_pm(*bat, 2)} | {_pm(*cost, 0)} | "
            f"{_pm(*step, 2)} |",
            "",
        ]
        oracle = first["oracle_return"]
        if oracle is not None and oracle > 0.0:
            lines += [f"Return as a share of the oracle's: {100.0 * ret[0] / oracle:.1f} %.", ""]
    return lines


def write_outputs(out: Path, rows: list[dict[str, Any]], args: argparse.Namespace) -> None:
    """summary.csv and report.md."""
    out.mkdir(parents=True, exist_ok=True)
    with (out / "summary.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    (out / "report.md").write_text("\n".join(report_lines(rows, args)) + "\n")


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)
    args = parse_args(argv)
    args.out = Path(args.out)
    algorithms = [a.strip() for a in args.algorithms.split(",") if a.strip()]
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    cells = [(a, s) for a in algorithms for s in seeds]
    check_grid(args, algorithms)
    run_cells(args, cells)
    rows = summary_rows(args.out)
    write_outputs(args.out, rows, args)
    # the report covers every finished cell of the folder, this run's and earlier ones
    done = {(r["algorithm"], int(r["seed"])) for r in rows}
    print(
        f"{sum(c in done for c in cells)} of this run's {len(cells)} cells done, "
        f"{len(rows)} in the folder's report: {args.out / 'report.md'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
