"""Batched members two ways: the member axis inside the network (ours: every layer holds M
parameter sets, one batched matrix product each) against ``torch.func``'s way (one lone network's
parameters stacked with ``stack_module_state`` and its forward ``vmap``-ed over members, so the
network code never sees the member axis).

    python benchmarks/bench_members_vmap.py            # K = 4, 16 (a minute on one core)
    python benchmarks/bench_members_vmap.py --ks 4,16,64

Each row times one critic forward and backward (twin critics, cpu profile, batch 256, obs 8,
act 2) with K members, the two ways interleaved round by round so that other work on the
machine disturbs both alike; process CPU time, medians, one thread. A way that cannot run the
network says why instead of a time.
"""

from __future__ import annotations

import argparse
import copy
import time

import numpy as np
import torch
from torch.func import functional_call, stack_module_state, vmap

from agents.config import preset
from agents.nets.actor_critic import EnsembleCritic

OBS, ACT, BATCH = 8, 2, 256
CASES = (
    ("SAC (MLP torso)", "sac", 1, {}),
    ("SAC-SK, window 1 (SRU -> KAN)", "sac_sk", 1, {"window": 1}),
    ("SAC-SK, whole-episode window of 31", "sac_sk", 31, {}),
)


def _inputs(k: int, window: int) -> tuple[torch.Tensor, ...]:
    g = torch.Generator().manual_seed(0)
    obs = torch.randn(k, BATCH, window, OBS, generator=g)
    mask = torch.ones(k, BATCH, window, dtype=torch.bool)
    action = torch.randn(k, BATCH, ACT, generator=g)
    past = torch.randn(k, BATCH, window - 1, ACT, generator=g)
    return obs, mask, action, past


def _ours(cfg, k: int, inputs):
    critic = EnsembleCritic(cfg, OBS, ACT, 2, members=k)

    def step() -> None:
        critic(*inputs).square().mean().backward()

    return step


def _vmapped(cfg, k: int, inputs):
    lone = [EnsembleCritic(cfg, OBS, ACT, 2, members=1) for _ in range(k)]
    params, buffers = stack_module_state(lone)
    base = copy.deepcopy(lone[0]).to("meta")

    def one(p, b, obs, mask, action, past):  # a lone critic sees a member axis of 1
        args = (obs[None], mask[None], action[None], past[None])
        return functional_call(base, (p, b), args)[0]

    forward = vmap(one)

    def step() -> None:
        forward(params, buffers, *inputs).square().mean().backward()

    return step


def _interleaved(steps: dict, rounds: int = 15, warmup: int = 2) -> dict[str, float | str]:
    out: dict[str, float | str] = {}
    times: dict[str, list[float]] = {name: [] for name in steps}
    for name, step in steps.items():
        try:
            for _ in range(warmup):
                step()
        except Exception as err:  # the way cannot run this network: say why
            out[name] = f"{type(err).__name__}: {str(err).splitlines()[0][:90]}"
    live = [n for n in steps if n not in out]
    for _ in range(rounds):
        for name in live:
            t0 = time.process_time()
            steps[name]()
            times[name].append(time.process_time() - t0)
    out.update({n: 1e3 * float(np.median(times[n])) for n in live})
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--ks", default="4,16")
    args = p.parse_args()
    torch.set_num_threads(1)
    print(
        "| critic | K | ours: member axis in the layers, ms | torch.func vmap, ms | vmap / ours |"
    )
    print("|---|---|---|---|---|")
    for label, algo, window, extra in CASES:
        cfg = preset(algo, "cpu", extra)
        for k in map(int, args.ks.split(",")):
            inputs = _inputs(k, window)
            r = _interleaved({"ours": _ours(cfg, k, inputs), "vmap": _vmapped(cfg, k, inputs)})
            ours, vm = r["ours"], r["vmap"]
            ratio = (
                f"{vm / ours:.2f}x" if isinstance(vm, float) and isinstance(ours, float) else "-"
            )
            fmt = [f"{x:.1f}" if isinstance(x, float) else x for x in (ours, vm)]
            print(f"| {label} | {k} | {fmt[0]} | {fmt[1]} | {ratio} |", flush=True)


if __name__ == "__main__":
    main()
