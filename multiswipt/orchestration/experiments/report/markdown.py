"""``report.md``: each section of a study's report as lines of Markdown."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np

from multiswipt.heuristics import HEURISTIC_LABELS
from multiswipt.orchestration.experiments.report.bounds import bounds_section
from multiswipt.orchestration.experiments.report.claims import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    Claim,
    ablation_pairs,
)
from multiswipt.orchestration.experiments.report.plots import paper_layout, paper_row
from multiswipt.orchestration.experiments.report.tables import done_values, study_wall
from multiswipt.orchestration.run.evaluation import BOUND

# -- report.md ----------------------------------------------------------------------------------


def _fmt(v: Any, digits: int = 1) -> str:
    if v is None or v == "" or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    v = float(v)
    if abs(v) < 10:
        digits = max(digits, 3)
    return f"{v:.{digits}f}"


def _interval(r: dict[str, Any] | None, scale: float = 1.0) -> str:
    if r is None or not r.get("n"):
        return "missing"
    m = float(r["mean"]) * scale
    if r["n"] < 2:
        return f"{_fmt(m)} (n=1)"
    return (
        f"{_fmt(m)} [{_fmt(float(r['ci95_low']) * scale)}, {_fmt(float(r['ci95_high']) * scale)}]"
    )


def _budget(study) -> str:
    steps = sorted({c.spec.train.steps for c in study.cells})
    horizon = study.cells[0].spec.physics.horizon_slots
    profiles = sorted({c.spec.agent.profile for c in study.cells})
    reset = sorted({str(c.spec.train.reset_seed) for c in study.cells})
    eps = ", ".join(f"{s} steps ({-(-s // horizon)} episodes of {horizon} slots)" for s in steps)
    how = (
        "a fresh episode each time"
        if reset == ["None"]
        else "every training episode is that episode of the layout, the paper's reset"
    )
    return (
        f"train.steps = {eps} per cell; agent.profile = {', '.join(profiles)}; "
        f"train.reset_seed = {', '.join(reset)} ({how})"
    )


def floor_cells(rows: list[dict[str, Any]], scenario: str, algorithm: str) -> tuple[int, int]:
    """(cells whose batteries all end at the floor, done cells) of one configuration: final
    Jain 1 with no terminal alive, the fairness of an emptied network."""
    done = [
        r
        for r in rows
        if r["scenario"] == scenario and r["algorithm"] == algorithm and r["status"] == "done"
    ]
    floor = sum(
        float(r["final_jain"]) > 1.0 - 1e-9 and float(r["alive_share"]) == 0.0 for r in done
    )
    return floor, len(done)


def _floor_note(claim: Claim, rows: list[dict[str, Any]]) -> list[str]:
    """For a claim on the final Jain index or battery: the cells that emptied every battery."""
    figures = {x.figure for x in claim.comparisons}
    pairs = dict.fromkeys(
        (x.scenario, name)
        for x in claim.comparisons
        if x.figure in ("final_jain", "final_energy_uj")
        for name in (x.a, x.b)
    )
    counts = {pair: floor_cells(rows, *pair) for pair in pairs}
    found = [f"{a} {k} of {n} on {s}" for (s, a), (k, n) in counts.items() if k]
    if not found:
        return []
    text = [f"Cells whose batteries all end at the floor E_min (none alive): {'; '.join(found)}."]
    if "final_jain" in figures:
        text.append(
            "Their final Jain index is 1.000 (every battery equal): the index scores an "
            "emptied network as perfectly fair; `alive_share` in `cells.csv` shows the cost."
        )

    def emptied(scenario: str, label: str) -> bool:
        k, n = counts[(scenario, label)]
        return n > 0 and k == n

    ties = [
        f"{x.a} vs {x.b} on {x.scenario}"
        for x in claim.comparisons
        if x.figure == "final_energy_uj" and emptied(x.scenario, x.a) and emptied(x.scenario, x.b)
    ]
    if ties:
        text.append(
            f"Both sides of {'; '.join(ties)} end every seed so: they tie at E_min, "
            "+0.0 % with no spread, not resolved."
        )
    return [" ".join(text), ""]


#: Seeds whose held-out returns agree within this share of their mean learned one behaviour.
AGREE_REL = 1e-3


def agreeing_configurations(
    study, rows: list[dict[str, Any]]
) -> list[tuple[str, str, float, float]]:
    """``(scenario, algorithm, lowest, highest return)`` of each configuration with at least 3
    done seeds whose held-out returns all lie within ``AGREE_REL`` of their mean: seeds that
    learned one and the same behaviour whatever their seed (a collapse, as a rule)."""
    found = []
    for name in study.scenarios:
        for label in study.spec.algorithms:
            v = np.array(list(done_values(rows, name, label, "return").values()))
            if v.size >= 3 and np.ptp(v) <= AGREE_REL * max(abs(float(v.mean())), 1.0):
                found.append((name, label, float(v.min()), float(v.max())))
    return found


def _agree_note(study, rows: list[dict[str, Any]]) -> list[str]:
    found = agreeing_configurations(study, rows)
    if not found:
        return []
    listed = "; ".join(f"`{a}` on {s} ({lo:.2f} to {hi:.2f})" for s, a, lo, hi in found)
    return [
        "**Seeds that agree.** Every seed of these configurations scores the same held-out "
        f"return, within {AGREE_REL:.1%} of it: {listed}. They learned one behaviour whatever "
        "their seed (compare their E_total and alive share below), which as a rule is a "
        "collapsed policy rather than an answer to the layout; read their comparisons so.",
        "",
    ]


def rules_section(study, rows: list[dict[str, Any]], summary: list[dict[str, Any]]) -> list[str]:
    """Per layout: the best heuristic against the best learner, on return and final battery,
    and how many learned cells beat the best heuristic at all."""
    look = {(r["scenario"], r["algorithm"], r["figure"]): r for r in summary}
    out = [
        "## Learners against the hand-written rules",
        "",
        "The best heuristic of each layout on the same evaluation seeds, against the learner "
        "with the highest mean over seeds [95 % t-interval], and the learned cells (every "
        "algorithm and seed) above that heuristic.",
        "",
        "| layout | figure | best rule | best learner | learned cells above the best rule |",
        "|---|---|---|---|---|",
    ]
    body = []
    for name in study.scenarios:
        for figure, label in (("return", "return"), ("final_energy_uj", "final energy (uJ)")):
            # The deployable rules: the oracle knows the future, so it is a bound, not a rule.
            rules = {
                r["algorithm"]: float(r["mean"])
                for r in summary
                if r["scenario"] == name
                and r["kind"] == "heuristic"
                and r["figure"] == figure
                and r["algorithm"] != BOUND
            }
            learned = {
                a: look[(name, a, figure)]
                for a in study.spec.algorithms
                if look.get((name, a, figure), {}).get("n")
            }
            if not rules or not learned:
                continue
            rule = max(rules, key=rules.get)
            best = max(learned, key=lambda a: float(learned[a]["mean"]))
            values = [
                v
                for a in study.spec.algorithms
                for v in done_values(rows, name, a, figure).values()
            ]
            above = sum(v > rules[rule] for v in values)
            body.append(
                f"| {name} | {label} | {rule} {_fmt(rules[rule])} | {best} "
                f"{_interval(learned[best])} | {above} of {len(values)} |"
            )
    return out + body + [""] if body else []


def render_report(
    study, rows, summary, claims, extras, plots: list[str], info: dict[str, Any]
) -> str:
    """The whole of ``report.md``, section by section."""
    lines = _head(study, rows, info)
    lines += _missing(rows)
    claims_lines, tested = _claims_section(claims, rows)
    lines += claims_lines
    lines += rules_section(study, rows, summary)
    lines += bounds_section(study, rows, summary)
    lines += _agree_note(study, rows)
    lines += _extras_section(study, extras, bool(tested))
    lines += _figures_section(study, summary)
    if plots:
        lines += ["## Plots", "", *(f"![{p}](plots/{p})" for p in plots), ""]
    lines += [
        "## Files",
        "",
        "- `cells.csv`: one row per cell (status, run folder, every evaluation figure, "
        "final and time mean; `train_episode_*` on the training episode)",
        "- `summary.csv`: per scenario, algorithm and figure: n, mean, 95 % t-interval "
        "(heuristics: their mean, as references)",
        "- `cells/<scenario>/<algorithm>/s<seed>/<run>/`: each cell's run folder",
        "",
    ]
    return "\n".join(lines)


def _head(study, rows, info: dict[str, Any]) -> list[str]:
    """The command, the code versions, the budget, the seeds, the cells done and the wall time."""
    from multiswipt.orchestration.experiments.cells import code_version, duration_text

    seeds = study.scenarios[next(iter(study.scenarios))].eval.seed_list
    cmds = info.get("commands") or []
    last = cmds[-1] if cmds else {"command": "(no cells trained yet)", "version": code_version()}
    made = Counter(r.get("version") or "unknown" for r in rows if r["status"] == "done")
    versions = "; ".join(f"`{v}` finished {n} cell(s)" for v, n in made.items())
    wall, parts, open_parts = study_wall(cmds)
    done = sum(r["status"] == "done" for r in rows)
    return [
        f"# Study `{study.spec.name}`",
        "",
        f"- command: `{last['command']}`"
        + (
            f" (and {len(cmds) - 1} earlier invocation(s), listed in `study.json`)"
            if len(cmds) > 1
            else ""
        ),
        f"- report written by: `{code_version()}`",
        f"- code version: `{last['version']}`"
        + (
            f" (by cell: {versions}; the invocation under way when each cell finished, "
            "`version` in `cells.csv`)"
            if len(made) > 1
            else ""
        ),
        f"- budget: {_budget(study)}",
        f"- training seeds: {', '.join(map(str, study.spec.seed_list))}; evaluation seeds "
        f"(shared by every cell and by the heuristics): {', '.join(map(str, seeds))}",
        f"- cells: {done} of {len(rows)} done",
        f"- wall time: {duration_text(wall)} over {parts} part(s) (each invocation from its "
        "start to its end in `study.json`; the time between parts is not counted)"
        + (f"; {open_parts} invocation(s) without a recorded end left out" if open_parts else ""),
        "",
    ]


def _missing(rows) -> list[str]:
    """The cells not done, by configuration and state."""
    from multiswipt.orchestration.experiments.cells import FINISHED

    missing = [r for r in rows if r["status"] != "done"]
    if not missing:
        return []
    lines = ["**Missing cells** (not done; their figures are left out of every interval):", ""]
    groups: dict[tuple[str, str, str], list[str]] = {}
    for r in missing:
        groups.setdefault((r["scenario"], r["algorithm"], r["status"]), []).append(str(r["seed"]))
    lines += [
        f"- `{s}/{a}`, seeds {', '.join(seeds)}: {status}"
        + ("" if status in FINISHED else " (a later `multiswipt study` continues them)")
        for (s, a, status), seeds in groups.items()
    ]
    return lines + [""]


#: How every comparison of the report is made and judged.
METHOD = (
    "Figures of the held-out evaluation (fleet-wide, mean over the evaluation episodes "
    "of each cell). Each comparison pairs the two algorithms by training seed; its "
    f"interval is a 95 % percentile bootstrap of the seeds ({BOOTSTRAP_RESAMPLES} "
    f"resamples, numpy generator seed {BOOTSTRAP_SEED}) of the relative difference of "
    "the means (% of the second algorithm's mean) or, for figures in units, of the "
    "difference. A comparison is **supported** when the whole interval lies beyond its "
    "threshold, **contradicted** when it lies wholly on the other side, else **not "
    "resolved at this budget**"
)


def _claims_section(claims, rows) -> tuple[list[str], list]:
    """The paper's headline claims, each with its comparisons; and the claims tested here."""
    lines = ["## The paper's headline claims", ""]
    if claims and all(c.absent for c in claims):
        return lines + [
            "None is tested here: the claims compare the plain learners `sac_sk`, "
            "`sac`, `td3`, `ddpg` and `ppo`, and this study names none of them.",
            "",
        ], []
    lines += [
        METHOD + "; a claim is supported when all its comparisons are, contradicted "
        'when any is. "paper in CI" says whether the paper\'s own figure lies inside '
        "our interval (the direction and the size of a gain are different questions).",
        "",
    ]
    for k, c in enumerate(claims, 1):
        lines += [f"### {k}. {c.text}: **{c.verdict}**", "", f"Rule: {c.rule}.", ""]
        if c.absent:
            lines += [f"Not tested here: {c.absent}.", ""]
            continue
        lines += [
            "| layout | comparison | figure | ours [95 % CI] | paper | paper in CI | verdict |",
            "|---|---|---|---|---|---|---|",
        ]
        for x in c.comparisons:
            tag = f" ({x.tag})" if x.tag else ""
            lines.append(
                f"| {x.scenario}{tag} | {x.a} vs {x.b} | {x.figure}"
                f"{' per UAV' if x.per_uav else ''} | {x.ours()} | {x.paper_text()} | "
                f"{x.paper_inside()} | {x.verdict} |"
            )
        lines.append("")
        lines += _floor_note(c, rows)
    return lines, claims


