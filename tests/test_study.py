"""``multiswipt study`` end to end on a tiny grid (2 scenarios x 2 algorithms x 2 seeds): the
report's files, its intervals against a direct computation, resume after a signal (no finished
cell trained again, the interrupted one continued from its checkpoint), ``--only`` and bad input."""

from __future__ import annotations

import json
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from tests.helpers import cli, multiswipt, popen

pytestmark = pytest.mark.slow  # studies trained end to end

TINY = """\
name: {name}
seed: 1
physics: {{horizon_slots: 5}}
layout: {{kind: poisson, area_m: [-15, -15, 15, 15], n_terminals: 8, min_spacing_m: 3.0,
         seed: {seed}}}
fleet: {{n_uavs: 2}}
observation: {{mode: rich}}
train: {{reset_seed: 0}}
eval: {{episodes: 2, baselines: [random, hover, triage, oracle], oracle: {{beam_width: 2}}}}
"""

STUDY = """\
name: tiny_study
scenarios: [tiny_a.yaml, tiny_b.yaml]
algorithms: [sac_sk, sac]
variants:
  sac_sk: {algorithm: sac_sk, hyperparameters: {actor_sru_hidden: 8, actor_kan: [8],
           critic_sru_hidden: 8, critic_kan: [8], batch_size: 16, learning_starts: 20}}
  sac: {algorithm: sac, hyperparameters: {actor_hidden: [8], critic_hidden: [8], batch_size: 16,
        learning_starts: 20}}
seeds: 2
train: {steps: 300, checkpoint_interval: 50}
"""

CELLS = [f"{s}/{a}/s{k}" for s in ("tiny_a", "tiny_b") for a in ("sac_sk", "sac") for k in (0, 1)]


def _run_folder(out: Path, key: str) -> Path:
    (run,) = [d for d in (out / "cells" / key).iterdir() if d.is_dir()]
    return run


def _stamps(out: Path) -> dict[str, tuple[str, float]]:
    """Each finished cell's run folder and the time its metrics were written."""
    got = {}
    for key in CELLS:
        root = out / "cells" / key
        runs = [d for d in root.iterdir() if d.is_dir()] if root.is_dir() else []
        if runs and json.loads((runs[0] / "run.json").read_text())["status"] == "done":
            got[key] = (runs[0].name, (runs[0] / "metrics.json").stat().st_mtime)
    return got


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> dict:
    """The study stopped by SIGINT while its third configuration (tiny_a/sac, its two seeds
    trained together as one batch; configurations train algorithm by algorithm, so sac_sk on
    both layouts comes first) trains, then continued to the end."""
    where = tmp_path_factory.mktemp("study")
    (where / "tiny_a.yaml").write_text(TINY.format(name="tiny_a", seed=2))
    (where / "tiny_b.yaml").write_text(TINY.format(name="tiny_b", seed=3))
    (where / "study.yaml").write_text(STUDY)
    out = where / "out"
    proc = popen("study", where / "study.yaml", "--out", out)
    second = out / "cells" / "tiny_a" / "sac" / "s1"
    deadline = time.time() + 90
    while time.time() < deadline and proc.poll() is None:
        if list(second.glob("*/checkpoints/fleet")):
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, first_err = proc.communicate(timeout=60)
    stopped = _stamps(out)
    interrupted_run = next(second.iterdir()).name
    second_run = multiswipt("study", where / "study.yaml", "--out", out, check=True, timeout=120)
    return {
        "where": where,
        "out": out,
        "first_code": proc.returncode,
        "first_err": first_err,
        "stopped": stopped,
        "interrupted_run": interrupted_run,
        "resumed": second_run,
    }


