"""Does a rule-free pointer fleet's critic judge the later slots right? Its Q-value of the move
it flies against the return that move actually earns from the same state (Monte Carlo, the
learner's own discount), by the part of the episode the state lies in.

    python benchmarks/critic_check.py RUN_DIR                 # validation seeds 20000-20009
    python benchmarks/critic_check.py RUN_DIR --episodes 20

Each slot, each UAV: ``Q = min_e Q_e(s, a)`` of the policy's choice (divided by the learner's
``reward_scale``, so in reward units), and ``G = sum_k gamma^k r[t + k]``, the discounted sum of
that UAV's rewards from the slot to the episode's end under the same policy (the episode's end
cuts the sum; the learner's target there bootstraps nothing either). Also the gap between the
critic's best and second-best choice: a critic that cannot tell its choices apart leaves the
policy on whatever move its noise favours.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from multiswipt.envs.core import FleetCore
from multiswipt.network import build_network
from multiswipt.orchestration.jobs import make_jobs
from multiswipt.orchestration.run.evaluate import evaluation_seeds, with_evaluation
from multiswipt.orchestration.run.folder import open_run
from multiswipt.orchestration.run.policies import policy_factory


def q_values(learner, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(B, A)`` the critics' minimum over every choice (reward units; -inf where invalid)."""
    win = torch.from_numpy(learner._member_view(obs[:, None, :].astype(np.float32)))
    mask = torch.ones(win.shape[:3], dtype=torch.bool)
    with torch.no_grad():
        q, valid = learner.critic.values(win, mask)  # (M, E, B, A), (M, B, A)
    q = q.min(1).values.reshape(obs.shape[0], -1).numpy() / learner.config.reward_scale
    valid = valid.reshape(obs.shape[0], -1).numpy()
    return np.where(valid, q, -np.inf), valid


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--episodes", type=int, default=10, help="the validation seeds' first")
    args = ap.parse_args()
    run_dir, scenario = open_run(args.run_dir)
    scenario = with_evaluation(scenario, None, None, "validation")
    network = build_network(scenario)
    core = FleetCore(scenario, network)
    policy = policy_factory(scenario, network, run_dir, make_jobs(scenario, run_dir, network))(core)
    learner = next(iter(policy.pm.learners.values()))
    gamma = learner.config.gamma
    qs, gs, gaps, when = [], [], [], []
    for seed in evaluation_seeds(scenario.eval, args.episodes):
        obs, rewards, taken = core.reset_seeded(seed), [], []
        while not core.world.done:
            q, valid = q_values(learner, obs)
            actions = policy.act(obs, deterministic=True)
            choice = core.pointer_choices(actions)
            top = np.sort(np.where(valid, q, -np.inf), axis=1)[:, ::-1]
            gaps.append(np.where(valid.sum(1) > 1, top[:, 0] - top[:, 1], np.nan))
            taken.append(q[np.arange(core.n_uavs), choice])
            when.append(np.full(core.n_uavs, core.world.slot))
            obs, r, _, _ = core.step(actions)
            rewards.append(r)
        r = np.array(rewards)  # (T, N)
        g = np.zeros_like(r)
        for t in range(len(r) - 1, -1, -1):
            g[t] = r[t] + (gamma * g[t + 1] if t + 1 < len(r) else 0.0)
        qs.append(np.array(taken)), gs.append(g)
    q, g = np.concatenate(qs).ravel(), np.concatenate(gs).ravel()
    slot, gap = np.concatenate(when).ravel(), np.concatenate(gaps).ravel()
    horizon = scenario.physics.horizon_slots
    parts = {
        "first third": slot < horizon // 3,
        "middle third": (slot >= horizon // 3) & (slot < 2 * horizon // 3),
        "last third": slot >= 2 * horizon // 3,
    }
    out = {"run": str(run_dir), "gamma": gamma, "uav_slots": int(q.size)}
    for name, rows in {"all": np.ones_like(q, bool), **parts}.items():
        err = q[rows] - g[rows]
        out[name] = {
            "Q": round(float(q[rows].mean()), 1),
            "G": round(float(g[rows].mean()), 1),
            "Q - G mean": round(float(err.mean()), 1),
            "Q - G std": round(float(err.std()), 1),
            "corr(Q, G)": round(float(np.corrcoef(q[rows], g[rows])[0, 1]), 3),
            "best - second Q, median": round(float(np.nanmedian(gap[rows])), 2),
        }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
