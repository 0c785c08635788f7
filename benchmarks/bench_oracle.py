"""The oracle's strength against its cost: return and mean battery by beam width and move set.

    python benchmarks/bench_oracle.py                        # the table of docs/BASELINES.md
    python benchmarks/bench_oracle.py --widths 1,4,16 --scenarios scenarios/paper_uniform.yaml
    python benchmarks/bench_oracle.py --layout-seeds 21,22   # large_area on other layouts

Each row is a mean over the scenario's evaluation seeds; ``triage`` and ``greedy`` on the same
seeds come first. Planning time is wall time per episode and per UAV on one thread.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from multiswipt.config import load_scenario
from multiswipt.heuristics import OracleController
from multiswipt.network import build_network
from multiswipt.orchestration.run.evaluation import evaluate_baselines, evaluate_controller

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ["large_area", "paper_uniform", "paper_clustered", "paper_asymmetric"]
#: Move sets compared at the default width: (label, hover, speeds).
MOVE_SETS = [
    ("rule + hover + max + economy", True, ["max", "economy"]),
    ("rule + hover + max", True, ["max"]),
    ("rule + max + economy", False, ["max", "economy"]),
    ("rule + hover + max + economy + 5 m/s", True, ["max", "economy", 5.0]),
]


def oracle_row(sc, network, seeds, width: int, hover: bool, speeds: list) -> dict:
    made: list[OracleController] = []

    def make(core):
        made.append(OracleController(core, beam_width=width, hover=hover, speeds=speeds))
        return made[-1]

    t0 = time.perf_counter()
    fleet = evaluate_controller(sc, network, make, seeds)["fleet"]
    wall = time.perf_counter() - t0
    per_episode = float(np.sum(made[0].plan_seconds)) / len(seeds)
    return {
        "return": fleet["return"],
        "mean_uj": fleet["mean_energy_uj"],
        "final_uj": fleet["final_energy_uj"],
        "plan_s": per_episode,
        "plan_uav_s": per_episode / network.n_uavs,
        "wall_s": wall,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default=",".join(f"scenarios/{s}.yaml" for s in SCENARIOS))
    ap.add_argument("--layout-seeds", default="", help="large_area on these layout seeds too")
    ap.add_argument("--widths", default="1,2,4,8,16,32")
    ap.add_argument(
        "--speeds",
        default="",
        help="the width sweep's speeds, e.g. max or max,economy "
        "(default: the scenario's eval.oracle.speeds)",
    )
    ap.add_argument("--moves", action="store_true", help="also compare the move sets")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    cases = [(Path(p).stem, load_scenario(ROOT / p)) for p in args.scenarios.split(",") if p]
    for s in filter(None, args.layout_seeds.split(",")):
        cases.append(
            (
                f"large_area, layout.seed={s}",
                load_scenario(ROOT / "scenarios/large_area.yaml", [f"layout.seed={s}"]),
            )
        )
    widths = [int(w) for w in args.widths.split(",")]
    for name, sc in cases:
        network = build_network(sc)
        seeds = sc.eval.seed_list
        print(f"\n### {name} ({network.n_uavs} UAVs, seeds {seeds[0]}-{seeds[-1]})\n")
        print(
            "| controller | return | mean battery (uJ) | final battery (uJ) | plan s / episode "
            "| plan s / UAV and episode |"
        )
        print("|---|---|---|---|---|---|")
        for rule, res in evaluate_baselines(sc, network, seeds, ["greedy", "triage"]).items():
            f = res["fleet"]
            print(
                f"| {rule} | {f['return']:.1f} | {f['mean_energy_uj']:.1f} | "
                f"{f['final_energy_uj']:.1f} | - | - |",
                flush=True,
            )
        cfg = sc.eval.oracle
        speeds = [s if s in ("max", "economy") else float(s) for s in args.speeds.split(",") if s]
        speeds = speeds or list(cfg.speeds)
        for w in widths:
            r = oracle_row(sc, network, seeds, w, cfg.hover, speeds)
            print(
                f"| oracle, beam {w}, speeds {'+'.join(map(str, speeds))} | {r['return']:.1f} "
                f"| {r['mean_uj']:.1f} | {r['final_uj']:.1f} "
                f"| {r['plan_s']:.3f} | {r['plan_uav_s']:.3f} |",
                flush=True,
            )
        if args.moves:
            for label, hover, speeds in MOVE_SETS:
                r = oracle_row(sc, network, seeds, cfg.beam_width, hover, speeds)
                print(
                    f"| oracle, beam {cfg.beam_width}, {label} | {r['return']:.1f} | "
                    f"{r['mean_uj']:.1f} | {r['final_uj']:.1f} | {r['plan_s']:.3f} | "
                    f"{r['plan_uav_s']:.3f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
