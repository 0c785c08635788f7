"""Correctness against published figures on gymnasium ``Pendulum-v1``.

Reference (stable-baselines3 rl-zoo): about -150 mean return after 20k steps for SAC, TD3 and
DDPG, about -172 after 100k for PPO. Our bar: SAC, SAC-SK (``cpu`` profile), TD3 and DDPG reach a
mean deterministic evaluation return of -250 or better within 20k steps; PPO -400 or better
within 100k steps.

    python benchmarks/learning_check.py                       # everything, seed 0
    python benchmarks/learning_check.py --algos sac,td3 --seeds 0,1 --out runs/lc.jsonl

Prints a markdown table of the final return per algorithm and seed (and appends one JSON line
per run to ``--out`` when given).
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np
import torch

from agents import make_learner

STEPS = {"sac_sk": 20_000, "sac": 20_000, "td3": 20_000, "ddpg": 20_000, "ppo": 100_000}
THRESHOLD = {"sac_sk": -250.0, "sac": -250.0, "td3": -250.0, "ddpg": -250.0, "ppo": -400.0}
# Pendulum settings in the spirit of the rl-zoo ones (lr 1e-3, gamma 0.98-0.99, batch 256)
_OFF = {"gamma": 0.99, "actor_lr": 1e-3, "critic_lr": 1e-3, "batch_size": 256,
        "learning_starts": 1000, "buffer_size": 200_000, "tau": 5e-3}
PENDULUM: dict[str, dict] = {
    "sac": {**_OFF, "policy_frequency": 1, "alpha": 1.0, "alpha_lr": 1e-3},
    "sac_sk": {**_OFF, "policy_frequency": 1, "alpha": 1.0, "alpha_lr": 1e-3},
    "td3": {**_OFF, "gamma": 0.98, "policy_frequency": 2},
    "ddpg": {**_OFF, "gamma": 0.98},
    "ppo": {"gamma": 0.9, "gae_lambda": 0.95, "learning_rate": 1e-3, "n_steps": 1024,
            "batch_size": 64, "n_epochs": 10, "ent_coef": 0.0, "clip_coef": 0.2,
            "reward_scale": 0.1, "log_std_init": -0.5},
}
NUM_ENVS = {"ppo": 4}


def evaluate(learner, episodes: int, seed: int = 10_000) -> float:
    env = gym.make("Pendulum-v1")
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        total, done, start = 0.0, False, True
        while not done:
            a = learner.act(obs[None].astype(np.float32), deterministic=True,
                            episode_start=np.array([start]))
            obs, r, term, trunc, _ = env.step(a[0])
            total += float(r)
            done, start = term or trunc, False
        returns.append(total)
    return float(np.mean(returns))


def train(algo: str, seed: int, steps: int, eval_every: int, episodes: int,
          overrides: dict | None = None) -> dict:
    n = NUM_ENVS.get(algo, 1)
    envs = [gym.make("Pendulum-v1") for _ in range(n)]
    learner = make_learner(algo, envs[0].observation_space, envs[0].action_space, num_envs=n,
                           overrides={**PENDULUM[algo], **(overrides or {})}, seed=seed)
    obs = np.stack([e.reset(seed=seed * 100 + i)[0] for i, e in enumerate(envs)])
    start = np.ones(n, bool)
    curve = []
    t0 = time.perf_counter()
    for step in range(1, steps // n + 1):
        actions = learner.act(obs, episode_start=start)
        nxt, rew = np.empty_like(obs), np.empty(n, np.float32)
        term, trunc = np.zeros(n, bool), np.zeros(n, bool)
        new_obs = np.empty_like(obs)
        for i, env in enumerate(envs):
            o, r, te, tr, _ = env.step(actions[i])
            nxt[i], rew[i], term[i], trunc[i] = o, r, te, tr
            new_obs[i] = env.reset()[0] if (te or tr) else o
        learner.observe(obs, actions, rew, nxt, term, trunc)
        learner.update()
        obs, start = new_obs, term | trunc
        if eval_every and (step * n) % eval_every < n:
            curve.append((step * n, evaluate(learner, 5)))
            print(f"  {algo} seed {seed} step {step * n}: {curve[-1][1]:.1f}", flush=True)
    wall = time.perf_counter() - t0
    final = evaluate(learner, episodes)
    return {"algo": algo, "seed": seed, "steps": steps, "final_return": final,
            "threshold": THRESHOLD[algo], "passed": final >= THRESHOLD[algo],
            "wall_s": wall, "curve": curve}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--algos", default="sac_sk,sac,td3,ddpg,ppo")
    p.add_argument("--seeds", default="0")
    p.add_argument("--episodes", type=int, default=10, help="final evaluation episodes")
    p.add_argument("--eval-every", type=int, default=5000, help="curve points (0 = none)")
    p.add_argument("--steps", type=int, default=0, help="override the step budget (0 = spec)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--set", default="", help="extra overrides, e.g. window=4,kan_fused=true")
    p.add_argument("--out", default="")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    extra = {}
    for kv in filter(None, args.set.split(",")):
        k, v = kv.split("=")
        extra[k] = json.loads(v)
    rows = []
    for algo in args.algos.split(","):
        for seed in [int(s) for s in args.seeds.split(",")]:
            res = train(algo, seed, args.steps or STEPS[algo], args.eval_every, args.episodes,
                        extra)
            res["overrides"] = extra
            rows.append(res)
            print(f"{algo} seed {seed}: {res['final_return']:.1f} "
                  f"({'pass' if res['passed'] else 'FAIL'}, {res['wall_s']:.0f} s)", flush=True)
            if args.out:
                with open(args.out, "a") as f:
                    f.write(json.dumps(res) + "\n")
    print("\n| algorithm | seed | env steps | final return (10 ep.) | bar | result | wall s |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['algo']} | {r['seed']} | {r['steps']} | {r['final_return']:.1f} | "
              f"{r['threshold']:.0f} | {'pass' if r['passed'] else 'FAIL'} | {r['wall_s']:.0f} |")


if __name__ == "__main__":
    main()
