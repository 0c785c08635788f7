"""The Python entry points: ``multiswipt.run``, ``results``, ``load`` with ``act`` / ``predict``."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import multiswipt

STEPS = {"train.steps": 20, "train.eval_interval": 0}  # learning_starts: 20 transitions


def test_import_multiswipt_stays_light() -> None:
    code = (
        "import sys, multiswipt; "
        "heavy = {'numpy', 'torch', 'typer', 'pydantic'} & set(sys.modules); "
        "print(sorted(heavy)); print(sorted(n for n in dir(multiswipt) if not n.startswith('_')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    heavy, names = out.stdout.splitlines()
    assert heavy == "[]"
    assert names == "['Fleet', 'RunResults', 'load', 'results', 'run']"


@pytest.fixture(scope="module", params=["shared", "independent"])
def trained(request, tiny_yaml, tmp_path_factory):
    out = tmp_path_factory.mktemp(f"api_{request.param}")
    return multiswipt.run(
        tiny_yaml, {**STEPS, "agent.sharing": request.param}, out=out, plots=False
    )


def test_run_returns_the_run_folders_results(trained) -> None:
    assert trained.status == "done" and trained.run_dir.is_dir()
    again = multiswipt.results(trained.run_dir)
    assert again.fleet == trained.fleet and set(again.baselines) == {"random", "hover"}
    assert len(trained.table("curves")) == 4 * 3  # 4 episodes x (2 clusters + fleet)
    assert trained.metrics["train"][next(iter(trained.metrics["train"]))]["steps"] == 20


def test_loaded_fleet_replays_the_evaluation(trained) -> None:
    fleet = multiswipt.load(trained.run_dir)
    env = fleet.env()
    seed = fleet.scenario.eval.seed_list[0]
    obs, _ = env.reset(seed=seed)
    total = 0.0
    while env.agents:
        obs, rewards, *_ = env.step(fleet.act(obs))
        total += sum(rewards.values())
    # The deterministic policy, acting through the public API, flies the evaluation's first episode.
    assert total == pytest.approx(trained.fleet["episode_returns"][0], rel=1e-9)


def test_act_and_predict_per_agent(trained) -> None:
    fleet = multiswipt.load(trained.run_dir)
    obs, _ = fleet.env().reset(seed=3)
    det = fleet.act(obs)
    assert sorted(det) == fleet.agents and all(
        a.shape == (2,) and a.dtype == np.float32 for a in det.values()
    )
    fleet.reset()
    assert all(np.array_equal(det[a], b) for a, b in fleet.act(obs).items())
    fleet.reset()
    sampled = fleet.act(obs, deterministic=False)
    assert any(not np.array_equal(det[a], sampled[a]) for a in det)
    arr, state = fleet.predict(
        np.stack([obs[a] for a in fleet.agents]), episode_start=True, deterministic=True
    )
    assert state is None and np.array_equal(arr, np.stack([det[a] for a in fleet.agents]))
    one = {"uav_1": obs["uav_1"]}
    if fleet.scenario.agent.sharing == "independent":
        fleet.reset()
        assert np.array_equal(fleet.act(one)["uav_1"], det["uav_1"])
    else:
        with pytest.raises(KeyError, match="acts for every agent"):
            fleet.act(one)


def test_a_loaded_fleet_acts_on_the_runs_torch_threads(trained) -> None:
    import torch

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        multiswipt.load(trained.run_dir)  # the run's train.torch_threads: 1
        assert torch.get_num_threads() == 1
        multiswipt.load(trained.run_dir, torch_threads=2)
        assert torch.get_num_threads() == 2
        with pytest.raises(Exception, match="torch_threads: 0 is not a thread count"):
            multiswipt.load(trained.run_dir, torch_threads=0)
    finally:
        torch.set_num_threads(before)
