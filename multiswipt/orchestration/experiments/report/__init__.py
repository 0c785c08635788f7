"""The report of a study folder, from its finished cells alone: ``cells.csv``, ``summary.csv``,
plots, and ``report.md`` with a verdict on each of the paper's headline claims.

Conditions: the training episode (``train.reset_seed``, where the paper trained and showed its
policy) first, then the held-out evaluation seeds (generalisation).

Intervals:

* per (scenario, algorithm), over training seeds: the mean and its 95 % t-interval, from the
  seeds actually finished (``summary.csv`` states n), not clipped to the figure's range;
* a claim compares two configurations on one scenario (``comparison``): a 95 % t-interval of
  the difference of their means over training seeds, Welch's for two different learners (their
  seeds share no randomness), paired by seed for two configurations of one learner and one
  sharing (``seeds_paired``); in percent of the second's mean for relative figures;
* over layouts and seeds (``aggregate``, with rliable): interquartile means of x / oracle and of
  (x - random) / (oracle - random) with stratified bootstrap intervals, the probability of
  improvement, performance profiles.

Verdict of one comparison with threshold t (0 for "a is better", 10000 for "over 10000 above"):
supported when the whole 95 % interval lies beyond t, contradicted when it lies wholly on the
other side, unranked when every seed of both sides ends with every battery at the floor E_min
(two emptied networks cannot be ranked), a tie when every seed scores the same on both sides
above the floor, else not resolved at this budget (also with fewer than 2 seeds a side). A claim
of "about x" is supported when the interval lies within its band (the study file's
``report.return_gap``). Within each claim the supported and contradicted labels are corrected
with Holm's step-down method (``stats.holm``). A claim made of several comparisons (layouts,
opponents) is supported when all are, contradicted when any is (a tie above the floor too, for
"the worst"), unranked when every one not supported is unranked, else not resolved. Whether the
paper's own figure lies inside our interval is its magnitude verdict; inside an interval wider
than the paper's effect, or beside our point estimate of the other sign, it is unresolved.
"""

from __future__ import annotations

import os
from pathlib import Path

from multiswipt.orchestration.experiments.report.aggregate import aggregate_section
from multiswipt.orchestration.experiments.report.claims import (
    ablation_pairs,
    claim_pairs,
    extra_comparisons,
    paper_claims,
)
from multiswipt.orchestration.experiments.report.markdown import conditions, render_report
from multiswipt.orchestration.experiments.report.plots import fig8_plot, learning_plot
from multiswipt.orchestration.experiments.report.readme import CLAIM_COLUMNS, claim_rows
from multiswipt.orchestration.experiments.report.references import load_references
from multiswipt.orchestration.experiments.report.tables import (
    cell_columns,
    cell_rows,
    logged_ends,
    summary_rows,
)
from multiswipt.orchestration.run.folder import atomic_write_text, read_json, write_csv


def write_report(study, out: Path, emit=None) -> Path:
    """Write cells.csv, summary.csv, the plots and report.md into the study folder ``out``."""
    info = read_json(out / "study.json") if (out / "study.json").exists() else {}
    logged_ends(info.get("commands") or [], out)
    rows = cell_rows(study, out, info.get("commands"))
    write_csv(out / "cells.csv", rows, cell_columns(rows))
    baselines = {
        name: read_json(out / "baselines" / f"{name}.json")
        for name in study.scenarios
        if (out / "baselines" / f"{name}.json").exists()
    }
    summary = summary_rows(study, rows, baselines)
    write_csv(out / "summary.csv", summary)
    found = conditions(rows)
    claims = [(p, name, paper_claims(study, rows, p, baselines)) for p, name in found]
    extras = [(p, name, extra_comparisons(study, rows, p)) for p, name in found]
    (out / "plots").mkdir(exist_ok=True)
    plots = []
    for name in study.scenarios:
        n_uavs = next(c.spec.fleet.n_uavs for c in study.cells if c.scenario == name)
        if learning_plot(
            out, rows, study, name, baselines.get(name, {}), out / "plots" / f"learning_{name}.png"
        ):
            plots.append(f"learning_{name}.png")
        if fig8_plot(study, summary, rows, name, n_uavs, out / "plots" / f"fig8_{name}.png"):
            plots.append(f"fig8_{name}.png")
    aggregates, profiles = aggregate_section(
        study, rows, baselines, claim_pairs(claims[0][2]) + ablation_pairs(study), out / "plots"
    )
    plots += profiles
    write_csv(out / "claims.csv", claim_rows(claims), list(CLAIM_COLUMNS))
    refs = load_references(
        [Path(os.path.normpath(study.source.parent / p)) for p in study.spec.references]
    )
    text = render_report(study, rows, summary, claims, extras, plots, info, aggregates, refs)
    atomic_write_text(out / "report.md", text)
    if emit is not None:
        done = sum(r["status"] == "done" for r in rows)
        emit(f"report: {out / 'report.md'} ({done}/{len(rows)} cells done)")
        for c in claims[0][2]:
            if not c.absent:
                emit(f"  {c.verdict}: {c.text} ({claims[0][1]})")
    return out / "report.md"
