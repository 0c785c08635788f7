"""The shipped pretrained fleets: packed run folders that evaluate to their shipped figures
exactly and load for flying, with no training."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from tests.helpers import multiswipt

pytestmark = pytest.mark.slow  # an evaluation each, the oracle's planning included

ROOT = Path(__file__).resolve().parents[1]
PRETRAINED = sorted(p for p in (ROOT / "pretrained").iterdir() if (p / "pack.json").is_file())


def test_the_main_jobs_fleet_is_shipped() -> None:
    assert ROOT / "pretrained" / "large_area" in PRETRAINED


@pytest.mark.parametrize("folder", PRETRAINED, ids=lambda p: p.name)
def test_a_pretrained_fleet_reproduces_its_metrics(folder: Path, tmp_path) -> None:
    copy = tmp_path / folder.name  # evaluate writes its folder inside the run: not into the repo
    shutil.copytree(folder, copy, ignore=shutil.ignore_patterns("evaluations"))
    packed = json.loads((copy / "pack.json").read_text())
    assert not any(p.endswith(".buffer.npz") for p in map(str, copy.rglob("*")))
    assert packed["bytes"] < 20e6
    ev = multiswipt("evaluate", copy, timeout=300, check=True)
    # to the bit on a CPU with the vector instructions of the one that made it, else to 1e-9
    assert "the run's metrics.json (same seeds): reproduced " in ev.stdout
    (result,) = copy.glob("evaluations/*/evaluation.json")
    got = json.loads(result.read_text())
    assert got["reproduces_metrics"] is True
    shipped = json.loads((copy / "metrics.json").read_text())["eval"]["policy"]["fleet"]
    ours = got["policy"]["fleet"]["return"]
    assert abs(ours - shipped["return"]) <= 1e-9 * abs(shipped["return"])


def test_the_paper_pack_reproduces_its_training_episode(tmp_path) -> None:
    """pretrained/paper_uniform_sac_sk (seed 0 of results/paper_fig8): `evaluate --paper` flies
    the episode it trained on (train.reset_seed) to the figures its metrics.json holds."""
    folder = ROOT / "pretrained" / "paper_uniform_sac_sk"
    copy = tmp_path / folder.name
    shutil.copytree(folder, copy, ignore=shutil.ignore_patterns("evaluations"))
    multiswipt("evaluate", copy, "--paper", timeout=300, check=True)
    (result,) = copy.glob("evaluations/*/evaluation.json")
    rows = {r["figure"]: r for r in json.loads(result.read_text())["paper"]}
    shipped = json.loads((copy / "metrics.json").read_text())["eval_training_seed"]
    fleet = shipped["policy"]["fleet"]
    column = f"ours, training episode (seed {shipped['seeds'][0]})"
    for figure, key in (
        ("mean terminal energy, final", "final_energy_uj"),
        ("Jain fairness, final", "final_jain"),
    ):
        assert rows[figure][column] == pytest.approx(fleet[key], rel=1e-9, abs=0.0)
    assert "profile: cpu" in (copy / "scenario.yaml").read_text()  # labelled with its profile