def test_a_stopped_study_resumes_without_training_a_finished_cell_again(study):
    out = study["out"]
    assert study["first_code"] == 130, study["first_err"]
    assert "continue with: multiswipt study" in study["first_err"]
    first = {f"{s}/sac_sk/s{k}" for s in ("tiny_a", "tiny_b") for k in (0, 1)}
    assert first <= set(study["stopped"])
    assert not {"tiny_a/sac/s0", "tiny_a/sac/s1"} & set(study["stopped"])
    err = study["resumed"].stderr
    assert f"4 of {len(CELLS)} cells to train" in err
    assert not any(f"running {key}" in err for key in first)
    now = _stamps(out)
    assert set(now) == set(CELLS)
    for key, stamp in study["stopped"].items():
        assert now[key] == stamp, f"{key} was trained again"
    # The interrupted cells went on in their own run folders, from their checkpoints.
    run = _run_folder(out, "tiny_a/sac/s1")
    assert run.name == study["interrupted_run"]
    assert "resume: tiny_a" in (run / "run.log").read_text()
    assert re.search(r"\[8/8\] .*ETA", err)


def test_report_files_and_every_cell_done(study):
    out = study["out"]
    for name in (
        "report.md",
        "cells.csv",
        "summary.csv",
        "study.json",
        "study.yaml",
        "baselines/tiny_a.json",
        "plots/learning_tiny_a.png",
        "plots/fig8_tiny_b.png",
    ):
        assert (out / name).stat().st_size > 0, name
    from multiswipt.orchestration.run.folder import read_csv

    cells = read_csv(out / "cells.csv")
    assert sorted(f"{r['scenario']}/{r['algorithm']}/s{r['seed']}" for r in cells) == sorted(CELLS)
    assert {r["status"] for r in cells} == {"done"}
    for col in (
        "final_energy_uj",
        "mean_energy_uj",
        "final_jain",
        "jain",
        "alive_share",
        "energy_total_no_tx_j",
        "train_episode_final_energy_uj",
    ):
        assert all(r[col] != "" for r in cells), col
    report = (out / "report.md").read_text()
    assert "multiswipt study" in report and "code version" in report
    assert "cells: 8 of 8 done" in report
    assert report.count("### ") >= 7 + 2  # seven claims, two layouts
    # no paper layout here: plain figure tables, without the paper's columns
    assert "## Figures" in report and "## Fig. 8 figures" not in report
    assert "paper energy" not in report and "| algorithm | budget | n | return |" in report
    # the paper's condition (the training episode) leads, the held-out seeds follow
    assert report.index("**training episode (the paper's condition)**") < report.index(
        "**held-out evaluation seeds (generalisation)**"
    )
    assert "| *triage* (heuristic) |" in report or "triage" not in report


def test_summary_intervals_equal_a_direct_t_interval(study):
    from multiswipt.orchestration.run.folder import read_csv

    cells = read_csv(study["out"] / "cells.csv")
    summary = {
        (r["scenario"], r["algorithm"], r["figure"]): r
        for r in read_csv(study["out"] / "summary.csv")
    }
    # No interval is clipped to its figure's range: a Jain index's may reach below 0.
    for key in (
        ("tiny_a", "sac", "return"),
        ("tiny_b", "sac_sk", "energy_total_j"),
        ("tiny_a", "sac_sk", "final_jain"),
    ):
        v = np.array(
            [float(r[key[2]]) for r in cells if (r["scenario"], r["algorithm"]) == key[:2]]
        )
        half = stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / np.sqrt(v.size)
        row = summary[key]
        assert int(row["n"]) == 2
        np.testing.assert_allclose(
            [float(row["mean"]), float(row["ci95_low"]), float(row["ci95_high"])],
            [v.mean(), v.mean() - half, v.mean() + half],
            rtol=1e-9,
        )
    assert summary[("tiny_a", "hover", "return")]["kind"] == "heuristic"