def _extras_section(study, extras, claims_tested: bool) -> list[str]:
    """The ablations' and the study's own comparisons."""
    if not extras:
        return []
    lines = [
        "## Other comparisons (ablations and the study's own pairs)"
        if claims_tested
        else "## Comparisons",
        "",
        ("Same rule, threshold 0" if claims_tested else METHOD + "; the threshold is 0")
        + ": a positive difference means the first is ahead.",
        "",
    ]
    named = list(
        dict.fromkeys(x for pair in ablation_pairs(study) for x in pair if x in study.spec.variants)
    )
    if named:
        lines += [
            "Each ablation is set against SAC-SK (what the part it lacks adds) and "
            "against the learner it configures (what the part it has brings to it):",
            "",
        ]
        for label in named:
            v = study.spec.variants[label]
            hp = ", ".join(f"{k}={val}" for k, val in v.hyperparameters.items())
            lines.append(f"- `{label}`: {v.algorithm}" + (f" with {hp}" if hp else ""))
        lines.append("")
    lines += [
        "| layout | comparison | figure | ours [95 % CI] | verdict |",
        "|---|---|---|---|---|",
    ]
    lines += [
        f"| {x.scenario} | {x.a} vs {x.b} | {x.figure} | {x.ours()} | {x.verdict} |" for x in extras
    ]
    return lines + [""]


