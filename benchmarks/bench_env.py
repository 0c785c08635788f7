"""Environment step speed: fleet scaling and the single env against gymnasium's Pendulum-v1.

Every figure is measured side by side in one run (interleaved repeats, best of each), because
shared machines are noisy. Prints the steps per second of the fleet env at 1, 4, 16 and 64 UAVs
(10 terminals each), and the two ratios the project holds itself to:

- a 64-UAV / 640-terminal fleet step costs at most 4x a 1-UAV / 10-terminal step;
- a single-env step costs at most 5x a Pendulum-v1 step (both through ``gymnasium.make``).

Usage: python benchmarks/bench_env.py [--seconds 1.0] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import multiswipt.envs  # noqa: F401  (registers multiswipt/SwiptMec-v0)
from multiswipt.config import scenario_from_dict
from multiswipt.envs import fleet_v0

UAV_COUNTS = (1, 4, 16, 64)


def fleet_scenario(n_uavs: int) -> dict:
    """n_uavs clusters of 10 terminals over an area that grows with the fleet."""
    side = 40.0 * np.sqrt(n_uavs)
    return {
        "name": f"bench_{n_uavs}",
        "layout": {
            "kind": "poisson",
            "area_m": [0, 0, side, side],
            "n_terminals": 10 * n_uavs,
            "min_spacing_m": 2.0,
        },
        "fleet": {
            "n_uavs": n_uavs,
            "clustering": "balanced" if n_uavs <= 16 else "kmeans",
            "kmeans_inits": 2,
        },
        "observation": {"mode": "rich"},
    }


def fleet_stepper(n_uavs: int):
    env = fleet_v0.parallel_env(scenario_from_dict(fleet_scenario(n_uavs)))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [
        {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.possible_agents}
        for _ in range(64)
    ]

    def step(k: int) -> None:
        env.step(actions[k % 64])
        if not env.agents:
            env.reset()

    return step


def gym_stepper(env_id: str):
    env = gym.make(env_id)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, env.action_space.shape).astype(np.float32) for _ in range(64)]

    def step(k: int) -> None:
        _, _, term, trunc, _ = env.step(actions[k % 64])
        if term or trunc:
            env.reset()

    return step


def rate(step, seconds: float) -> float:
    """Steps per second over about ``seconds`` (after a short warm-up)."""
    for k in range(50):
        step(k)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(50):
            step(n)
            n += 1
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    steppers = {f"fleet n={n}": fleet_stepper(n) for n in UAV_COUNTS}
    steppers["single SwiptMec-v0"] = gym_stepper("multiswipt/SwiptMec-v0")
    steppers["Pendulum-v1"] = gym_stepper("Pendulum-v1")
    best = dict.fromkeys(steppers, 0.0)
    for _ in range(args.repeats):
        for name, step in steppers.items():
            best[name] = max(best[name], rate(step, args.seconds))
    print(f"{'env':24s} {'steps/s':>10s} {'us/step':>9s}")
    for name, sps in best.items():
        print(f"{name:24s} {sps:10.0f} {1e6 / sps:9.1f}")
    fleet_ratio = best["fleet n=1"] / best["fleet n=64"]
    pend_ratio = best["Pendulum-v1"] / best["single SwiptMec-v0"]
    print(
        f"fleet 64 UAVs / 1 UAV step cost: {fleet_ratio:.2f}x (target <= 4x): "
        f"{'PASS' if fleet_ratio <= 4 else 'FAIL'}"
    )
    print(
        f"single env / Pendulum-v1 step cost: {pend_ratio:.2f}x (target <= 5x): "
        f"{'PASS' if pend_ratio <= 5 else 'FAIL'}"
    )


if __name__ == "__main__":
    main()
