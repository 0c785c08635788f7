"""``run --resume RUN --set train.steps=N``: a finished run continued to a larger budget, into a
new run folder, equals a run trained to N from the start."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.helpers import cli

pytestmark = pytest.mark.slow  # runs trained and continued end to end
FAST = ("--quiet", "--no-plots")


def _run(*args) -> Path:
    res = cli("run", *args, *FAST)
    assert res.exit_code == 0, res.stderr
    return Path(res.stdout.strip().splitlines()[-1])


def test_continued_run_equals_one_trained_to_the_budget(tiny_yaml, tmp_path) -> None:
    direct = _run(tiny_yaml, "--out", tmp_path / "direct")  # 100 steps
    parent = _run(tiny_yaml, "--out", tmp_path / "cont", "--set", "train.steps=50")
    before = {p.name: p.read_bytes() for p in parent.rglob("*") if p.is_file()}
    child = _run("--resume", parent, "--set", "train.steps=100")
    assert child != parent and child.parent == parent.parent
    assert json.loads((child / "run.json").read_text())["parent"] == str(parent)
    after = {p.name: p.read_bytes() for p in parent.rglob("*") if p.is_file()}
    assert after == before, "the parent run was changed"
    for name in (
        "scenario.yaml",
        "metrics.json",
        "curves.csv",
        "losses.csv",
        "evals.csv",
        "clusters.csv",
    ):
        assert (child / name).read_text() == (direct / name).read_text(), name
    assert "continue" in (child / "run.log").read_text()


def test_continue_refuses_other_keys_and_smaller_budgets(tiny_yaml, tmp_path) -> None:
    parent = _run(
        tiny_yaml, "--out", tmp_path, "--set", "train.steps=20", "--set", "train.eval_interval=0"
    )
    for extra, needle in (
        ((), "already complete; to train it further, add --set train.steps=N"),
        (("--set", "train.seed=3"), "only train.steps can change"),
        (("--set", "train.steps=20"), "give a larger budget"),
    ):
        res = cli("run", "--resume", parent, *extra)
        assert res.exit_code == 2 and needle in res.stderr, res.stderr
    assert len(list(tmp_path.iterdir())) == 1, "a refused continuation left a run folder"
