"""The report of a study folder, from its finished cells alone: ``cells.csv``, ``summary.csv``,
plots, and ``report.md`` with a verdict on each of the paper's headline claims.

Intervals:

* per (scenario, algorithm), over training seeds: the mean and its 95 % t-interval, from the
  seeds actually finished (``summary.csv`` states n);
* a claim compares two algorithms on one scenario, paired by training seed (the same seed and
  the same evaluation episodes): a percentile bootstrap (``BOOTSTRAP_RESAMPLES`` resamples of the
  seeds, numpy generator seeded ``BOOTSTRAP_SEED``) of the relative difference of the means,
  ``(mean a - mean b) / |mean b|``, or of the plain difference for claims in units.

Verdict of one comparison with threshold t (0 for "a is better", 10000 for "over 10000 above"):
supported when the whole 95 % interval lies beyond t, contradicted when it lies wholly on the
other side, else not resolved at this budget (also with fewer than 2 paired seeds). A claim made
of several comparisons (layouts, opponents) is supported when all are, contradicted when any is,
else not resolved. Whether the paper's own figure lies inside our interval is reported beside.
"""

from __future__ import annotations

from pathlib import Path

from multiswipt.orchestration.experiments.report.claims import extra_comparisons, paper_claims
from multiswipt.orchestration.experiments.report.markdown import render_report
from multiswipt.orchestration.experiments.report.plots import fig8_plot, learning_plot
from multiswipt.orchestration.experiments.report.tables import cell_columns, cell_rows, summary_rows
from multiswipt.orchestration.run.folder import atomic_write_text, read_json, write_csv


def write_report(study, out: Path, emit=None) -> Path:
    """Write cells.csv, summary.csv, the plots and report.md into the study folder ``out``."""

    info = read_json(out / "study.json") if (out / "study.json").exists() else {}
    rows = cell_rows(study, out, info.get("commands"))
    write_csv(out / "cells.csv", rows, cell_columns(rows))
    baselines = {
        name: read_json(out / "baselines" / f"{name}.json")
        for name in study.scenarios
        if (out / "baselines" / f"{name}.json").exists()
    }
    summary = summary_rows(study, rows, baselines)
    write_csv(out / "summary.csv", summary)
    claims = paper_claims(study, rows)
    extras = extra_comparisons(study, rows)
    (out / "plots").mkdir(exist_ok=True)
    plots = []
    for name in study.scenarios:
        n_uavs = next(c.spec.fleet.n_uavs for c in study.cells if c.scenario == name)
        if learning_plot(
            out, rows, study, name, baselines.get(name, {}), out / "plots" / f"learning_{name}.png"
        ):
            plots.append(f"learning_{name}.png")
        if fig8_plot(study, summary, name, n_uavs, out / "plots" / f"fig8_{name}.png"):
            plots.append(f"fig8_{name}.png")
    atomic_write_text(
        out / "report.md", render_report(study, rows, summary, claims, extras, plots, info)
    )
    if emit is not None:
        done = sum(r["status"] == "done" for r in rows)
        emit(f"report: {out / 'report.md'} ({done}/{len(rows)} cells done)")
        for c in claims:
            if not c.absent:
                emit(f"  {c.verdict}: {c.text}")
    return out / "report.md"
