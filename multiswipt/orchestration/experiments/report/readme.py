"""The README's figures, made from the shipped reports and never typed: each block between
``<!-- claims: FOLDER -->`` and ``<!-- /claims -->`` is the table of ``FOLDER/claims.csv`` (a study
report's claims, per condition), each between ``<!-- summary: FOLDER FIGURE PREFIX -->`` and
``<!-- /summary -->`` a table of ``FOLDER/summary.csv`` (every configuration and rule per layout),
each between ``<!-- run: FOLDER [EVALUATION] [rules=A,B] -->`` and ``<!-- /run -->`` the held-out
evaluation of the run folder ``FOLDER`` (a shipped, packed run: ``FOLDER/metrics.json``; with
``EVALUATION``, a folder ``multiswipt evaluate FOLDER --baselines ...`` wrote, relative to
``FOLDER``, that evaluation instead: the same policy on the same seeds with more rules beside it;
with ``rules=``, only those rules' rows, in that order), and ``tests/test_readme_figures.py``
fails when a block and its file differ.

    python -m multiswipt.orchestration.experiments.report.readme README.md   # rewrite the blocks
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

#: One row of claims.csv per (condition, claim, comparison).
CLAIM_COLUMNS = (
    "condition",
    "claim",
    "text",
    "claim_verdict",
    "claim_magnitude",
    "scenario",
    "comparison",
    "figure",
    "ours",
    "plain",
    "headline",
    "interval",
    "paper",
    "magnitude",
    "p_holm",
    "verdict",
    "versions",
)
#: A claim with more comparisons than this gives its figures in the report only.
MAX_SHOWN = 3
BLOCK = re.compile(
    r"(<!-- (?P<kind>claims|summary|run): (?P<args>[^>]+?) -->\n)(?P<body>.*?)"
    r"(<!-- /(?P=kind) -->)",
    re.S,
)


def claim_rows(claims: list[tuple[str, str, list[Any]]]) -> list[dict[str, Any]]:
    """claims.csv's rows from ``write_report``'s claims per condition."""
    rows = []
    for _, condition, found in claims:
        for k, c in enumerate(found, 1):
            base = {
                "condition": condition,
                "claim": k,
                "text": c.text,
                "claim_verdict": c.verdict_text(),
                "claim_magnitude": c.magnitude,
            }
            if c.absent:
                rows.append({**base, "verdict": f"not tested: {c.absent}"})
            for x in c.comparisons:
                rows.append(
                    {
                        **base,
                        "scenario": x.scenario + (f" ({x.tag})" if x.tag else ""),
                        "comparison": f"{x.a} vs {x.b}",
                        "figure": x.figure,
                        "ours": x.ours(),
                        "plain": x.plain_text(),
                        "headline": x.headline(),
                        "interval": x.n_text(),
                        "paper": x.paper_text(),
                        "magnitude": x.magnitude(),
                        "p_holm": x.p_text(),
                        "verdict": x.verdict_text(),
                        "versions": x.version_text(),
                    }
                )
    return rows


def claims_table(folder: Path) -> str:
    """The README's table of one study's claims: a row per claim with its verdict in each
    condition, the paper's condition first, and our figure on each layout there (the plain
    difference, with the relative one only where no side ends at the floor)."""
    from multiswipt.orchestration.run.folder import read_csv

    rows = read_csv(folder / "claims.csv")
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    claims = list(dict.fromkeys(int(r["claim"]) for r in rows))
    head = "| paper's claim | " + " | ".join(f"verdict, {c}" for c in conditions)
    out = [head + f" | ours, {conditions[0]} |", "|---|" + "---|" * (len(conditions) + 1)]
    for k in claims:
        mine = [r for r in rows if int(r["claim"]) == k]
        first = [r for r in mine if r["condition"] == conditions[0]]
        verdicts = []
        for cond in conditions:
            r = next(x for x in mine if x["condition"] == cond)
            size = f" ({r['claim_magnitude']})" if r["claim_magnitude"] else ""
            verdicts.append(f"**{r['claim_verdict']}**{size}")
        found = [r for r in first if r["scenario"]]
        # the plain difference (a relative one over a side at the floor divides by the floor)
        ours = (
            "; ".join(f"{r['scenario']}: {r.get('headline') or r['ours']}" for r in found)
            if len(found) <= MAX_SHOWN
            else f"{len(found)} comparisons, in the report"
        )
        if any(r.get("versions", "").startswith("**mixed**") for r in found):
            ours += " (cells from more than one code version)"
        out.append(f"| {first[0]['text']} | " + " | ".join(verdicts) + f" | {ours or '-'} |")
    return "\n".join(out) + "\n"


def summary_table(folder: Path, figure: str, prefix: str = "") -> str:
    """One figure of a study's summary.csv: a row per configuration and rule (``triage`` and
    the ``oracle`` among them), a column per layout; learners as mean [95 % t-interval] (n)."""
    from multiswipt.heuristics import HEURISTIC_LABELS
    from multiswipt.orchestration.run.folder import read_csv

    key = prefix + figure
    rows = [r for r in read_csv(folder / "summary.csv") if r["figure"] == key]
    layouts = list(dict.fromkeys(r["scenario"] for r in rows))
    look = {(r["scenario"], r["algorithm"]): r for r in rows}
    names = list(dict.fromkeys(r["algorithm"] for r in rows if r["kind"] == "learner"))
    rules = sorted({r["algorithm"] for r in rows if r["kind"] == "heuristic"})
    out = ["| | " + " | ".join(layouts) + " |", "|---|" + "---|" * len(layouts)]
    for name in names + rules:
        cells = []
        for lay in layouts:
            r = look.get((lay, name))
            if r is None or r["mean"] in ("", None):
                cells.append("-")
            elif r["kind"] == "heuristic":
                cells.append(_num(r["mean"]))
            else:
                lo, hi = _num(r["ci95_low"]), _num(r["ci95_high"])
                cells.append(f"{_num(r['mean'])} [{lo}, {hi}] (n={r['n']})")
        label = f"*{HEURISTIC_LABELS.get(name, name)}*" if name in rules else f"`{name}`"
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


#: The columns of a run's evaluation table: (metrics key, header, format).
RUN_COLUMNS = (
    ("return", "return", "{:.1f}"),
    ("mean_energy_uj", "mean battery (uJ)", "{:.1f}"),
    ("final_energy_uj", "final battery (uJ)", "{:.1f}"),
    ("jain", "Jain", "{:.3f}"),
    ("jain_above_min", "Jain above E_min", "{:.3f}"),
    ("alive_share", "alive", "{:.3f}"),
    ("energy_total_j", "energy (J)", "{:.0f}"),
    ("tasks_offloaded", "offloaded", "{:.0f}"),
    ("tasks_dropped", "dropped", "{:.0f}"),
)


def run_record(folder: Path, evaluation: str | None = None) -> dict[str, Any]:
    """``folder``'s ``metrics.json``; with ``evaluation`` (a folder of ``multiswipt evaluate``'s,
    relative to ``folder``), its held-out evaluation and margins taken from that folder's
    ``evaluation.json`` instead, which must say it reproduces ``metrics.json`` (the same policy
    on the same seeds: the evaluation adds rules, not a new policy)."""
    import json

    m = json.loads((folder / "metrics.json").read_text())
    if evaluation is None:
        return m
    path = folder / evaluation / "evaluation.json"
    e = json.loads(path.read_text())
    if e.get("reproduces_metrics") is not True:
        raise ValueError(f"{path}: does not reproduce {folder / 'metrics.json'}")
    ev = {k: e[k] for k in ("seeds", "policy", "baselines", "policy_alone", "search") if e.get(k)}
    extra = {k: e.get(k) for k in ("margins_alone", "margins_search")}
    return {**m, "eval": ev, "margins": e["margins"], **extra}


def _rules(found: dict[str, Any], rules: list[str] | None) -> list[str]:
    """The rules a run table shows: ``rules`` in their order (each must have been evaluated),
    else every evaluated rule in the project's order."""
    from multiswipt.heuristics import HEURISTIC_NAMES

    if rules is None:
        order = {n: k for k, n in enumerate(HEURISTIC_NAMES)}
        return sorted(found, key=lambda n: order.get(n, len(order)))
    missing = [r for r in rules if r not in found]
    if missing:
        raise ValueError(
            f"rules=: {missing[0]!r} was not evaluated (evaluated: {', '.join(found)})"
        )
    return list(rules)


