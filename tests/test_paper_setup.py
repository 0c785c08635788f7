"""The paper's set-up: its reset, no silent non-learning, and our figures beside Fig. 8."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from multiswipt import physics as ph
from multiswipt.config import load_scenario
from multiswipt.metrics import EpisodeMetrics
from multiswipt.orchestration.errors import UserError
from multiswipt.orchestration.run.paper_table import PAPER_FIG8
from multiswipt.orchestration.run.plan import plan_run
from tests.helpers import multiswipt

pytestmark = pytest.mark.slow  # the paper's set-up trained end to end


def test_jain_above_the_floor_is_zero_for_a_drained_network():
    floor = 5e-6
    drained = np.full(5, floor)
    assert ph.jain_index(drained) == pytest.approx(1.0)  # eq. (18) calls it fair
    assert ph.jain_above_floor(drained, floor) == 0.0
    mixed = np.array([floor, floor, 105e-6, 205e-6, 5e-6])  # above the floor: 0, 0, 100, 200, 0
    assert ph.jain_above_floor(mixed, floor) == pytest.approx(300**2 / (5 * (100**2 + 200**2)))


def test_episode_figures_alive_share_and_energy_without_transmit(tiny_yaml):
    from multiswipt.envs.core import FleetCore

    core = FleetCore(load_scenario(tiny_yaml))
    p = core.scenario.physics
    # the best-link offload energy: P_i (D + delta_up) / R_up(0)
    up0 = core.world.link_figures(np.zeros(1))[1, 0]
    assert core.alive_j == pytest.approx(
        p.battery_min_j + p.reserve_j + p.terminal_transmit_power_w * 1100.0 / up0
    )
    core.reset_seeded(3)
    for _ in range(p.horizon_slots):
        core.step(np.zeros((core.n_uavs, 2), np.float32))
    per, fleet = core.metrics.clusters(), core.metrics.fleet()
    np.testing.assert_allclose(
        per["energy_total_no_tx_j"], per["energy_total_j"] - per["energy_uav_transmit_j"]
    )
    final = core.world.battery_j[core.world.mask]
    assert fleet["alive_share"] == pytest.approx(np.mean(final > core.alive_j))
    assert fleet["final_jain_above_min"] == pytest.approx(
        float(ph.jain_above_floor(final, p.battery_min_j))
    )


def test_metrics_record_nothing_gives_zeros():
    assert EpisodeMetrics(2, 5e-6, 2e-5).fleet()["alive_share"] == 0.0


@pytest.mark.parametrize(
    "sets,fragment",
    [
        (
            ["train.steps=5"],
            "5 env steps x 2 UAVs sharing one learner = 10 transitions, below "
            "agent.hyperparameters.learning_starts = 20",
        ),
        (
            ["agent.sharing=independent", "train.steps=15"],
            "15 env steps x one UAV per learner = 15 transitions",
        ),
        (
            ["agent.algorithm=ppo", "agent.hyperparameters={n_steps: 64}", "train.steps=20"],
            "fill no PPO rollout of agent.hyperparameters.n_steps = 64",
        ),
    ],
)
def test_budgets_without_a_gradient_step_are_refused(tiny_yaml, sets, fragment):
    sc = load_scenario(tiny_yaml, sets)
    with pytest.raises(UserError, match="no gradient step would be taken") as err:
        plan_run(sc)
    assert fragment in str(err.value)


def test_smallest_budget_that_learns_is_accepted(tiny_yaml):
    # 2 UAVs share one learner: 10 steps (two episodes of 5) give 20 = learning_starts transitions
    sc = load_scenario(tiny_yaml, ["train.steps=10"])
    assert plan_run(sc).streams == 2


def test_cli_refuses_a_budget_that_never_learns(tiny_yaml, tmp_path):
    proc = multiswipt("run", tiny_yaml, "--out", tmp_path, "--set", "train.steps=5")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert (
        len(lines) == 1
        and "learning_starts" in lines[0]
        and "set train.steps to at least 10" in lines[0]
    )
    assert not any(tmp_path.iterdir())  # refused before any run folder was made


def test_paper_reset_trains_on_one_episode(tiny_yaml):
    from multiswipt.network import build_network
    from multiswipt.orchestration.jobs import Job
    from multiswipt.orchestration.run.training import Trainer

    sc = load_scenario(tiny_yaml, ["train.reset_seed=4", "train.steps=15", "train.eval_interval=0"])
    trainer = Trainer(sc, build_network(sc), Job("fleet", None, 0))
    keys = []
    for _ in range(3):
        trainer._episode()
        keys.append(trainer.env.core.world.episode_key)
        trainer.result.episodes += 1
    assert keys[0] == keys[1] == keys[2]
    fresh = Trainer(load_scenario(tiny_yaml), build_network(sc), Job("fleet", None, 0))
    fresh._episode()
    fresh.result.episodes += 1
    fresh._episode()
    assert fresh.env.core.world.episode_key != keys[0]


@pytest.fixture(scope="module")
def paper_run(tiny_yaml, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs_paper")
    proc = multiswipt(
        "run",
        tiny_yaml,
        "--out",
        out,
        "--set",
        "train.reset_seed=4",
        "--set",
        "train.steps=20",
        "--no-plots",
        check=True,
    )
    assert (
        "held-out evaluation" in proc.stdout
        and "training episode (train.reset_seed)" in proc.stdout
    )
    return next(out.iterdir())


def test_run_reports_the_training_episode_apart(paper_run):
    m = json.loads((paper_run / "metrics.json").read_text())
    assert m["eval_training_seed"]["seeds"] == [4]
    assert m["eval"]["seeds"] == [10000, 10001]
    assert set(m["eval_training_seed"]["baselines"]) == {"random", "hover"}
    for key in ("jain_above_min", "final_jain_above_min", "alive_share", "energy_total_no_tx_j"):
        assert key in m["eval"]["policy"]["fleet"]


def test_evaluate_paper_prints_our_row_beside_fig8(paper_run):
    proc = multiswipt("evaluate", paper_run, "--paper", "--episodes", "2", check=True)
    assert "Fig. 8 row 'sac_sk'" in proc.stdout and "615.86" in proc.stdout
    out = sorted((paper_run / "evaluations").iterdir())[-1]
    with open(out / "paper.csv") as f:
        rows = list(csv.DictReader(f))
    by = {r["figure"]: r for r in rows}
    assert float(by["mean terminal energy, final"]["paper"]) == PAPER_FIG8["sac_sk"]["energy_uj"]
    assert float(by["total energy E_total over the episode"]["paper"]) == 3821.03
    assert by["Jain over energy above E_min, final"]["paper"] == ""
    ev = json.loads((out / "evaluation.json").read_text())
    fleet = ev["policy"]["fleet"]
    held = [k for k in rows[0] if k.startswith("ours, held-out")][0]
    train = [k for k in rows[0] if k.startswith("ours, training episode (seed 4)")][0]
    # energies are per UAV (two UAVs here)
    assert float(by["propulsion energy alone"][held]) == pytest.approx(fleet["energy_move_j"] / 2)
    assert float(by["Jain fairness, time mean"][held]) == pytest.approx(fleet["jain"])
    assert by["Jain fairness, final"][train] != ""