def _figures_section(study, summary) -> list[str]:
    """Per layout, every configuration's Fig. 8 figures and the heuristics'."""
    paper_any = any(paper_layout(study, name) for name in study.scenarios)
    lines = [
        "## Fig. 8 figures" if paper_any else "## Figures",
        "",
        "Mean over training seeds [95 % t-interval] of the held-out evaluation"
        + (
            "; the paper's value (one run, final or time mean not stated) in the last columns"
            if paper_any
            else ""
        )
        + ". Time means and every other figure are in "
        "`summary.csv`.",
        "",
    ]
    look = {(r["scenario"], r["algorithm"], r["figure"]): r for r in summary}
    for name in study.scenarios:
        n_uavs = next(c.spec.fleet.n_uavs for c in study.cells if c.scenario == name)
        extra = paper_layout(study, name)
        lines += [
            f"### {name}",
            "",
            "| algorithm | n | return | final energy (uJ) | final Jain | alive at the end "
            "| E_total per UAV (J) |"
            + (" paper energy | paper Jain | paper E_total |" if extra else ""),
            "|---|---|---|---|---|---|---|" + ("---|---|---|" if extra else ""),
        ]
        for label in study.spec.algorithms:
            r = look.get((name, label, "final_energy_uj"))
            paper = paper_row(study, name, label)
            p = [
                _fmt(paper[k], 2) if paper else "-" for k in ("energy_uj", "jain", "energy_total_j")
            ]
            lines.append(
                f"| {label} | {r['n'] if r else 0} | "
                f"{_interval(look.get((name, label, 'return')))} | "
                f"{_interval(r)} | {_interval(look.get((name, label, 'final_jain')))} | "
                f"{_interval(look.get((name, label, 'alive_share')))} | "
                f"{_interval(look.get((name, label, 'energy_total_j')), 1.0 / n_uavs)} |"
                + (" " + " | ".join(p) + " |" if extra else "")
            )
        heur = sorted(
            {r["algorithm"] for r in summary if r["scenario"] == name and r["kind"] == "heuristic"}
        )
        for h in heur:
            g = {
                k: look.get((name, h, k), {}).get("mean")
                for k in (
                    "return",
                    "final_energy_uj",
                    "final_jain",
                    "alive_share",
                    "energy_total_j",
                )
            }
            e = None if g["energy_total_j"] is None else g["energy_total_j"] / n_uavs
            lines.append(
                f"| *{HEURISTIC_LABELS.get(h, h)}* (heuristic) | - | {_fmt(g['return'])} | "
                f"{_fmt(g['final_energy_uj'])} | "
                f"{_fmt(g['final_jain'])} | {_fmt(g['alive_share'])} | {_fmt(e)} |"
                + (" - | - | - |" if extra else "")
            )
        lines.append("")
    return lines