def run_table(folder: Path, evaluation: str | None = None, rules: list[str] | None = None) -> str:
    """A run's held-out evaluation (its ``metrics.json``, or the ``evaluation`` folder's
    ``evaluation.json``: ``run_record``): the policy and every rule (or ``rules``), fleet-wide,
    then the policy's margin over ``triage`` and its share of the ``oracle``; with
    ``eval.choice``, the learned policy in every cluster beside the fleet as it flies."""
    from multiswipt.heuristics import HEURISTIC_LABELS
    from multiswipt.orchestration.run.tables import ALONE_LABEL, margin_text, policy_label

    m = run_record(folder, evaluation)
    ev = m["eval"]
    named = [(f"**{policy_label(m)}**", ev["policy"]["fleet"])]
    if ev.get("policy_alone"):  # eval.choice gave triage some clusters: the policy alone beside
        named.append((ALONE_LABEL, ev["policy_alone"]["fleet"]))
    if ev.get("search"):  # evaluate --search: the policy with decision-time search beside it
        s = ev["search"]
        named.append((f"{s['label']}, {s['samples']} futures a choice", s["fleet"]))
    found = ev["baselines"]
    named += [(HEURISTIC_LABELS.get(n, n), found[n]["fleet"]) for n in _rules(found, rules)]
    out = [
        "| policy | " + " | ".join(h for _, h, _ in RUN_COLUMNS) + " |",
        "|---|" + "---|" * len(RUN_COLUMNS),
    ]
    for name, f in named:
        cells = " | ".join(fmt.format(f[k]) for k, _, fmt in RUN_COLUMNS)
        out.append(f"| {name} | {cells} |")
    seeds = ev["seeds"]
    n = len(seeds)
    lines = [f"\nHeld-out seeds {seeds[0]}-{seeds[-1]}, fleet-wide means over {n} episodes."]
    # The margins and shares are metrics.json's own (``evaluation.margins``): read, not redone.
    got = m.get("margins", {})
    if "triage" in got:
        g = got["triage"]
        # over the evaluation episodes of this one trained policy, not over training seeds
        paired = (
            " (+- a paired 95 % interval over these episodes, for this one trained policy)"
            if g.get("return_ci95") is not None
            else ""
        )
        lines.append(
            f"Over `triage`{paired}: return {margin_text(g, 'return')}, mean battery "
            f"{margin_text(g, 'mean_energy_uj', ' uJ')}."
        )
    alone = (m.get("margins_alone") or {}).get("triage")
    if alone is not None:
        lines.append(
            f"The learned policy in every cluster, over `triage`: return "
            f"{margin_text(alone, 'return')}, mean battery "
            f"{margin_text(alone, 'mean_energy_uj', ' uJ')}."
        )
    searched = m.get("margins_search") or {}
    for rule in ("triage", "rollout"):
        if rule in searched:
            g = searched[rule]
            lines.append(
                f"With search, over `{rule}`: return {margin_text(g, 'return')}, mean battery "
                f"{margin_text(g, 'mean_energy_uj', ' uJ')}."
            )
    for rule, whose in (("triage", "`triage`'s"), ("oracle", "the `oracle`'s")):
        if rule in got:
            lines.append(
                f"Share of {whose} figures: return {got[rule]['return_share_pct']:.1f} %, "
                f"mean battery {got[rule]['mean_energy_uj_share_pct']:.1f} %."
            )
    return "\n".join(out) + "\n" + " ".join(lines) + "\n"


