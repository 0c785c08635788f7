"""Seeds trained as one batched learner give the numbers of their lone runs (docs/AGENTS.md:
batched members match lone learners to 1e-5), through the same episode loop."""

from __future__ import annotations

import csv

import pytest

from multiswipt.config import load_scenario
from multiswipt.orchestration.run.runner import start_run
from multiswipt.orchestration.run.seed_batch import batchable, run_seed_batch

pytestmark = pytest.mark.slow


def _returns(run_dir) -> list[float]:
    with open(run_dir / "curves.csv") as f:
        return [float(r["return"]) for r in csv.DictReader(f) if r["cluster"] == "fleet"]


@pytest.mark.parametrize(
    "sharing,extra",
    [
        ("shared", []),
        ("independent", []),
        # each seed's own demonstrations on its rows of the batch, cloned 20 steps first
        (
            "independent",
            [
                "agent.hyperparameters.demonstrations=triage",
                "agent.hyperparameters.demo_episodes=2",
                "agent.hyperparameters.window=1",
                "agent.hyperparameters.demo_pretrain=20",
            ],
        ),
    ],
)
def test_a_seed_batch_equals_its_seeds_run_alone(tiny_yaml, tmp_path, sharing, extra) -> None:
    sets = ["train.steps=60", "train.eval_interval=0", f"agent.sharing={sharing}", *extra]
    scenarios = [load_scenario(tiny_yaml, [*sets, f"train.seed={s}"]) for s in (3, 4)]
    assert batchable(scenarios)
    batch = run_seed_batch(scenarios, tmp_path / "batch", plots=False)
    lone = [start_run(sc, tmp_path / "lone", quiet=True, plots=False) for sc in scenarios]
    for b, one in zip(batch, lone, strict=True):
        assert b.status == one.status == "done"
        assert _returns(b.run_dir) == pytest.approx(_returns(one.run_dir), rel=1e-5, abs=1e-6)
        fleet_b = b.metrics["eval"]["policy"]["fleet"]
        fleet_one = one.metrics["eval"]["policy"]["fleet"]
        assert fleet_b["return"] == pytest.approx(fleet_one["return"], rel=1e-5)
        assert fleet_b["mean_energy_uj"] == pytest.approx(fleet_one["mean_energy_uj"], rel=1e-5)
    # the seeds differ: the test compares two different trainings, not one twice
    assert _returns(batch[0].run_dir) != _returns(batch[1].run_dir)
    # the cloning, minutes inside one update at real sizes, ends with a line in each seed's log
    cloned = "cloning the demonstrations, 20/20 steps (100 %)"
    for run in [*batch, *lone]:
        assert (cloned in (run.run_dir / "run.log").read_text()) == bool(extra), run.run_dir


def test_a_stopped_batch_resumes_as_the_batch_it_was(tiny_yaml, tmp_path) -> None:
    from multiswipt.orchestration.run.seed_batch import checkpoint_episodes, resume_seed_batch
    from multiswipt.orchestration.stop import STOP

    sets = ["train.steps=60", "train.eval_interval=30", "train.checkpoint_interval=0"]
    scenarios = [load_scenario(tiny_yaml, [*sets, f"train.seed={s}"]) for s in (3, 4)]
    whole = run_seed_batch(scenarios, tmp_path / "whole", plots=False)

    def stop_at_step_25(job: str, steps: int, total: int, ret: float) -> None:
        if steps == 25:
            STOP.signum = 2  # as SIGINT does: the episode under way ends and checkpoints

    try:
        stopped = run_seed_batch(
            scenarios, tmp_path / "parts", plots=False, progress=stop_at_step_25
        )
    finally:
        STOP.clear()
    assert [o.status for o in stopped] == ["interrupted", "interrupted"]
    runs = [o.run_dir for o in stopped]
    # the signal came during the fifth episode's bookkeeping: both seeds stop after the sixth
    assert [checkpoint_episodes(d) for d in runs] == [6, 6]
    resumed = resume_seed_batch(runs, plots=False)
    for w, r, run in zip(whole, resumed, runs, strict=True):
        assert r.status == "done" and r.run_dir == run
        # joined again, the seeds trained on as the unstopped batch did: the same numbers
        assert _returns(r.run_dir) == _returns(w.run_dir)
        assert r.metrics["eval"]["policy"]["fleet"] == w.metrics["eval"]["policy"]["fleet"]
        assert "resumed in a batch of 2 seeds" in (r.run_dir / "run.log").read_text()


def test_a_scale_point_stopped_mid_batch_resumes_as_its_batch(tiny_yaml, tmp_path) -> None:
    from multiswipt.orchestration.experiments.scale import point_scenario, scale_seeds
    from multiswipt.orchestration.stop import STOP

    base = load_scenario(tiny_yaml, ["train.steps=60", "train.eval_interval=0"])
    points = [point_scenario(base, 2, s) for s in (0, 1)]
    whole = scale_seeds(points, str(tmp_path / "whole"))

    def stop_soon(job: str, steps: int, total: int, ret: float) -> None:
        if steps == 20:
            STOP.signum = 15

    try:
        run_seed_batch(points, tmp_path / "points", plots=False, progress=stop_soon)
    finally:
        STOP.clear()
    stopped = sorted(p.name for p in (tmp_path / "points").iterdir())
    rows = scale_seeds(points, str(tmp_path / "points"))  # what scale --resume does for a count
    assert sorted(r["run"] for r in rows) == stopped  # in the stopped folders, not new ones
    for w, r in zip(whole, rows, strict=True):
        assert r["status"] == "done"
        assert r["fleet_return"] == w["fleet_return"]
        assert r["fleet_mean_energy_uj"] == w["fleet_mean_energy_uj"]
