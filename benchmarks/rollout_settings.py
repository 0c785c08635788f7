"""The rollout's strength against its settings: futures sampled and the z test, beside `triage`.

    python benchmarks/rollout_settings.py                         # 64:2 64:1 256:2 64:0
    python benchmarks/rollout_settings.py --settings 32:2 64:2 --seeds 50 --set layout.seed=47

The rollout (one step of policy iteration on `triage`, `multiswipt.heuristics.RolloutController`)
is the teacher the main job's fleet clones, so its lead over `triage` bounds what the clone can
find. Each setting ``samples:z`` is scored on the scenario's first ``--seeds`` evaluation seeds
(return and mean battery, each against `triage` on the same seeds), with its wall time on one
thread: whether more futures or a laxer test raise the teacher.
"""

from __future__ import annotations

import argparse
import time
from functools import partial
from pathlib import Path

import torch

from multiswipt.config import load_scenario
from multiswipt.heuristics import RolloutController
from multiswipt.network import build_network
from multiswipt.orchestration.run.evaluation import evaluate_baselines, evaluate_controller

ROOT = Path(__file__).resolve().parents[1]


def _setting(text: str) -> tuple[int, float]:
    try:
        samples, z = text.split(":")
        return int(samples), float(z)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected SAMPLES:Z, e.g. 64:2") from None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "large_area.yaml")
    ap.add_argument(
        "--settings",
        type=_setting,
        nargs="+",
        default=[(64, 2.0), (64, 1.0), (256, 2.0), (64, 0.0)],
    )
    ap.add_argument("--seeds", type=int, default=10, help="the first this many evaluation seeds")
    ap.add_argument("--set", action="append", default=[], help="override a scenario key")
    args = ap.parse_args()
    torch.set_num_threads(1)
    sc = load_scenario(args.scenario, args.set)
    network = build_network(sc)
    seeds = [sc.eval.seed + k for k in range(args.seeds)]
    rule = evaluate_baselines(sc, network, seeds, ["triage"])["triage"]["fleet"]
    print(f"{sc.name} (layout seed {sc.layout.seed}), seeds {seeds[0]}-{seeds[-1]}")
    print("| rollout samples | z | return (vs triage) | mean battery, uJ (vs triage) | wall s |")
    print("|---|---|---|---|---|")
    print(f"| triage | | {rule['return']:.1f} | {rule['mean_energy_uj']:.1f} | |")
    for samples, z in args.settings:
        t0 = time.perf_counter()
        controller = partial(RolloutController, samples=samples, z=z)
        f = evaluate_controller(sc, network, controller, seeds)["fleet"]
        took = time.perf_counter() - t0
        gain = 100 * (f["return"] / rule["return"] - 1)
        battery = 100 * (f["mean_energy_uj"] / rule["mean_energy_uj"] - 1)
        print(
            f"| {samples} | {z:g} | {f['return']:.1f} ({gain:+.2f} %) | "
            f"{f['mean_energy_uj']:.1f} ({battery:+.2f} %) | {took:.0f} |"
        )


if __name__ == "__main__":
    main()