def test_claim_interval_equals_a_direct_paired_t_interval(study):
    from multiswipt.orchestration.run.folder import read_csv

    cells = read_csv(study["out"] / "cells.csv")

    def values(alg: str, figure: str) -> np.ndarray:
        rows = sorted(
            (r for r in cells if r["scenario"] == "tiny_a" and r["algorithm"] == alg),
            key=lambda r: int(r["seed"]),
        )
        return np.array([float(r[figure]) for r in rows])

    text = (study["out"] / "report.md").read_text()
    best = text[text.index("### 6. ") : text.index("### 7. ")]  # SAC-SK the best (return)
    held_out = best[best.index("**held-out evaluation seeds") :]
    for figure, prefix in (("return", "train_episode_"), ("return", "")):
        # two learners: Welch's interval (their seeds share no randomness)
        a, b = values("sac_sk", prefix + figure), values("sac", prefix + figure)
        va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
        df = (va + vb) ** 2 / (va**2 / (a.size - 1) + vb**2 / (b.size - 1))
        d = a.mean() - b.mean()
        half = stats.t.ppf(0.975, df) * np.sqrt(va + vb)
        lo, hi = d - half, d + half
        where = held_out if not prefix else best
        line = next(
            x for x in where.splitlines() if x.startswith("| tiny_a | sac_sk vs sac | return |")
        )
        assert f"{d:+.1f} [{lo:+.1f}, {hi:+.1f}], n=2+2 Welch" in line
        columns = [c.strip() for c in line.strip("|").split("|")]
        p_holm, verdict = float(columns[7]), columns[8]  # Holm over the claim's two layouts
        raw = "supported" if lo > 0 else "contradicted" if hi < 0 else "not resolved"
        assert verdict.startswith(raw if p_holm < 0.05 else "not resolved at this budget")
    # the paper's condition and the held-out seeds are judged apart
    assert "claims.csv" in text and (study["out"] / "claims.csv").exists()


def test_only_remakes_the_chosen_cell_and_report_only_trains_nothing(study):
    where, out = study["where"], study["out"]
    before = _stamps(out)
    res = multiswipt(
        "study",
        where / "study.yaml",
        "--out",
        out,
        "--only",
        "scenario=tiny_b,algorithm=sac,seed=1",
        check=True,
    )
    assert f"1 of {len(CELLS)} cells to train" in res.stderr
    after = _stamps(out)
    assert after["tiny_b/sac/s1"] != before["tiny_b/sac/s1"]
    assert {k: v for k, v in after.items() if k != "tiny_b/sac/s1"} == {
        k: v for k, v in before.items() if k != "tiny_b/sac/s1"
    }
    res = multiswipt("study", where / "study.yaml", "--out", out, "--report-only", check=True)
    assert "cells to train" not in res.stderr and _stamps(out) == after
    assert "report:" in res.stderr


def test_changed_settings_are_refused(study):
    out = study["out"]
    before = {name: (out / name).read_bytes() for name in ("study.json", "study.yaml")}
    res = cli("study", study["where"] / "study.yaml", "--out", out, "--set", "train.steps=400")
    assert res.exit_code == 2
    assert "train.steps" in res.stderr and "other settings" in res.stderr
    assert {name: (out / name).read_bytes() for name in before} == before  # nothing recorded


@pytest.mark.parametrize(
    "text,expect",
    [
        ("algorithms: [sac_sk, sacc]", "algorithms: unknown algorithm 'sacc' (did you mean sac?"),
        ("seeds: 0", "seeds: "),
        ("scenarios: [nowhere]", "scenarios: 'nowhere': no such scenario file or shipped scenario"),
        ("variants: {v: {algorithm: hover}}\nalgorithms: [v]", "variants.v.algorithm: "),
        ("algorithmz: [sac]", "algorithmz: unknown key (did you mean algorithms?)"),
        ('"a\\tb": 1', "s.yaml: 'a\\tb': unknown key"),  # an unprintable key, named escaped
        (
            "report: {return_gap: {hardst: paper_clustered}}",
            "report.return_gap.hardst: unknown key (did you mean hardest?)",
        ),
        ("report: {return_gap: {band: [6000, 2000]}}", "report.return_gap.band"),
    ],
)
def test_bad_study_files_get_one_line(tmp_path, text, expect):
    base = {"scenarios": "scenarios: [paper_uniform]", "algorithms": "algorithms: [sac]"}
    keys = {line.split(":")[0] for line in text.splitlines()}  # the base keys the text replaces
    lines = [v for k, v in base.items() if k not in keys] + [text]
    (tmp_path / "s.yaml").write_text("\n".join(lines) + "\n")
    res = cli("study", tmp_path / "s.yaml", "--out", tmp_path / "out")
    assert res.exit_code == 2
    assert res.stderr.count("\n") == 1 and expect in res.stderr, res.stderr