def run_block(folder: Path, args: list[str]) -> str:
    """A ``run:`` block's table from the arguments after its folder: at most one evaluation
    folder and ``rules=A,B``, each optional."""
    rules = [a.removeprefix("rules=").split(",") for a in args if a.startswith("rules=")]
    evaluation = [a for a in args if not a.startswith("rules=")]
    if len(evaluation) > 1 or len(rules) > 1:
        raise ValueError(f"run: {folder}: one evaluation folder and one rules= at most, not {args}")
    return run_table(folder, *evaluation, rules=rules[0] if rules else None)


def _num(text: str) -> str:
    from multiswipt.orchestration.experiments.report.tables import fmt_value

    return fmt_value(float(text))


def refresh(readme: Path, root: Path | None = None) -> str:
    """``readme``'s text with every block made anew from its folder (relative to ``root``, the
    README's folder by default)."""
    root = readme.parent if root is None else root

    def block(m: re.Match) -> str:
        args = m.group("args").split()
        folder = root / args[0]
        kind = m.group("kind")
        if kind == "claims":
            body = claims_table(folder)
        elif kind == "run":
            body = run_block(folder, args[1:])
        else:
            body = summary_table(folder, *args[1:])
        return m.group(1) + body + m.group(5)

    return BLOCK.sub(block, readme.read_text())


if __name__ == "__main__":
    path = Path(sys.argv[1] if len(sys.argv) > 1 else "README.md")
    path.write_text(refresh(path))
