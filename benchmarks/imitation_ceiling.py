"""How well the main job's actor imitates the rollout: behaviour cloning alone, no env.

    python benchmarks/imitation_ceiling.py                         # 40 episodes, 3000 updates
    python benchmarks/imitation_ceiling.py --episodes 120 --updates 6000
    python benchmarks/imitation_ceiling.py --episodes 120 --updates 6000 \
        --set action.snap=slot --set agent.hyperparameters.policy_head=categorical

The rollout (one step of policy iteration on `triage`) is above the rule on large_area, and it
leaves the rule in about one decision in fifteen. This plays its episodes as demonstrations
(`multiswipt.demonstrations`, the moves coded as the anchored snap's actions), trains the main
job's SAC-SK actor (set encoder, SRU, KAN; a fresh one, seed 0) on them by behaviour cloning
alone (the squared distance of its deterministic action to the demonstrated one, Adam 1e-3,
minibatches of 256; with the pointer coding and the categorical head, ``--set`` as above, the
cross-entropy of its choice probabilities on the demonstrated choice, every move of the rollout
then expressible) and evaluates it on the scenario's held-out seeds beside `triage`: whether
the network can carry the rollout's departures from the rule at all, before any critic is
involved. One torch thread.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from agents.buffers import to_tensors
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
    ap.add_argument("--updates", type=int, default=3000, help="behaviour-cloning steps")
    ap.add_argument("--lr", type=float, default=1e-3, help="Adam's learning rate for the cloning")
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
    opt = torch.optim.Adam(learner.actor.parameters(), lr=args.lr)
    triage = evaluate_baselines(sc, network, sc.eval.seed_list, ["triage"])["triage"]["fleet"]
    t0, recent = time.perf_counter(), []
    for i in range(args.updates):
        b = to_tensors(learner.demos.sample_members(256, learner.rngs, learner.num_envs), "cpu")
        loss = learner._cloning_loss(b["obs"], b["mask"], b["actions"]).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
        recent.append(loss.item())
        if (i + 1) % 1000 == 0:
            took = time.perf_counter() - t0
            print(f"step {i + 1}: mean cloning loss {sum(recent) / len(recent):.4f} ({took:.0f} s)")
            recent = []
        if args.eval_every and (i + 1) % args.eval_every == 0 and i + 1 < args.updates:
            _report(sc, network, pm, agents, triage, f"after {i + 1} steps")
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
