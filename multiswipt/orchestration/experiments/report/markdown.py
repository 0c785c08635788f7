"""``report.md``: each section of a study's report as lines of Markdown."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np

from multiswipt.heuristics import HEURISTIC_LABELS
from multiswipt.orchestration.experiments.report.bounds import (
    CEILING,
    bounds_section,
    ceiling_section,
)
from multiswipt.orchestration.experiments.report.claim_tables import claims_section, extras_section
from multiswipt.orchestration.experiments.report.claims import ablation_pairs
from multiswipt.orchestration.experiments.report.comparison import Claim
from multiswipt.orchestration.experiments.report.plots import paper_layout, paper_row
from multiswipt.orchestration.experiments.report.references import references_section
from multiswipt.orchestration.experiments.report.tables import TRAIN_EP, done_values, study_wall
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
    study,
    rows,
    summary,
    claims: list[tuple[str, str, list[Claim]]],
    extras: list[tuple[str, str, list]],
    plots: list[str],
    info: dict[str, Any],
    aggregates: list[str] | None = None,
    references: list[dict[str, Any]] | None = None,
) -> str:
    """The whole of ``report.md``, section by section; ``claims`` and ``extras`` per condition
    (its figures' prefix, its name), the paper's condition first."""
    lines = _head(study, rows, info)
    lines += _missing(rows)
    lines += ceiling_section(study, summary)
    lines += _figures_section(study, summary, rows)
    claims_lines, tested = claims_section(claims, rows)
    lines += claims_lines
    lines += aggregates or []
    lines += rules_section(study, rows, summary)
    lines += bounds_section(study, rows, summary)
    lines += references_section(study, rows, summary, references or [])
    lines += _agree_note(study, rows)
    ablations = [x for pair in ablation_pairs(study) for x in pair if x in study.spec.variants]
    lines += extras_section(study, extras, bool(tested), list(dict.fromkeys(ablations)))
    if plots:
        lines += ["## Plots", "", *(f"![{p}](plots/{p})" for p in plots), ""]
    lines += [
        "## Files",
        "",
        "- `cells.csv`: one row per cell (status, run folder, code version, every evaluation "
        "figure, final and time mean; `train_episode_*` on the training episode)",
        "- `claims.csv`: every comparison of the paper's claims, per condition (what the "
        "README's tables are made from)",
        "- `summary.csv`: per scenario, algorithm and figure: n, mean, 95 % t-interval (not "
        "clipped to the figure's range; heuristics: their mean, as references)",
        "- `cells/<scenario>/<algorithm>/s<seed>/<run>/`: each cell's run folder",
        "",
    ]
    return "\n".join(lines)


def _head(study, rows, info: dict[str, Any]) -> list[str]:
    """The command, the code versions, the budget, the seeds, the cells done, the wall time and
    the Ray tasks that ran more than once."""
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
        "start to its end in `study.json`, or to the last write of a cell's log in it where no "
        "end was recorded, parts that overlapped counted once; the time between parts is not "
        "counted)"
        + (f"; {open_parts} invocation(s) without a recorded end left out" if open_parts else ""),
        # a Ray task run again (a lost node): whether it resumed from --storage or from zero
        *(f"- {note}" for c in cmds for note in (c.get("retried") or {}).values()),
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


#: The columns of a Fig. 8 table: (figure, header).
_FIG8_COLUMNS = (
    ("return", "return"),
    ("final_energy_uj", "final energy (uJ)"),
    ("final_jain", "final Jain"),
    ("final_jain_above_min", "final Jain above E_min"),
    ("alive_share", "alive at the end"),
    ("energy_total_j", "E_total per UAV (J)"),
)


def budget_labels(study) -> dict[str, str]:
    """Each configuration's training budget in episodes, e.g. ``"5000 ep"``."""
    out = {}
    for label in study.spec.algorithms:
        specs = [c.spec for c in study.cells if c.algorithm == label]
        eps = sorted({-(-sc.train.steps // sc.physics.horizon_slots) for sc in specs})
        out[label] = " / ".join(f"{e} ep" for e in eps)
    return out


def conditions(rows) -> list[tuple[str, str]]:
    """The conditions with figures: the training episode (``train.reset_seed``, the paper's)
    first when the cells have it, then the held-out seeds."""
    trained = any(r.get(TRAIN_EP + "return") not in (None, "") for r in rows)
    held = ("", "held-out evaluation seeds (generalisation)")
    return ([(TRAIN_EP, "training episode (the paper's condition)")] if trained else []) + [held]


def _figure_table(study, summary, name: str, prefix: str) -> list[str]:
    """One layout's table on one condition: every configuration (with its budget) over its
    seeds, then every heuristic (``triage``, ``rollout`` and the ``oracle`` among them, named
    where not evaluated)."""
    n_uavs = next(c.spec.fleet.n_uavs for c in study.cells if c.scenario == name)
    extra = paper_layout(study, name) and prefix == TRAIN_EP
    look = {(r["algorithm"], r["figure"]): r for r in summary if r["scenario"] == name}
    budget = budget_labels(study)
    lines = [
        "| algorithm | budget | n | "
        + " | ".join(h for _, h in _FIG8_COLUMNS)
        + " |"
        + (" paper energy | paper Jain | paper E_total |" if extra else ""),
        "|---|---|---|" + "---|" * len(_FIG8_COLUMNS) + ("---|---|---|" if extra else ""),
    ]
    for label in study.spec.algorithms:
        r = look.get((label, prefix + "final_energy_uj"))
        paper = paper_row(study, name, label)
        cells = [
            _interval(look.get((label, prefix + k)), 1.0 / n_uavs if k == "energy_total_j" else 1.0)
            for k, _ in _FIG8_COLUMNS
        ]
        p = [_fmt(paper[k], 2) if paper else "-" for k in ("energy_uj", "jain", "energy_total_j")]
        lines.append(
            f"| {label} | {budget[label]} | {r['n'] if r else 0} | "
            + " | ".join(cells)
            + " |"
            + (" " + " | ".join(p) + " |" if extra else "")
        )
    heur = sorted({a for (a, f), r in look.items() if r["kind"] == "heuristic"} | {*CEILING})
    for h in heur:
        vals = []
        for k, _ in _FIG8_COLUMNS:
            v = look.get((h, prefix + k), {}).get("mean")
            vals.append(
                _fmt(None if v is None else float(v) / (n_uavs if k == "energy_total_j" else 1))
            )
        if all(v == "-" for v in vals):
            if h not in CEILING:
                continue
            vals[0] = "not evaluated"
        lines.append(
            f"| *{HEURISTIC_LABELS.get(h, h)}* (heuristic) | - | - | "
            + " | ".join(vals)
            + " |"
            + (" - | - | - |" if extra else "")
        )
    return lines + [""]


def _figures_section(study, summary, rows) -> list[str]:
    """Per layout, every configuration's Fig. 8 figures and the heuristics', on the training
    episode (the paper's condition) first, then on the held-out seeds."""
    paper_any = any(paper_layout(study, name) for name in study.scenarios)
    lines = [
        "## Fig. 8 figures" if paper_any else "## Figures",
        "",
        "Mean over training seeds [95 % t-interval, not clipped to the figure's range]"
        + (
            "; the paper's value (one run, final or time mean not stated) in the last columns "
            "of the paper's condition"
            if paper_any
            else ""
        )
        + ". The heuristics, `triage` and the `oracle` among them, are evaluated on the same "
        "episodes. Time means and every other figure are in `summary.csv`.",
        "",
    ]
    for name in study.scenarios:
        lines += [f"### {name}", ""]
        for prefix, condition in conditions(rows):
            lines += [f"**{condition}**", ""]
            lines += _figure_table(study, summary, name, prefix)
    return lines
