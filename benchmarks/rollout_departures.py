"""Where the rollout leaves `triage`: its decisions counted by the move it flies.

    python benchmarks/rollout_departures.py                      # large_area, 3 held-out seeds
    python benchmarks/rollout_departures.py --seeds 10 --scenario scenarios/paper_uniform.yaml

Each slot the rollout (one step of policy iteration on `triage`) flies `triage`'s move unless
another move of the oracle's move set gains clearly on sampled futures. This counts, over the
scenario's first evaluation seeds, how often each kind of move was flown (triage's own, hover,
"fly to terminal k" at each speed, split into the terminal triage would fly to and another),
beside the rollout's and triage's fleet figures on the same seeds: what a policy would have to
learn to do to gain what the rollout gains.
"""

from __future__ import annotations

import argparse
from collections import Counter
from functools import partial
from pathlib import Path

from multiswipt.config import load_scenario
from multiswipt.heuristics import RolloutController, triage_targets
from multiswipt.network import build_network
from multiswipt.orchestration.run.evaluation import evaluate_baselines, evaluate_controller

ROOT = Path(__file__).resolve().parents[1]


class CountingRollout(RolloutController):
    """The rollout, counting the kind of each move it flies into ``kinds`` (shared by the
    controllers of one evaluation)."""

    def __init__(self, core, kinds: Counter) -> None:
        self.kinds = kinds
        super().__init__(core)

    def _act(self):
        target = triage_targets(self.world)  # where triage would fly, before the move
        actions = super()._act()
        mv, m = self.moves, self.world.width
        # the move set's order (planner.move_actions): triage's move, hover, then a block of
        # "fly to terminal k" per speed
        named = (["triage's move"] if mv.rule else []) + (["hover"] if mv.hover else [])
        for uav, choice in enumerate(self.choices.tolist()):
            if choice < len(named):
                kind = named[choice]
            else:
                speed, k = divmod(choice - len(named), m)
                to = "triage's target" if k == target[uav] else "another terminal"
                kind = f"to {to} at {mv.speeds_mps[speed]:.1f} m/s"
            self.kinds[kind] += 1
        return actions


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "large_area.yaml")
    ap.add_argument("--seeds", type=int, default=3, help="the first this many evaluation seeds")
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    network = build_network(sc)
    seeds = sc.eval.seed_list[: args.seeds]
    kinds: Counter = Counter()
    counting = partial(CountingRollout, kinds=kinds)
    rollout = evaluate_controller(sc, network, counting, seeds)["fleet"]
    triage = evaluate_baselines(sc, network, seeds, ["triage"])["triage"]["fleet"]
    total = sum(kinds.values())
    print(f"{sc.name}, seeds {seeds[0]}-{seeds[-1]}: {total} UAV decisions")
    print("| move flown | decisions | share |")
    print("|---|---|---|")
    for kind, count in kinds.most_common():
        print(f"| {kind} | {count} | {100 * count / total:.1f} % |")
    print()
    print("| policy | return | mean battery (uJ) | UAV energy (J) |")
    print("|---|---|---|---|")
    for name, f in (("rollout", rollout), ("triage", triage)):
        figures = f"{f['return']:.1f} | {f['mean_energy_uj']:.1f} | {f['energy_total_j']:.0f}"
        print(f"| {name} | {figures} |")


if __name__ == "__main__":
    main()
