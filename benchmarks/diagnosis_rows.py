"""The rows of docs/STUDIES.md's "Why SAC-SK stalls in the paper's condition": each
configuration of the diagnosis studies (studies/paper_diagnosis.yaml, the faithful levers, and
studies/paper_diagnosis_codings.yaml, the labelled deviations) on the episode it trained on
(`train.reset_seed`), against `triage` and the `oracle` on that same episode.

    python benchmarks/diagnosis_rows.py results/paper_diagnosis results/paper_diagnosis_codings

Each row: every seed's training-episode return, the mean with its 95 % t-interval over the
seeds, its share of `triage`'s return on that episode, the mean final battery, the seeds at or
above `triage`'s return, and the training wall time of the row's seeds (one batch).
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

from multiswipt.orchestration.run.report import t_half_width

PREFIX = "train_episode_"


def training_episode_reference(study: Path, scenario: str, name: str) -> dict[str, float]:
    data = json.loads((study / "baselines" / f"{scenario}.json").read_text())
    return data["training_episode"]["baselines"][name]["fleet"]


def row(scenario: str, algorithm: str, group: list[dict], tri: dict[str, float]) -> str:
    group = sorted(group, key=lambda c: int(c["seed"]))
    ret = np.array([float(c[PREFIX + "return"]) for c in group])
    final = np.array([float(c[PREFIX + "final_energy_uj"]) for c in group])
    walls = [float(c["train_wall_s"]) for c in group]
    # a batch of seeds writes its one wall time into every cell; seeds in turn each theirs
    train_s = walls[0] if max(walls) - min(walls) < 1e-6 else sum(walls)
    above = int(np.sum(ret >= tri["return"]))
    return (
        f"| {scenario} | {algorithm} | {' / '.join(f'{x:.0f}' for x in ret)} | "
        f"{ret.mean():.0f} +- {t_half_width(ret):.0f} | {100 * ret.mean() / tri['return']:.0f} % | "
        f"{final.mean():.1f} +- {t_half_width(final):.1f} | {above} of {len(ret)} | {train_s:.0f} |"
    )


def rows(study: Path) -> list[str]:
    with (study / "cells.csv").open() as f:
        cells = [c for c in csv.DictReader(f) if c["status"] == "done"]
    groups: dict[tuple[str, str], list[dict]] = {}
    for c in cells:
        groups.setdefault((c["scenario"], c["algorithm"]), []).append(c)
    out = []
    for scenario in dict.fromkeys(s for s, _ in groups):
        tri = training_episode_reference(study, scenario, "triage")
        ora = training_episode_reference(study, scenario, "oracle")
        for (name, algorithm), group in groups.items():
            if name == scenario:
                out.append(row(scenario, algorithm, group, tri))
        out.append(
            f"| {scenario} | *triage* / *oracle* | | {tri['return']:.0f} / {ora['return']:.0f} | "
            f"100 % / {100 * ora['return'] / tri['return']:.0f} % | "
            f"{tri['final_energy_uj']:.1f} / {ora['final_energy_uj']:.1f} | | |"
        )
    return out


def main() -> None:
    print(
        "| scenario | configuration | training-episode return, each seed | mean +- 95 % | "
        "of `triage` | final battery (uJ) | at or above `triage` | train s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for folder in sys.argv[1:]:
        print("\n".join(rows(Path(folder))))


if __name__ == "__main__":
    main()
