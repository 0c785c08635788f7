"""Helpers the tests share: a tiny scenario that trains in seconds, a small fleet, and the CLI
run in a subprocess or in this process."""

from __future__ import annotations

import os
import subprocess
import sys

TINY = """\
# Two UAVs over eight terminals, five-slot episodes: runs in seconds.
name: tiny
seed: 1
physics: {horizon_slots: 5}
layout: {kind: poisson, area_m: [-15, -15, 15, 15], n_terminals: 8, min_spacing_m: 3.0, seed: 2}
fleet: {n_uavs: 2}
observation: {mode: rich}
agent:
  algorithm: sac_sk
  sharing: shared
  hyperparameters: {actor_sru_hidden: 8, actor_kan: [8], critic_sru_hidden: 8, critic_kan: [8],
                    batch_size: 16, learning_starts: 20}
train: {steps: 100, checkpoint_interval: 25, eval_interval: 50, eval_episodes: 1}
eval: {episodes: 2, baselines: [random, hover]}
"""

#: Small networks for each algorithm (``--set agent.hyperparameters=...``).
TINY_HP = {
    "sac_sk": "{actor_sru_hidden: 8, actor_kan: [8], critic_sru_hidden: 8, critic_kan: [8], "
    "batch_size: 16, learning_starts: 10}",
    "sac": "{actor_hidden: [8], critic_hidden: [8], batch_size: 16, learning_starts: 10}",
    "td3": "{actor_hidden: [8], critic_hidden: [8], batch_size: 16, learning_starts: 10}",
    "ddpg": "{actor_hidden: [8], critic_hidden: [8], batch_size: 16, learning_starts: 10}",
    "ppo": "{hidden: [8], n_steps: 10, batch_size: 10, n_epochs: 1}",
}

#: Three UAVs over nine terminals (the env tests' fleet).
SMALL_FLEET = {
    "name": "small_fleet",
    "layout": {
        "kind": "poisson",
        "area_m": [-25, -25, 25, 25],
        "n_terminals": 9,
        "min_spacing_m": 4.0,
        "seed": 4,
    },
    "fleet": {"n_uavs": 3},
}


def cli_env() -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        OMP_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
        MULTISWIPT_RAY_CPUS="2",
        PYTHONHASHSEED="0",
        COLUMNS="120",
    )
    env.pop("MULTISWIPT_DEBUG", None)
    return env


def multiswipt(
    *args: str, timeout: float = 120, check: bool = False, extra_env: dict[str, str] | None = None
) -> subprocess.CompletedProcess:
    """``multiswipt ARGS`` in a subprocess (the CLI as users run it)."""
    proc = subprocess.run(
        [sys.executable, "-m", "multiswipt.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**cli_env(), **(extra_env or {})},
    )
    if check and proc.returncode != 0:
        raise AssertionError(
            f"exit {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
        )
    return proc


def popen(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "multiswipt.cli", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=cli_env(),
    )


def cli(*args: str):
    """``multiswipt ARGS`` in this process (typer's runner: no interpreter start, no re-import);
    the result has ``exit_code``, ``stdout`` and ``stderr``."""
    from typer.testing import CliRunner

    from multiswipt.cli import app

    return CliRunner().invoke(app, [str(a) for a in args], env={"COLUMNS": "120"})
