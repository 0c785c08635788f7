"""A study report's rows of other libraries' learners (``references``): read from their
result.json files, set beside the study's configurations with triage, and never compared where
the layout or the evaluation seeds differ."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from multiswipt.config import scenario_from_dict
from multiswipt.orchestration.experiments.report.references import (
    env_of,
    load_references,
    references_section,
)

SEEDS = [10000, 10001, 10002]
GRID = {"name": "grid", "eval": {"seeds": SEEDS}, "action": {"mode": "velocity"}}
ENV = env_of(scenario_from_dict(GRID))


def _result(folder, algorithm, seed, ret, battery, scenario="grid", seeds=SEEDS, env=ENV):
    path = folder / algorithm / f"s{seed}" / "result.json"
    path.parent.mkdir(parents=True)
    path.write_text(
        json.dumps(
            {
                "algorithm": algorithm,
                "seed": seed,
                "scenario": scenario,
                "eval_seeds": seeds,
                "env_steps": 600,
                "s_per_env_step": 0.02,
                "fleet": {"return": ret, "mean_energy_uj": battery},
                "env": env,
            }
        )
    )


def _study(tmp_path):
    cell = SimpleNamespace(scenario="grid", spec=scenario_from_dict(GRID))
    study = SimpleNamespace(
        scenarios={"grid": None}, spec=SimpleNamespace(algorithms=["ours"]), cells=[cell]
    )
    rows = [
        {
            "scenario": "grid",
            "algorithm": "ours",
            "status": "done",
            "train_steps": 600,
            "train_wall_s": 60.0,
            "return": r,
            "mean_energy_uj": b,
        }
        for r, b in ((100.0, 10.0), (110.0, 12.0), (120.0, 14.0))
    ]
    summary = [
        {"scenario": "grid", "algorithm": "triage", "figure": f, "mean": m, "kind": "heuristic"}
        for f, m in (("return", 150.0), ("mean_energy_uj", 20.0))
    ] + [
        {"scenario": "grid", "algorithm": "oracle", "figure": f, "mean": m, "kind": "heuristic"}
        for f, m in (("return", 200.0), ("mean_energy_uj", 25.0))
    ]
    return study, rows, summary


def test_reference_rows_stand_beside_ours_with_intervals_and_the_leader_named(tmp_path):
    folder = tmp_path / "bm"
    for seed, ret in enumerate((130.0, 140.0, 150.0)):
        _result(folder, "mappo", seed, ret, 15.0 + seed)
    _result(folder, "masac", 0, 90.0, 9.0, seeds=[1, 2, 3])  # other evaluation seeds
    pointing = env_of(
        scenario_from_dict({**GRID, "action": {"mode": "velocity", "snap": "terminal"}})
    )
    _result(folder, "ippo", 0, 95.0, 9.0, env=pointing)  # another env: actions that point
    refs = load_references([folder])
    assert len(refs) == 5
    study, rows, summary = _study(tmp_path)
    text = "\n".join(references_section(study, rows, summary, refs))
    # ours: mean 110 +- t(0.975, 2) * 10 / sqrt(3) = 24.8; 600 steps in 60 s: 0.1000 s per step
    assert (
        "| grid | ours | 3 | 600 | 110.0 ± 24.8 | -40.0 | 12.0 ± 5.0 | -8.0 | 55.0 % | 0.1000 |"
        in text
    )
    assert (
        "| grid | BenchMARL MAPPO | 3 | 600 | 140.0 ± 24.8 | -10.0 | 16.0 ± 2.5 | -4.0 | 70.0 % "
        "| 0.0200 |" in text
    )
    assert "**the reference learner is ahead of every configuration of ours**" in text
    assert "Not compared: " in text and "masac on grid (other evaluation seeds)" in text
    assert "ippo on grid (another env: action.snap differ)" in text
    assert "MASAC" not in text and "IPPO" not in text


def test_a_damaged_result_is_named_not_read(tmp_path):
    folder = tmp_path / "bm"
    (folder / "mappo" / "s0").mkdir(parents=True)
    (folder / "mappo" / "s0" / "result.json").write_text("{")
    refs = load_references([folder])
    study, rows, summary = _study(tmp_path)
    text = "\n".join(references_section(study, rows, summary, refs))
    assert "Not read:" in text and "result.json: not a reference result" in text


def test_a_reference_folder_takes_cells_of_one_scenario_only(tmp_path) -> None:
    import importlib.util
    from pathlib import Path

    script_path = Path(__file__).resolve().parents[1] / "benchmarks" / "benchmarl_reference.py"
    spec = importlib.util.spec_from_file_location("benchmarl_reference", script_path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    _result(tmp_path, "mappo", 0, 1.0, 2.0)
    done = tmp_path / "mappo" / "s0" / "result.json"
    done.write_text(json.dumps({**json.loads(done.read_text()), "scenario_sha256": "a" * 64}))
    script.check_folder(tmp_path, "a" * 64)  # the same scenario: more cells may join
    with pytest.raises(SystemExit, match="made with another scenario") as err:
        script.check_folder(tmp_path, "b" * 64)  # masac on another env: refused
    assert str(err.value).startswith(f"{done}: ")
