"""A study report's section on the rules that bound the problem: every configuration's return and
mean battery as a share of ``oracle`` (the upper reference, which knows the task arrivals) and
its margin over ``triage`` (the strongest deployable rule)."""

from __future__ import annotations

from typing import Any

import numpy as np

from multiswipt.heuristics import HEURISTIC_LABELS
from multiswipt.orchestration.run.evaluation import BOUND, RULE, share_pct

#: The figures read against the bounds, and how the section names them.
BOUND_FIGURES = (("return", "return"), ("mean_energy_uj", "mean battery (uJ)"))


def _values(rows: list[dict[str, Any]], scenario: str, algorithm: str, figure: str) -> np.ndarray:
    return np.array(
        [
            float(r[figure])
            for r in rows
            if r["scenario"] == scenario
            and r["algorithm"] == algorithm
            and r["status"] == "done"
            and r.get(figure) not in (None, "")
        ],
        float,
    )


def bounds_section(study, rows: list[dict[str, Any]], summary: list[dict[str, Any]]) -> list[str]:
    """Per layout and configuration, on the held-out seeds: the mean over training seeds, its
    share of the oracle's, the margin over triage and how many seeds are above triage."""
    refs = {
        (r["scenario"], r["algorithm"], r["figure"]): float(r["mean"])
        for r in summary
        if r["kind"] == "heuristic"
    }
    if not any(k[1] == BOUND for k in refs) and not any(k[1] == RULE for k in refs):
        return []
    bound = HEURISTIC_LABELS[BOUND]
    out = [
        f"## Learners against `{RULE}` and the `{BOUND}`",
        "",
        f"`{RULE}` is the strongest deployable rule; `{bound}` is a privileged upper reference "
        "(a beam search over the simulator with the episode's task arrivals known, never below "
        f"`{RULE}`; not a proven optimum). Each configuration's mean over its training seeds on "
        "the held-out evaluation seeds, as a share of the oracle's and as a margin over "
        f'`{RULE}`; "seeds above" counts the seeds above `{RULE}` on that figure.',
        "",
    ]
    head = "| layout | configuration | n |"
    for _, label in BOUND_FIGURES:
        head += f" {label} | % of oracle | vs {RULE} | seeds above |"
    out += [head, "|---|---|---|" + "---|---|---|---|" * len(BOUND_FIGURES)]
    for name in study.scenarios:
        for label in study.spec.algorithms:
            cells = []
            n = 0
            for figure, _ in BOUND_FIGURES:
                v = _values(rows, name, label, figure)
                n = max(n, v.size)
                if not v.size:
                    cells += ["-"] * 4
                    continue
                mean = float(v.mean())
                o, t = refs.get((name, BOUND, figure)), refs.get((name, RULE, figure))
                share = None if o is None else share_pct(mean, o)
                cells += [
                    f"{mean:.1f}",
                    "-" if share is None else f"{share:.1f} %",
                    "-" if t is None else f"{mean - t:+.1f}",
                    "-" if t is None else f"{int(np.sum(v > t))} of {v.size}",
                ]
            out.append(f"| {name} | {label} | {n} | " + " | ".join(cells) + " |")
        for h in (RULE, BOUND):
            cells = []
            for figure, _ in BOUND_FIGURES:
                m, o = refs.get((name, h, figure)), refs.get((name, BOUND, figure))
                share = None if m is None or o is None else share_pct(m, o)
                cells += [
                    "-" if m is None else f"{m:.1f}",
                    "-" if share is None else f"{share:.1f} %",
                    "-",
                    "-",
                ]
            out.append(f"| {name} | *{HEURISTIC_LABELS[h]}* | - | " + " | ".join(cells) + " |")
    return out + [""]
