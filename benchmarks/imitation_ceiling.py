"""How well the main job's actor imitates the rollout: behaviour cloning alone, no env.

    python benchmarks/imitation_ceiling.py                         # 40 episodes, 3000 steps
    python benchmarks/imitation_ceiling.py --updates 10000 --eval-every 2500
    python benchmarks/imitation_ceiling.py --episodes 80 --set layout.seed=47 \
        --set agent.hyperparameters.demo_pretrain_lr=3e-4

The rollout (one step of policy iteration on `triage`) is above the rule on large_area, and it
leaves the rule in about one decision in fifteen. This plays its episodes as demonstrations
(`multiswipt.demonstrations`, each move coded as the action that flies it), and trains a fresh
actor of the scenario's learner (seed 0) on them with the learner's own cloning: the steps
``demo_pretrain`` takes before the first update (``SAC.clone_demonstrations``: its minibatch,
gradient clipping and ``demo_pretrain_lr``; with the categorical head, the cross-entropy of the
choice probabilities on the demonstrated choice). It then evaluates the actor on the scenario's
held-out seeds beside `triage`: whether the network carries the rollout's departures from the
rule at all, before any critic is involved. One torch thread.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from multiswipt.config import load_scenario
from multiswipt.demonstrations import play_demonstrations
from multiswipt.envs.fleet_v0 import FleetEnv
from multiswipt.network import build_network
from multiswipt.orchestration.run.evaluation import evaluate_baselines, evaluate_controller
from multiswipt.orchestration.run.policies import PolicyController, make_policy_map

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "large_area.yaml")
    ap.add_argument("--episodes", type=int, default=40, help="rollout episodes to imitate")
    ap.add_argument("--updates", type=int, default=3000, help="cloning steps")
    ap.add_argument(
        "--eval-every", type=int, default=0, help="also evaluate every N steps (0: at the end)"
    )
    ap.add_argument("--set", action="append", default=[], help="override a scenario key")
    args = ap.parse_args()
    torch.set_num_threads(1)
    sc = load_scenario(args.scenario, ["agent.hyperparameters.demonstrations=rollout", *args.set])
    network = build_network(sc)
    env = FleetEnv(sc, network=network)
    t0 = time.perf_counter()
    steps = play_demonstrations(env, "rollout", args.episodes, sc.train.seed)
    print(f"{args.episodes} rollout episodes played in {time.perf_counter() - t0:.0f} s")
    agents = list(env.possible_agents)
    space = env.observation_space(agents[0]), env.action_space(agents[0])
    pm = make_policy_map(sc, agents, *space, seed=sc.train.seed)
    pm.set_demonstrations(steps)
    learner = pm.learner_for(agents[0])
    triage = evaluate_baselines(sc, network, sc.eval.seed_list, ["triage"])["triage"]["fleet"]
    t0 = time.perf_counter()
    # the learner's own cloning (``demo_pretrain``'s steps), 1000 at a time between reports
    evals = set(range(args.eval_every, args.updates, args.eval_every)) if args.eval_every else set()
    marks = sorted({*range(1000, args.updates, 1000), *evals, args.updates})
    for done in marks:
        learner.clone_demonstrations(done)
        loss = float(learner._last_losses["losses/demo_pretrain"].sum())
        took = time.perf_counter() - t0
        print(f"step {done}: cloning loss of the last minibatch {loss:.4f} ({took:.0f} s)")
        if done in evals:
            _report(sc, network, pm, agents, triage, f"after {done} steps")
    _report(sc, network, pm, agents, triage, f"after {args.updates} steps")


def _report(sc, network, pm, agents, triage: dict, when: str) -> None:
    """The cloned actor against ``triage`` on the held-out seeds, as a small table."""
    seeds = sc.eval.seed_list
    imitated = evaluate_controller(sc, network, lambda core: PolicyController(pm, agents), seeds)[
        "fleet"
    ]
    print(f"held-out seeds {seeds[0]}-{seeds[-1]}, {when}:")
    print("| policy | return | mean battery (uJ) |")
    print("|---|---|---|")
    for name, f in (("cloned actor", imitated), ("triage", triage)):
        print(f"| {name} | {f['return']:.1f} | {f['mean_energy_uj']:.1f} |")
    gain = 100 * (imitated["return"] / triage["return"] - 1)
    battery = 100 * (imitated["mean_energy_uj"] / triage["mean_energy_uj"] - 1)
    print(f"against triage: return {gain:+.2f} %, mean battery {battery:+.2f} %")


if __name__ == "__main__":
    main()
