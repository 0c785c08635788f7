"""Correctness against published figures on gymnasium ``Pendulum-v1``.

Reference (stable-baselines3 rl-zoo): about -150 mean return after 20k steps for SAC, TD3 and
DDPG, about -172 after 100k for PPO. Our bar: SAC, SAC-SK (``cpu`` profile), TD3 and DDPG reach a
mean deterministic evaluation return of -250 or better within 20k steps; PPO -400 or better
within 100k steps.

    python benchmarks/learning_check.py                       # everything, seed 0
    python benchmarks/learning_check.py --algos sac,td3 --seeds 0,1 --out runs/lc.jsonl

Prints a markdown table of the final return per algorithm and seed (and appends one JSON line
per run to ``--out`` when given).

``--algos memory`` runs the memory task of ``tests/agents/toy_envs.py`` (a cue visible at the
first step only, the reward at the last step ``1 - |a - cue|``): SAC-SK with its default
whole-episode window must reach 0.9 (best 1), and with ``window: 1`` it cannot beat chance (0).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from agents import make_learner

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "agents"))
from toy_envs import Cue, episode_return, run  # the memory task of the tests

STEPS = {"sac_sk": 20_000, "sac": 20_000, "td3": 20_000, "ddpg": 20_000, "ppo": 100_000}
THRESHOLD = {"sac_sk": -250.0, "sac": -250.0, "td3": -250.0, "ddpg": -250.0, "ppo": -400.0}
# Pendulum settings in the spirit of the rl-zoo ones (lr 1e-3, gamma 0.98-0.99, batch 256)
_OFF = {
    "gamma": 0.99,
    "actor_lr": 1e-3,
    "critic_lr": 1e-3,
    "batch_size": 256,
    "learning_starts": 1000,
    "buffer_size": 200_000,
    "tau": 5e-3,
}
PENDULUM: dict[str, dict] = {
    "sac": {**_OFF, "policy_frequency": 1, "alpha": 1.0, "alpha_lr": 1e-3},
    # Pendulum is fully observed and its episodes are 200 steps: a window of 8 (the default
    # whole-episode window would be 201 steps); the memory task checks the default window.
    "sac_sk": {**_OFF, "policy_frequency": 1, "alpha": 1.0, "alpha_lr": 1e-3, "window": 8},
    "td3": {**_OFF, "gamma": 0.98, "policy_frequency": 2},
    "ddpg": {**_OFF, "gamma": 0.98},
    "ppo": {
        "gamma": 0.9,
        "gae_lambda": 0.95,
        "learning_rate": 1e-3,
        "n_steps": 1024,
        "batch_size": 64,
        "n_epochs": 10,
        "ent_coef": 0.0,
        "clip_coef": 0.2,
        "reward_scale": 0.1,
        "log_std_init": -0.5,
    },
}
NUM_ENVS = {"ppo": 4}


def evaluate(learner, episodes: int, seed: int = 10_000) -> float:
    env = gym.make("Pendulum-v1")
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        total, done, start = 0.0, False, True
        while not done:
            a = learner.act(
                obs[None].astype(np.float32), deterministic=True, episode_start=np.array([start])
            )
            obs, r, term, trunc, _ = env.step(a[0])
            total += float(r)
            done, start = term or trunc, False
        returns.append(total)
    return float(np.mean(returns))


def train(
    algo: str, seed: int, steps: int, eval_every: int, episodes: int, overrides: dict | None = None
) -> dict:
    n = NUM_ENVS.get(algo, 1)
    envs = [gym.make("Pendulum-v1") for _ in range(n)]
    learner = make_learner(
        algo,
        envs[0].observation_space,
        envs[0].action_space,
        num_envs=n,
        overrides={**PENDULUM[algo], **(overrides or {})},
        seed=seed,
    )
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
    return {
        "algo": algo,
        "seed": seed,
        "steps": steps,
        "final_return": final,
        "threshold": THRESHOLD[algo],
        "passed": final >= THRESHOLD[algo],
        "wall_s": wall,
        "curve": curve,
    }


MEMORY_SK = {
    "actor_sru_hidden": 16,
    "actor_kan": (16,),
    "critic_sru_hidden": 16,
    "critic_kan": (16,),
    "batch_size": 64,
    "learning_starts": 256,
    "actor_lr": 3e-3,
    "critic_lr": 3e-3,
    "alpha_lr": 3e-3,
    "policy_frequency": 1,
    "gamma": 0.9,
}


def memory_task(seed: int, steps: int = 450) -> list[dict]:
    """SAC-SK on the cue task, default history against ``window: 1`` (16 streams)."""
    rows = []
    for label, window in (("sac_sk (default window)", None), ("sac_sk (window 1)", 1)):
        extra = {} if window is None else {"window": window}
        learner = make_learner(
            "sac_sk",
            Cue.observation_space,
            Cue.action_space,
            num_envs=16,
            overrides={**MEMORY_SK, **extra},
            seed=seed,
            horizon=4,
        )
        t0 = time.perf_counter()
        run(learner, Cue(16, seed=seed), steps)
        final = episode_return(learner, Cue(256, seed=100))
        bar, passed = (0.9, final >= 0.9) if window is None else (0.15, abs(final) < 0.15)
        rows.append(
            {
                "algo": label,
                "seed": seed,
                "steps": steps * 16,
                "final_return": final,
                "threshold": bar,
                "passed": passed,
                "wall_s": time.perf_counter() - t0,
                "window": learner.config.window,
            }
        )
    return rows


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
        if algo == "memory":
            for seed in [int(s) for s in args.seeds.split(",")]:
                rows += memory_task(seed)
            continue
        for seed in [int(s) for s in args.seeds.split(",")]:
            res = train(
                algo, seed, args.steps or STEPS[algo], args.eval_every, args.episodes, extra
            )
            res["overrides"] = extra
            rows.append(res)
            print(
                f"{algo} seed {seed}: {res['final_return']:.1f} "
                f"({'pass' if res['passed'] else 'FAIL'}, {res['wall_s']:.0f} s)",
                flush=True,
            )
            if args.out:
                with open(args.out, "a") as f:
                    f.write(json.dumps(res) + "\n")
    print("\n| algorithm | seed | env steps | final return (10 ep.) | bar | result | wall s |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        if "window" in r:  # memory task: the bar is >= 0.9 with memory, |return| < 0.15 without
            bar = ">= 0.9" if r["threshold"] == 0.9 else "abs < 0.15"
            print(
                f"| {r['algo']} (W = {r['window']}) | {r['seed']} | {r['steps']} | "
                f"{r['final_return']:.3f} | {bar} | {'pass' if r['passed'] else 'FAIL'} | "
                f"{r['wall_s']:.0f} |"
            )
            continue
        print(
            f"| {r['algo']} | {r['seed']} | {r['steps']} | {r['final_return']:.1f} | "
            f"{r['threshold']:.0f} | {'pass' if r['passed'] else 'FAIL'} | {r['wall_s']:.0f} |"
        )


if __name__ == "__main__":
    main()