def test_bad_only_gets_one_line(tmp_path):
    (tmp_path / "s.yaml").write_text("scenarios: [paper_uniform]\nalgorithms: [sac]\n")
    for only, expect in (
        ("algo=sac", "--only: 'algo=sac' is not KEY=VALUE"),
        ("algorithm=td3", "--only: algorithm=td3 is not in the study"),
    ):
        res = cli("study", tmp_path / "s.yaml", "--out", tmp_path / "out", "--only", only)
        assert res.exit_code == 2 and expect in res.stderr, res.stderr


def test_the_shipped_studies_load_with_their_grids():
    # load_study builds each configuration's learner
    from multiswipt.orchestration.experiments.spec import load_study

    root = Path(__file__).resolve().parents[1] / "studies"
    paper = load_study(root / "paper_fig8.yaml")
    # the paper's condition: paper_uniform, its five learners, five seeds, its budget and reset
    assert len(paper.cells) == 1 * 5 * 5
    assert paper.spec.algorithms == ["sac_sk", "sac", "td3", "ddpg", "ppo"]
    for c in paper.cells:
        assert c.scenario == "paper_uniform" and c.spec.train.reset_seed == 0
        assert c.spec.agent.algorithm == c.algorithm and c.spec.agent.profile == "cpu"
        assert c.spec.train.steps == 150_000
        assert c.spec.agent.hyperparameters["reward_scale"] == 0.01  # one scale for every learner
    assert sorted({c.seed for c in paper.cells}) == [0, 1, 2, 3, 4]
    # the 500-episode study (the other layouts and the ablations) as it ran
    former = load_study(Path(__file__).resolve().parents[1] / "results/paper_fig8_500ep/study.yaml")
    cell = {(c.scenario, c.algorithm): c.spec for c in former.cells if c.seed == 0}
    assert len(former.cells) == 3 * 8 * 5
    hp = {
        a: cell[("paper_uniform", a)].agent.hyperparameters
        for a in ("sac_sk_w1", "sru_mlp", "kan_only")
    }
    assert (
        hp["sac_sk_w1"]["window"] == 1
        and cell[("paper_uniform", "sac_sk_w1")].agent.algorithm == "sac_sk"
    )
    assert (hp["sru_mlp"]["network"], hp["sru_mlp"]["window"]) == ("sru_mlp", None)
    assert (hp["kan_only"]["network"], hp["kan_only"]["window"]) == ("kan", 1)
    assert {s.train.steps for s in cell.values()} == {15_000}
    large = load_study(root / "large_area.yaml")
    assert len(large.cells) == 4 * 3
    sharing = {c.algorithm: (c.spec.agent.algorithm, c.spec.agent.sharing) for c in large.cells}
    assert sharing["sac_independent"] == ("sac", "independent")
    # The scenario's learning_starts (written for sac_sk) reaches the SAC cells too; an
    # independent member sees one UAV's transitions, so its 500 is the shared 3000's random steps.
    starts = {
        (c.spec.agent.sharing, c.spec.agent.hyperparameters.get("learning_starts"))
        for c in large.cells
    }
    assert starts == {("shared", 3000), ("independent", 500)}


def test_wall_time_and_versions_come_from_the_recorded_invocations():
    from multiswipt.orchestration.experiments.cells import stamp_epoch
    from multiswipt.orchestration.experiments.report.tables import cell_version, study_wall

    cmds = [
        {"version": "v1", "started": "2026-01-01 10:00:00 UTC", "ended": "2026-01-01 10:40:00 UTC"},
        {"version": "v2", "started": "2026-01-01 12:00:00 UTC", "ended": "2026-01-01 12:05:30 UTC"},
        {"version": "v3", "started": "2026-01-01 13:00:00 UTC"},
    ]  # still under way
    # 40 min + 5 min 30 s: the hour and more between the parts is not counted
    assert study_wall(cmds) == (2400.0 + 330.0, 2, 1)
    # Parts side by side (each --only in its own copy of the folder) count their union once:
    # 10:00-10:40 with 10:30-11:00 inside it for ten minutes, and 10:35-10:50 wholly inside both.
    side = [
        {"version": "v1", "started": "2026-01-01 10:00:00 UTC", "ended": "2026-01-01 10:40:00 UTC"},
        {"version": "v1", "started": "2026-01-01 10:35:00 UTC", "ended": "2026-01-01 10:50:00 UTC"},
        {"version": "v1", "started": "2026-01-01 10:30:00 UTC", "ended": "2026-01-01 11:00:00 UTC"},
    ]
    assert study_wall(side) == (3600.0, 3, 0)
    at = stamp_epoch
    assert cell_version(cmds, at("2026-01-01 10:39:59")) == "v1"
    assert cell_version(cmds, at("2026-01-01 12:01:00")) == "v2"
    assert cell_version(cmds, at("2026-01-01 13:00:00")) == "v3"
    assert cell_version(cmds, None) == ""


