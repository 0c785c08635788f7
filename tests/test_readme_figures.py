"""The README's result tables are made from the shipped reports, never typed: each block equals
what its report's CSV files give now."""

from __future__ import annotations

from pathlib import Path

import pytest

from multiswipt.orchestration.experiments.report.readme import BLOCK, refresh

ROOT = Path(__file__).resolve().parents[1]


def test_the_readmes_result_tables_are_the_shipped_reports() -> None:
    text = (ROOT / "README.md").read_text()
    kinds = [m.group("kind") for m in BLOCK.finditer(text)]
    assert {"claims", "summary", "run"} <= set(kinds)
    assert refresh(ROOT / "README.md") == text, (
        "a README table differs from its report: "
        "python -m multiswipt.orchestration.experiments.report.readme README.md"
    )


@pytest.mark.parametrize("kind", ["claims", "summary", "run"])
def test_a_retyped_figure_is_caught(tmp_path, kind) -> None:
    text = (ROOT / "README.md").read_text()
    m = next(b for b in BLOCK.finditer(text) if b.group("kind") == kind)
    body = m.group("body")
    digit = next(i for i, ch in enumerate(body) if ch.isdigit())
    changed = body[:digit] + str((int(body[digit]) + 1) % 10) + body[digit + 1 :]
    readme = tmp_path / "README.md"
    readme.write_text(text.replace(body, changed, 1))
    assert refresh(readme, ROOT) != readme.read_text()


def test_the_claims_block_gives_plain_differences_not_a_division_by_the_floor() -> None:
    """SAC ends every paper_uniform seed at the 5 uJ floor: SAC-SK's +105.8 uJ over it is
    +2116 % of the floor, which the README must not show as the gain."""
    from multiswipt.orchestration.experiments.report.readme import claims_table

    table = claims_table(ROOT / "results" / "paper_fig8_500ep")
    row = next(x for x in table.splitlines() if x.startswith("| SAC-SK retains +47.86 %"))
    assert "paper_uniform: +105.8 [+29.0, +182.6], n=5+5 Welch" in row
    assert "sac at the floor in 5 of 5 seeds" in row and "2116" not in row


def _evaluated_block(text: str):
    """The Quick start's run block: the shipped main job read from its evaluation with
    ``rollout`` beside it (``<!-- run: pretrained/large_area evaluations/rollout ... -->``)."""
    return next(
        b
        for b in BLOCK.finditer(text)
        if b.group("kind") == "run"
        and len(b.group("args").split()) > 1
        and not b.group("args").split()[1].startswith("rules=")
    )


def test_the_quick_start_table_reads_an_evaluation_that_reproduces_the_pack() -> None:
    """The main job's pack was evaluated without ``rollout``; its Quick-start table reads a
    ``multiswipt evaluate --baselines triage,rollout,oracle`` of the same pack, which must say
    it reproduces the pack's metrics.json, and shows the same policy rows as the pack does."""
    import json

    from multiswipt.orchestration.experiments.report.readme import run_table

    m = _evaluated_block((ROOT / "README.md").read_text())
    folder, evaluation = m.group("args").split()[:2]
    got = json.loads((ROOT / folder / evaluation / "evaluation.json").read_text())
    assert got["reproduces_metrics"] is True
    rows = m.group("body").splitlines()
    assert [r.split(" | ")[0] for r in rows[4:7]] == [
        "| triage",
        "| rollout (samples arrivals)",
        "| oracle (knows arrivals)",
    ]
    shipped = run_table(ROOT / folder).splitlines()
    assert rows[2:5] == shipped[2:4] + [next(r for r in shipped if r.startswith("| triage |"))]
    assert rows[-1] == shipped[-1]  # the same margins and shares, read from either file


def test_a_retyped_rollout_figure_is_caught(tmp_path) -> None:
    text = (ROOT / "README.md").read_text()
    body = _evaluated_block(text).group("body")
    row = next(r for r in body.splitlines() if r.startswith("| rollout"))
    digit = next(i for i, ch in enumerate(row) if ch.isdigit())
    changed = row[:digit] + str((int(row[digit]) + 1) % 10) + row[digit + 1 :]
    readme = tmp_path / "README.md"
    readme.write_text(text.replace(row, changed, 1))
    assert refresh(readme, ROOT) != readme.read_text()


def test_an_evaluation_that_does_not_reproduce_its_pack_is_refused(tmp_path) -> None:
    import json
    import shutil

    from multiswipt.orchestration.experiments.report.readme import run_table

    pack = ROOT / "pretrained" / "large_area"
    shutil.copy(pack / "metrics.json", tmp_path / "metrics.json")
    (tmp_path / "ev").mkdir()
    got = json.loads((pack / "evaluations" / "rollout" / "evaluation.json").read_text())
    (tmp_path / "ev" / "evaluation.json").write_text(
        json.dumps({**got, "reproduces_metrics": False})
    )
    with pytest.raises(ValueError, match="does not reproduce"):
        run_table(tmp_path, "ev")
    with pytest.raises(ValueError, match="'rollout' was not evaluated"):
        run_table(pack, rules=["triage", "rollout"])


def test_the_rule_free_table_shows_the_search_beside_the_policy_alone() -> None:
    """The rule-free pack's block reads ``multiswipt evaluate --search 16`` of the pack: the
    policy alone (the pack's own figures), then the policy with search, labelled as such, and
    the searched fleet's margins over ``triage`` and ``rollout`` as the evaluation gives them."""
    import json

    from multiswipt.orchestration.run.tables import margin_text

    text = (ROOT / "README.md").read_text()
    m = next(
        b
        for b in BLOCK.finditer(text)
        if b.group("kind") == "run" and "large_area_rule_free evaluations/search" in b.group("args")
    )
    folder, evaluation = m.group("args").split()[:2]
    got = json.loads((ROOT / folder / evaluation / "evaluation.json").read_text())
    assert got["reproduces_metrics"] is True and got["search"]["samples"] == 16
    rows = m.group("body").splitlines()
    assert rows[3].startswith("| sac_sk + search (samples arrivals), 16 futures a choice | ")
    assert f"| {got['search']['fleet']['return']:.1f} |" in rows[3]
    tri = got["margins_search"]["triage"]
    assert f"With search, over `triage`: return {margin_text(tri, 'return')}" in m.group("body")
