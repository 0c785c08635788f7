"""The rule-free fleet's acceptance table (docs/AGENTS.md, "The rule-free fleet on five
layouts"): each layout's three training seeds on the test seeds 10000-10049, against `triage`,
`rollout` and the `oracle` on the same seeds and partition.

    python benchmarks/rule_free_acceptance.py [results/rule_free_acceptance]

Each layout folder is a `multiswipt scale` of scenarios/large_area_rule_free.yaml at 6 UAVs and
seeds 0, 1, 2 (``--set layout.seed=N``), copied without checkpoints; a point may hold
``departures.json``, written before the copy by ``benchmarks/departures.py POINT --split test
--episodes 50`` (the share of UAV-slots where the fleet's move differs from `triage`'s).
"Gap" is the share of the `triage` -> `rollout` gap on return (100 %: at `rollout`).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from multiswipt.config import load_scenario
from multiswipt.orchestration.run.report import t_half_width

ROOT = Path(__file__).resolve().parents[1]
REFERENCES = ("triage", "rollout", "oracle")


def fleet(metrics: dict, name: str | None) -> tuple[float, float]:
    ev = metrics["eval"]
    f = ev["baselines"][name]["fleet"] if name else ev["policy"]["fleet"]
    return f["return"], f["mean_energy_uj"]


def layout_rows(folder: Path) -> dict:
    """One layout's figures: each seed's (return, battery, departure share), the references."""
    points = sorted(folder.glob("*/points/*/metrics.json"))
    if not points:
        raise SystemExit(f"{folder}: no finished point (*/points/*/metrics.json)")
    runs = [json.loads(p.read_text()) for p in points]
    refs = {n: fleet(runs[0], n) for n in REFERENCES if n in runs[0]["eval"]["baselines"]}
    for m in runs[1:]:
        assert all(fleet(m, n) == v for n, v in refs.items()), f"{folder}: references differ"
    seeds = []
    for p, m in zip(points, runs):
        dep = p.parent / "departures.json"
        share = json.loads(dep.read_text())["vs_triage"]["differs"] if dep.exists() else None
        seeds.append((m["train_seed"], *fleet(m, None), share))
    walls = [json.loads((p.parent / "timing.json").read_text())["train_wall_s"] for p in points]
    # a batch of seeds writes its one wall time into every point; seeds in turn each their own
    train_s = walls[0] if max(walls) - min(walls) < 1e-6 else sum(walls)
    layout = load_scenario(points[0].parent / "scenario.yaml").layout.seed
    return {"layout": layout, "seeds": seeds, "refs": refs, "train_s": train_s}


def pct(x: float, ref: float) -> str:
    return f"{100 * (x / ref - 1):+.2f} %"


def gap(x: float, tri: tuple[float, float], rol: tuple[float, float] | None) -> str:
    """The share of the triage -> rollout gap on return."""
    return "-" if rol is None else f"{100 * (x - tri[0]) / (rol[0] - tri[0]):+.0f} %"


def markdown(rows: list[dict], labels: list[str]) -> str:
    out = [
        "| layout | fleet | seed | return | over `triage` | gap | battery (uJ) | over `triage` "
        "| moves not `triage`'s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row, label in zip(rows, labels):
        tri, rol = row["refs"]["triage"], row["refs"].get("rollout")
        ret = np.array([s[1] for s in row["seeds"]])
        bat = np.array([s[2] for s in row["seeds"]])

        for seed, r, b, share in row["seeds"]:
            dep = "-" if share is None else f"{100 * share:.1f} %"
            out.append(
                f"| {row['layout']} | {label} | {seed} | {r:.1f} | {pct(r, tri[0])} | "
                f"{gap(r, tri, rol)} | {b:.1f} | {pct(b, tri[1])} | {dep} |"
            )
        both = sum(r >= tri[0] and b >= tri[1] for _, r, b, _ in row["seeds"])
        out.append(
            f"| {row['layout']} | {label} | mean +- 95 % ({both} of {len(ret)} at or above on "
            f"both; training {row['train_s']:.0f} s) | {ret.mean():.1f} +- {t_half_width(ret):.1f} "
            f"| {pct(ret.mean(), tri[0])} | {gap(ret.mean(), tri, rol)} | {bat.mean():.1f} +- "
            f"{t_half_width(bat):.1f} | {pct(bat.mean(), tri[1])} | |"
        )
        for name, (r, b) in row["refs"].items():
            out.append(f"| {row['layout']} | *{name}* | | {r:.1f} | | | {b:.1f} | | |")
    return "\n".join(out)


def main() -> None:
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "results" / "rule_free_acceptance"
    folders = sorted(p for p in root.iterdir() if p.is_dir())
    rows = [layout_rows(f) for f in folders]
    labels = ["PPO" if f.name.startswith("ppo") else "SAC-SK" for f in folders]
    print(markdown(rows, labels))


if __name__ == "__main__":
    main()