def test_report_states_the_wall_time_and_the_version_of_each_cell(study):
    from multiswipt.orchestration.experiments.cells import code_version, duration_text, stamp_epoch
    from multiswipt.orchestration.run.folder import read_csv

    out = study["out"]
    cmds = json.loads((out / "study.json").read_text())["commands"]
    # the stopped part, its continuation and the --only one; --report-only records nothing
    assert len(cmds) == 3 and all(c.get("ended") for c in cmds)
    assert [c["cells_done"] for c in cmds] == [len(study["stopped"]), 8 - len(study["stopped"]), 1]
    wall = sum(stamp_epoch(c["ended"]) - stamp_epoch(c["started"]) for c in cmds)
    report = (out / "report.md").read_text()
    assert f"- wall time: {duration_text(wall)} over 3 part(s) (" in report
    assert {r["version"] for r in read_csv(out / "cells.csv")} == {code_version()}


def test_report_sets_the_learners_against_the_best_rule(study):
    from multiswipt.orchestration.run.folder import read_csv

    out = study["out"]
    cells = read_csv(out / "cells.csv")
    rules = {
        r["algorithm"]: float(r["mean"])
        for r in read_csv(out / "summary.csv")
        if (r["scenario"], r["figure"], r["kind"]) == ("tiny_b", "return", "heuristic")
        and r["algorithm"] != "oracle"
    }  # a bound, not a rule anyone could fly
    best = max(rules, key=rules.get)
    above = sum(float(r["return"]) > rules[best] for r in cells if r["scenario"] == "tiny_b")
    report = (out / "report.md").read_text()
    assert "## Learners against the hand-written rules" in report
    line = next(x for x in report.splitlines() if x.startswith("| tiny_b | return | "))
    assert f"| {best} {rules[best]:.1f} |" in line or f"| {best} {rules[best]:.3f} |" in line
    assert line.endswith(f"| {above} of 4 |")


def test_report_reads_every_configuration_against_triage_and_the_oracle(study):
    from multiswipt.orchestration.run.folder import read_csv

    out = study["out"]
    refs = {
        (r["algorithm"], r["figure"]): float(r["mean"])
        for r in read_csv(out / "summary.csv")
        if r["scenario"] == "tiny_a" and r["kind"] == "heuristic"
    }
    ret = [
        float(r["return"])
        for r in read_csv(out / "cells.csv")
        if (r["scenario"], r["algorithm"]) == ("tiny_a", "sac")
    ]
    mean = float(np.mean(ret))
    report = (out / "report.md").read_text()
    assert "## Learners against `triage` and the `oracle`" in report
    line = next(x for x in report.splitlines() if x.startswith("| tiny_a | sac | "))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[3] == f"{mean:.1f}"
    assert cells[4] == f"{100 * mean / refs[('oracle', 'return')]:.1f} %"
    assert cells[5] == f"{mean - refs[('triage', 'return')]:+.1f}"
    assert cells[6] == f"{sum(v > refs[('triage', 'return')] for v in ret)} of {len(ret)}"
    assert refs[("oracle", "return")] >= refs[("triage", "return")]
    assert "| tiny_a | *oracle (knows arrivals)* | - | " in report


def test_a_study_folder_takes_one_process_at_a_time(study):
    from multiswipt.orchestration.run.folder import RunLock

    lock = RunLock(study["out"], file=".lock", what="study folder")
    try:
        proc = multiswipt(
            "study", study["where"] / "study.yaml", "--out", study["out"], "--report-only"
        )
    finally:
        lock.release()
    assert proc.returncode == 2
    assert "another multiswipt process is using this study folder" in proc.stderr
    # The lock goes with its process: the same command goes through once it is released.
    multiswipt(
        "study", study["where"] / "study.yaml", "--out", study["out"], "--report-only", check=True
    )


