"""A study report's rows of learners from other libraries (the study file's ``references``):
folders written by ``benchmarks/benchmarl_reference.py``, one ``<algorithm>/s<seed>/result.json``
per cell, each policy judged by this project's evaluator on the scenario's evaluation seeds. They
are set beside the study's own configurations on the same layout, with ``triage`` and the
``oracle``; a reference whose layout or evaluation seeds are not a study scenario's is named and
left out, never compared."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from multiswipt.orchestration.run.evaluation import BOUND, RULE, share_pct

#: The figures of the section: (result key, how the table names it).
FIGURES = (("return", "return"), ("mean_energy_uj", "mean battery (uJ)"))
#: The sections of a scenario that make its env (the learner's sections and the name aside): a
#: reference is compared with the cells only where these and the evaluation seeds are equal.
ENV_SECTIONS = ("seed", "physics", "reward", "layout", "fleet", "observation", "action")


def env_of(scenario: Any) -> dict[str, Any]:
    """The env-making sections of a scenario, as JSON data."""
    data = scenario.model_dump(mode="json")
    return {k: data[k] for k in ENV_SECTIONS}


def load_references(folders: list[Path]) -> list[dict[str, Any]]:
    """One row per finished reference cell under ``folders`` (its result.json)."""
    rows = []
    for folder in folders:
        for path in sorted(Path(folder).glob("*/s*/result.json")):
            try:
                res = json.loads(path.read_text(encoding="utf-8"))
                rows.append(
                    {
                        "library": "BenchMARL",
                        "algorithm": str(res["algorithm"]),
                        "seed": int(res["seed"]),
                        "scenario": str(res["scenario"]),
                        "eval_seeds": [int(s) for s in res["eval_seeds"]],
                        "env_steps": int(res["env_steps"]),
                        "s_per_env_step": float(res["s_per_env_step"]),
                        "folder": str(folder),
                        "env": res.get("env"),
                        **{k: float(res["fleet"][k]) for k, _ in FIGURES},
                    }
                )
            except (OSError, ValueError, KeyError, TypeError) as err:
                rows.append({"error": f"{path}: not a reference result ({err})"})
    return rows


def _t(values: list[float]) -> str:
    """The mean with the half-width of its 95 % Student-t interval (none under two values)."""
    from multiswipt.orchestration.run.report import t_half_width

    v = np.asarray(values, float)
    if v.size < 2:
        return f"{v.mean():.1f}"
    return f"{v.mean():.1f} ± {float(t_half_width(v)):.1f}"


def references_section(
    study, rows: list[dict[str, Any]], summary: list[dict[str, Any]], refs: list[dict[str, Any]]
) -> list[str]:
    """Per layout: the study's configurations and each reference learner, mean ± 95 % t over
    their training seeds on the held-out evaluation seeds, against ``triage``, with the cost of
    an env step; and which side leads."""
    if not refs:
        return []
    heur = {
        (r["scenario"], r["algorithm"], r["figure"]): float(r["mean"])
        for r in summary
        if r["kind"] == "heuristic"
    }
    seeds_of = {c.scenario: c.spec.eval.seed_list for c in study.cells}
    envs_of = {c.scenario: env_of(c.spec) for c in study.cells}
    out = [
        "## Learners of other libraries",
        "",
        "Reference learners trained by their own library (`benchmarks/benchmarl_reference.py`, "
        "`multiswipt.integrations.benchmarl`) and judged by this project's evaluator on the same "
        "held-out seeds as the cells: mean ± half-width of the 95 % t-interval over training "
        'seeds. "s / env step" is the training wall time over the env steps (fleet slots); '
        "the study's own rows take theirs from each seed's run (a batch's seeds share one "
        "batch's time).",
        "",
    ]
    bad = [r["error"] for r in refs if "error" in r]
    good = [r for r in refs if "error" not in r]
    off = sorted(
        {
            f"{r['folder']}: {r['algorithm']} on {r['scenario']} ({why})"
            for r in good
            if (why := _unlike(r, seeds_of, envs_of))
        }
    )
    good = [r for r in good if not _unlike(r, seeds_of, envs_of)]
    head = "| layout | configuration | n | env steps | " + " | ".join(
        f"{label} | vs {RULE}" for _, label in FIGURES
    )
    out += [head + " | % of oracle (return) | s / env step |", "|---|---|---|---|" + "---|" * 6]
    leads = []
    for name in study.scenarios:
        theirs = [r for r in good if r["scenario"] == name]
        if theirs:
            table, lead = _layout_rows(study, name, rows, theirs, heur)
            out += table
            leads += [lead] if lead else []
    out += ["", *leads, ""] if leads else [""]
    for text in off:
        out.append(f"- Not compared: {text}.")
    for text in bad:
        out.append(f"- Not read: {text}.")
    return out + [""]


def _layout_rows(
    study, name: str, rows: list[dict[str, Any]], theirs: list[dict[str, Any]], heur: dict
) -> tuple[list[str], str]:
    """One layout's rows (the study's configurations, then each reference learner) and the
    sentence saying which side leads on return ('' without both sides)."""
    out: list[str] = []
    best_ours: tuple[float, str] | None = None
    for label in study.spec.algorithms:
        done = [
            r
            for r in rows
            if r["scenario"] == name and r["algorithm"] == label and r["status"] == "done"
        ]
        if not done:
            continue
        steps = int(done[0]["train_steps"])
        walls = [float(r["train_wall_s"]) for r in done if r.get("train_wall_s")]
        cost = f"{np.mean(walls) / steps:.4f}" if walls else "-"
        cells = _figure_cells(name, [{k: float(r[k]) for k, _ in FIGURES} for r in done], heur)
        out.append(f"| {name} | {label} | {len(done)} | {steps} | {cells} | {cost} |")
        mean = float(np.mean([float(r["return"]) for r in done]))
        if best_ours is None or mean > best_ours[0]:
            best_ours = (mean, label)
    best_theirs: tuple[float, str] | None = None
    for algorithm in dict.fromkeys(r["algorithm"] for r in theirs):
        mine = [r for r in theirs if r["algorithm"] == algorithm]
        steps = sorted({r["env_steps"] for r in mine})
        cost = f"{np.mean([r['s_per_env_step'] for r in mine]):.4f}"
        cells = _figure_cells(name, mine, heur)
        label = f"{mine[0]['library']} {algorithm.upper()}"
        out.append(
            f"| {name} | {label} | {len(mine)} | {'/'.join(map(str, steps))} | {cells} | {cost} |"
        )
        mean = float(np.mean([r["return"] for r in mine]))
        if best_theirs is None or mean > best_theirs[0]:
            best_theirs = (mean, label)
    if not (best_ours and best_theirs):
        return out, ""
    ahead = best_theirs[0] > best_ours[0]
    return out, (
        f"On {name} the best of ours on return is {best_ours[1]} ({best_ours[0]:.1f}), the best "
        f"reference {best_theirs[1]} ({best_theirs[0]:.1f}): "
        + (
            "**the reference learner is ahead of every configuration of ours**."
            if ahead
            else "ours leads."
        )
    )


def _unlike(ref: dict[str, Any], seeds_of: dict, envs_of: dict) -> str:
    """Why a reference cannot stand beside the cells ('' when it can)."""
    name = ref["scenario"]
    if name not in seeds_of:
        return "not a layout of this study"
    if seeds_of[name] != ref["eval_seeds"]:
        return "other evaluation seeds"
    if ref["env"] is None:
        return "its result does not record its env"
    diff: list[str] = []
    for key, mine in envs_of[name].items():
        theirs = ref["env"].get(key)
        if isinstance(mine, dict) and isinstance(theirs, dict):
            diff += [
                f"{key}.{f}"
                for f in sorted(set(mine) | set(theirs))
                if mine.get(f) != theirs.get(f)
            ]
        elif mine != theirs:
            diff.append(key)
    return f"another env: {', '.join(diff)} differ" if diff else ""


def _figure_cells(name: str, values: list[dict[str, float]], heur: dict) -> str:
    cells = []
    for key, _ in FIGURES:
        v = [x[key] for x in values]
        rule = heur.get((name, RULE, key))
        cells += [_t(v), "-" if rule is None else f"{float(np.mean(v)) - rule:+.1f}"]
    oracle = heur.get((name, BOUND, "return"))
    mean = float(np.mean([x["return"] for x in values]))
    share = None if oracle is None else share_pct(mean, oracle)
    cells.append("-" if share is None else f"{share:.1f} %")
    return " | ".join(cells)