def test_floor_cells_count_emptied_networks_only():
    from multiswipt.orchestration.experiments.report.tables import floor_cells, floor_seeds

    def row(seed: int, jain: float, alive: float, status: str = "done") -> dict:
        return {
            "scenario": "s",
            "algorithm": "a",
            "status": status,
            "seed": seed,
            "final_jain": jain,
            "alive_share": alive,
        }

    rows = [row(0, 1.0, 0.0), row(1, 1.0, 0.2), row(2, 0.4, 0.0), row(3, 1.0, 0.0, "running")]
    assert floor_cells(rows, "s", "a") == (1, 3)
    assert floor_seeds(rows, "s", "a") == ({0}, 3)


def test_a_batch_logs_its_training_in_each_seeds_run_log(study):
    log = (_run_folder(study["out"], "tiny_b/sac_sk/s1") / "run.log").read_text().splitlines()
    head = next(
        i
        for i, x in enumerate(log)
        if ": run: tiny_b (sac_sk, shared, train.seed 1) in a batch of 2 seeds" in x
    )
    done = next(i for i, x in enumerate(log) if "train: 300/300 steps (100 %)" in x)
    evaluated = next(i for i, x in enumerate(log) if ": resume: tiny_b" in x)
    assert head < done < evaluated


def test_each_ablation_meets_sac_sk_and_the_learner_it_configures():
    from multiswipt.orchestration.experiments.report.claims import ablation_pairs
    from multiswipt.orchestration.experiments.spec import load_study

    root = Path(__file__).resolve().parents[1] / "studies"
    # the 500-episode study, as resolved in its folder, holds the ablations
    shipped = root.parent / "results" / "paper_fig8_500ep" / "study.yaml"
    assert ablation_pairs(load_study(shipped)) == [
        ("sac_sk", "sac_sk_w1"),
        ("sac_sk", "sru_mlp"),
        ("sru_mlp", "sac"),
        ("sac_sk", "kan_only"),
        ("kan_only", "sac"),
    ]
    # large_area's variants only rename sharing settings; it compares them by report.comparisons
    assert ablation_pairs(load_study(root / "large_area.yaml")) == []


def test_the_floor_note_names_the_cells_and_the_ties():
    from multiswipt.orchestration.experiments.report.claim_tables import floor_note
    from multiswipt.orchestration.experiments.report.comparison import Claim, Comparison

    def rows(label: str, alive: list[float]) -> list[dict]:
        return [
            {
                "scenario": "s",
                "algorithm": label,
                "status": "done",
                "seed": k,
                "final_jain": 1.0 if a == 0 else 0.5,
                "alive_share": a,
                "final_energy_uj": 5.0 if a == 0 else 5.0 + 100 * a,
            }
            for k, a in enumerate(alive)
        ]

    cells = rows("a", [0.0, 0.0]) + rows("b", [0.0, 0.0]) + rows("c", [0.2, 0.0])
    energy = Claim(
        "t",
        "r",
        [
            Comparison("s", "a", "b", "final_energy_uj", True, 0.0, None).compute(cells, 1),
            Comparison("s", "c", "b", "final_energy_uj", True, 0.0, None).compute(cells, 1),
        ],
    )
    assert [x.verdict for x in energy.comparisons] == [
        "unranked: both at the floor",
        "not resolved at this budget",
    ]
    (note, _) = floor_note(energy, cells)
    assert "a 2 of 2 on s; b 2 of 2 on s; c 1 of 2 on s" in note
    assert "Both sides of a vs b on s end every seed at the floor: unranked" in note
    assert "c vs b" not in note
    jain = Claim("t", "r", [Comparison("s", "c", "b", "final_jain", True, 0.0, None)])
    (note, _) = floor_note(jain, cells)
    assert "final Jain index is 1.000" in note and "Both sides" not in note
    assert floor_note(jain, rows("c", [0.2]) + rows("b", [0.4])) == []


def test_configurations_whose_seeds_agree_are_named():
    from types import SimpleNamespace

    from multiswipt.orchestration.experiments.report.markdown import (
        _agree_note,
        agreeing_configurations,
    )

    def rows(label: str, returns: list[float]) -> list[dict]:
        return [
            {"scenario": "s", "algorithm": label, "status": "done", "seed": k, "return": v}
            for k, v in enumerate(returns)
        ]

    study = SimpleNamespace(scenarios={"s": None}, spec=SimpleNamespace(algorithms=["a", "b", "c"]))
    cells = (
        rows("a", [101.99, 102.0, 102.04]) + rows("b", [100.0, 100.5, 99.0]) + rows("c", [5.0, 5.0])
    )  # two seeds are too few to say
    assert agreeing_configurations(study, cells) == [("s", "a", 101.99, 102.04)]
    (note, _) = _agree_note(study, cells)
    assert "`a` on s (101.99 to 102.04)" in note and "`b`" not in note


def test_code_version_is_dirty_for_code_and_not_for_results(tmp_path):
    import subprocess

    from multiswipt.orchestration.experiments.cells import code_version

    def git(*args: str) -> None:
        subprocess.run(
            ["git", "-c", "user.name=t", "-c", "user.email=t@t", *args],
            cwd=tmp_path,
            check=True,
            capture_output=True,
        )

    (tmp_path / "results").mkdir()
    (tmp_path / "code.py").write_text("a = 1\n")
    (tmp_path / "results" / "report.md").write_text("old\n")
    git("init", "-q")
    git("add", ".")
    git("commit", "-qm", "one")
    clean = code_version(tmp_path)
    assert "dirty" not in clean
    (tmp_path / "results" / "report.md").write_text("new\n")  # a study writing its results
    assert code_version(tmp_path) == clean
    (tmp_path / "code.py").write_text("a = 2\n")
    assert code_version(tmp_path).split(" ")[0] == clean.split(" ")[0] + "-dirty"


def test_a_variant_trains_on_a_budget_of_its_own(tmp_path):
    from multiswipt.orchestration.experiments.spec import load_study

    path = tmp_path / "s.yaml"
    path.write_text(
        "scenarios: [paper_uniform]\nalgorithms: [sac, td3_short]\nseeds: 1\n"
        "agent: {profile: cpu, hyperparameters: {reward_scale: 0.1}}\n"
        "train: {steps: 9000}\n"
        "variants:\n  td3_short: {algorithm: td3, train: {steps: 6000}}\n"
    )
    cells = {c.algorithm: c.spec for c in load_study(path).cells}
    assert (cells["sac"].train.steps, cells["td3_short"].train.steps) == (9000, 6000)
    assert cells["td3_short"].agent.algorithm == "td3"
    # the study's agent section reaches the variant; the variant's train does not reach its agent
    assert cells["td3_short"].agent.hyperparameters["reward_scale"] == 0.1
    assert "train" not in cells["td3_short"].agent.hyperparameters


def test_claim_rules_ties_bands_and_magnitudes():
    from multiswipt.orchestration.experiments.report.comparison import (
        CONTRADICTED,
        SUPPORTED,
        UNRANKED,
        Claim,
        Comparison,
    )

    def cells(label: str, values: list[float], figure: str = "final_energy_uj") -> list[dict]:
        return [
            {
                "scenario": "s",
                "algorithm": label,
                "status": "done",
                "seed": k,
                figure: v,
                "final_jain": 1.0,
                "alive_share": 0.0 if v == 5.0 else 0.4,
                "version": "v1",
            }
            for k, v in enumerate(values)
        ]

    rows = (
        cells("ppo", [5.0] * 5) + cells("sac", [5.0] * 5) + cells("sac_sk", [105, 95, 110, 90, 100])
    )
    tie = Comparison("s", "sac", "ppo", "final_energy_uj", True, 0.0, 2573.5).compute(rows, 1)
    assert tie.verdict == UNRANKED and tie.ours().startswith("+0.0 %")
    # "PPO is the worst": two learners both at the floor cannot be ranked, strict or not
    assert Claim("worst", "r", [tie], strict=True).verdict == UNRANKED
    assert Claim("other", "r", [tie]).verdict == UNRANKED
    # The relative figure over a side at the floor (5 uJ) is +1900 %; the magnitude is judged on
    # the plain difference: the paper's +199.3 uJ lies above ours (+95 uJ).
    gain = Comparison(
        "s", "sac_sk", "sac", "final_energy_uj", True, 0.0, 47.86, paper_plain=199.33
    ).compute(rows, 1)
    assert gain.verdict == SUPPORTED and round(gain.point) == 1900
    assert gain.plain[0] == pytest.approx(95.0) and gain.b_at_floor == 5
    assert gain.magnitude() == "paper's above ours"
    assert "sac at the floor in 5 of 5 seeds" in gain.plain_text()
    # "About 4000": an interval wholly inside 2000-6000 supports, wholly outside contradicts.
    ret = cells("a", [9000, 9100, 8900, 9050, 8950], "return") + cells("b", [5000] * 5, "return")
    about = Comparison("s", "a", "b", "return", False, 0.0, 4000.0, band=(2000.0, 6000.0))
    assert about.compute(ret, 1).verdict == SUPPORTED
    far = cells("a", [19000, 19100, 18900, 19050, 18950], "return") + cells(
        "b", [5000] * 5, "return"
    )
    assert (
        Comparison("s", "a", "b", "return", False, 0.0, 4000.0, band=(2000.0, 6000.0))
        .compute(far, 1)
        .verdict
        == CONTRADICTED
    )


def test_configurations_train_algorithm_by_algorithm(tmp_path):
    # a study stopped part way has its first algorithms on every layout
    from multiswipt.orchestration.experiments.spec import load_study
    from multiswipt.orchestration.experiments.study import _configurations

    path = tmp_path / "s.yaml"
    path.write_text(
        "scenarios: [paper_uniform, paper_clustered]\nalgorithms: [td3, sac]\nseeds: 2\n"
        "agent: {profile: cpu}\ntrain: {steps: 6000}\n"
    )
    study = load_study(path)
    order = [(g[0].algorithm, g[0].scenario, len(g)) for g in _configurations(study.cells)]
    assert order == [
        ("td3", "paper_uniform", 2),
        ("td3", "paper_clustered", 2),
        ("sac", "paper_uniform", 2),
        ("sac", "paper_clustered", 2),
    ]


def test_eta_counts_a_seed_batch_once_for_the_cells_it_trained():
    from multiswipt.orchestration.experiments.study import StudyProgress

    lines: list[str] = []
    progress = StudyProgress(total=6, done=0, parallel=1, emit=lines.append)
    for k in range(3):  # one configuration's three seeds, trained together in 30 min
        progress.finish(f"a/sac/s{k}", "done", 1800.0, together=3)
    # three cells left at 10 min each (the batch's 30 min over its three cells)
    assert lines[-1].endswith("(ETA 30 min 00 s)"), lines[-1]


def test_a_part_killed_outright_ends_at_the_last_write_of_a_cells_log(tmp_path):
    from multiswipt.orchestration.experiments.report.tables import logged_ends, study_wall

    log = tmp_path / "cells" / "a" / "sac" / "s0" / "run_1" / "run.log"
    log.parent.mkdir(parents=True)
    log.write_text(
        "2026-01-01 10:00:05  run: a\n"
        "2026-01-01 10:50:00  train: 100/200 steps\n"  # the first part's last write (killed)
        "2026-01-01 12:00:10  resumed from its last checkpoint\n"
        "2026-01-01 12:20:00  train: 200/200 steps\n"
    )
    cmds = [
        {"version": "v1", "started": "2026-01-01 10:00:00 UTC"},  # killed: no end recorded
        {"version": "v1", "started": "2026-01-01 12:00:00 UTC"},  # still under way
        {"version": "v1", "started": "2026-01-01 14:00:00 UTC", "ended": "2026-01-01 14:00:30 UTC"},
    ]
    logged_ends(cmds, tmp_path)
    assert [c.get("ended_logged") for c in cmds] == [
        "2026-01-01 10:50:00 UTC",
        "2026-01-01 12:20:00 UTC",
        None,
    ]
    # 50 min + 20 min + 30 s, none of it between the parts
    assert study_wall(cmds) == (3000.0 + 1200.0 + 30.0, 3, 0)
