"""Console tables that never cut a number: columns that do not fit the console's width are left
out (the rightmost first, named in the caption) rather than squeezed into ``-1359…``, and the
first column's labels wrap; the labels of what a rule gives a fleet (``rule_help``); and the
summary a run ends with (``summary_table``: the console after ``run``, and ``run.log``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

#: The narrowest the first column of a fitted table gets (its labels wrap within it).
LABEL_MIN_WIDTH = 20


def fitted_table(
    console, title: str, headers: Sequence[str], rows: Sequence[Sequence[str]], keep: int = 2
):
    """A rich ``Table`` of ``rows`` under ``headers`` (the first column left-aligned text that
    wraps, the others right-aligned numbers) as wide as fits ``console``; at least ``keep``
    columns stay."""
    from rich.measure import Measurement
    from rich.table import Table

    n = len(headers)
    # rich measures the wrapping first column at its longest word; it is drawn at least
    # LABEL_MIN_WIDTH wide (or as wide as its longest label, if that is narrower)
    labels = [str(r[0]) for r in rows]
    longest_word = max((len(w) for text in (headers[0], *labels) for w in text.split()), default=0)
    drawn = min(LABEL_MIN_WIDTH, max(map(len, labels), default=0))
    short_by = max(0, drawn - longest_word)
    while True:
        table = Table(title=title)
        for j, h in enumerate(headers[:n]):
            # the first column's text wraps (a long label is never cut); numbers never do
            if j == 0:
                table.add_column(h, overflow="fold", min_width=LABEL_MIN_WIDTH)
            else:
                table.add_column(h, justify="right", no_wrap=True)
        for r in rows:
            table.add_row(*r[:n])
        if n < len(headers):
            table.caption = f"left out at this width: {', '.join(headers[n:])}"
        width = Measurement.get(console, console.options.update_width(10**4), table).minimum
        if width + short_by <= console.width or n <= keep:
            return table
        n -= 1


def rule_help(scenario, choice: dict[str, Any] | None = None) -> str:
    """What a rule gives a learned fleet, said wherever its figures are shown (``""``: none);
    ``choice``: the clusters ``eval.choice`` gave the rule, once it is made (``choice.json``)."""
    a, parts = scenario.action, []
    if a.residual != "none":
        parts.append(f"{a.residual} {'anchor' if a.snap != 'none' else 'residual'}")
    if scenario.observation.mode == "rich" and scenario.observation.triage:
        parts.append("sees triage's target")
    if (hp := scenario.agent.hyperparameters).get("demonstrations") not in (None, "search"):
        parts.append(_in_replay(hp, f"{hp['demonstrations']} episodes"))
    if scenario.eval.choice.rule is not None:
        parts.append(choice_text(scenario.eval.choice.rule, scenario.eval.choice.seeds, choice))
    return ", ".join(parts)


def _in_replay(hp: dict[str, Any], what: str) -> str:
    """``40 rollout episodes in replay, cloned (10000 steps first)``: demonstrations' label."""
    n, first = hp.get("demo_episodes", 20), hp.get("demo_pretrain", 0)
    cloned = f", cloned ({first} steps first)" if first else ""
    return f"{n} {what} in replay{cloned or (', cloned' if hp.get('demo_bc') else '')}"


def teacher_help(scenario) -> str:
    """What a fleet trained on the episodes of decision-time search over a trained policy
    (``demonstrations: search``, expert iteration) learned from, said wherever it is shown
    (``""``: none). No rule is inside it: the search plays its teacher, ``demo_policy``."""
    hp = scenario.agent.hyperparameters
    if hp.get("demonstrations") != "search":
        return ""
    return _in_replay(hp, f"episodes of search over {hp['demo_policy']}")


def choice_text(rule: str, seeds: list[int], choice: dict[str, Any] | None) -> str:
    """Which clusters fly ``rule`` (``eval.choice``), or where it would, before the choice."""
    on = seed_text(seeds)
    if choice is None:
        return f"{rule} in each cluster where the policy is not above it on {on}"
    from multiswipt.orchestration.run.choice import rule_clusters

    ruled = rule_clusters(choice)
    if not ruled:
        return f"{rule} in no cluster (the policy above it in each on {on})"
    if len(ruled) == len(choice["clusters"]):
        return f"{rule} flies every cluster (the policy above it in none on {on})"
    named = f"cluster{'s' * (len(ruled) > 1)} {', '.join(map(str, ruled))}"
    return f"{rule} flies {named} (the policy not above it there on {on})"


def seed_text(seeds: list[int]) -> str:
    """``seeds 0-19``, ``seed 4`` or ``seeds 1, 5, 9``."""
    return f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {_seed_range(seeds)}"


def policy_label(metrics: dict[str, Any]) -> str:
    """``algorithm/sharing``, with ``+ what a rule gives it`` for a fleet a rule helps
    (``rule_help``: ``+ triage residual``, ``+ triage anchor, sees triage's target``,
    ``40 rollout episodes in replay, cloned``)."""
    label = f"{metrics['algorithm']}/{metrics['sharing']}"
    if metrics.get("teacher"):
        label = f"{label} + {metrics['teacher']}"
    if metrics.get("rule_help"):
        return f"{label} + {metrics['rule_help']}"
    if metrics.get("residual"):  # metrics written before rule_help
        return f"{label} + {metrics['residual']} residual"
    return label


def summary_table(
    metrics: dict[str, Any],
    console,
    title: str = "evaluation",
    key: str = "eval",
    timing: dict[str, Any] | None = None,
) -> None:
    """The short summary printed at the end of a run: fleet figures (of ``metrics[key]``) and,
    for the held-out evaluation, the margins over every rule, the share of the upper reference
    (``oracle``) and, from ``timing``, how long the oracle planned."""
    from multiswipt.heuristics import HEURISTIC_LABELS

    ev = metrics.get(key)
    if not ev:
        return
    named = []
    if ev["policy"]["fleet"] is not None:
        named.append((policy_label(metrics), ev["policy"]["fleet"]))
    if ev.get("policy_alone"):  # eval.choice gave the rule a cluster: the policy alone beside it
        named.append((ALONE_LABEL, ev["policy_alone"]["fleet"]))
    named += list((HEURISTIC_LABELS.get(n, n), r["fleet"]) for n, r in ev["baselines"].items())
    rows = [
        (
            name,
            f"{f['return']:.1f}",
            f"{f['mean_energy_uj']:.1f}",
            f"{f['final_energy_uj']:.1f}",
            f"{f['jain']:.3f}",
            f"{f['energy_total_j']:.0f}",
            f"{f['tasks_offloaded']:.0f}",
            f"{f['tasks_dropped']:.0f}",
        )
        for name, f in named
    ]
    console.print(
        fitted_table(
            console,
            f"{title}: {metrics['scenario']} ({metrics['n_uavs']} UAVs, "
            f"{metrics['n_terminals']} terminals, seeds {_seed_range(ev['seeds'])})",
            ("policy", "return", "mean uJ", "final uJ", "Jain", "energy J", "offload", "drop"),
            rows,
        )
    )
    if key != "eval":
        return
    for line in margin_lines(metrics.get("margins") or {}, timing):
        console.print(line)
    for line in alone_lines(metrics):
        console.print(line)


#: How tables name the learned policy flying every cluster, beside a fleet that ``eval.choice``
#: gave the rule some clusters.
ALONE_LABEL = "the learned policy in every cluster"


def alone_lines(metrics: dict[str, Any]) -> list[str]:
    """``eval.choice``'s selection margins and who flies each cluster, and the learned policy in
    every cluster against the rule (``margins_alone``) when the rule flies some of them."""
    from multiswipt.orchestration.run.evaluation import RULE

    lines = []
    choice = metrics.get("choice")
    if choice:
        per = ", ".join(f"c{c['cluster']} {c['margin']:+.1f}" for c in choice["clusters"])
        lines.append(
            f"choice on {seed_text(choice['seeds'])}, policy minus {choice['rule']} return per "
            f"cluster: {per} -> {choice_text(choice['rule'], choice['seeds'], choice)}"
        )
    m = (metrics.get("margins_alone") or {}).get(RULE)
    if m is not None:
        lines.append(
            f"{ALONE_LABEL}, vs {RULE}: return {margin_text(m, 'return')}, mean battery "
            f"{margin_text(m, 'mean_energy_uj', ' uJ')}"
        )
    return lines


def search_lines(metrics: dict[str, Any]) -> list[str]:
    """The learned policy with decision-time search (``evaluate --search``) against every rule,
    labelled as such."""
    found = metrics.get("search")
    if found is None:
        return []
    label = f"{found['label']}, {found['samples']} futures a choice"
    return [
        f"{label}, vs {name}: return {margin_text(m, 'return')}, mean battery "
        f"{margin_text(m, 'mean_energy_uj', ' uJ')}"
        for name, m in metrics["margins_search"].items()
    ]


def margin_lines(margins: dict[str, Any], timing: dict[str, Any] | None = None) -> list[str]:
    """The policy against every rule (the claim is to beat each on both figures), its share of
    the upper reference (``oracle``) and, from ``timing``, how long the oracle planned."""
    from multiswipt.heuristics import HEURISTIC_LABELS
    from multiswipt.orchestration.run.evaluation import BOUND

    lines = []
    for name, m in margins.items():
        if name == BOUND:
            continue
        r, e = m["return"], m["mean_energy_uj"]
        verdict = "beats" if r > 0 and e > 0 else "does not beat"
        # a margin inside its paired 95 % interval of zero is said so: ten seeds decide little
        open_ = [
            f
            for f, k in (("return", "return"), ("battery", "mean_energy_uj"))
            if m.get(f"{k}_ci95") is not None and abs(m[k]) <= m[f"{k}_ci95"]
        ]
        unresolved = f"; {' and '.join(open_)} not resolved at 95 %" if open_ else ""
        lines.append(
            f"vs {name}: return {margin_text(m, 'return')}, mean battery "
            f"{margin_text(m, 'mean_energy_uj', ' uJ')} -> {verdict} {name}{unresolved}"
        )
    if BOUND in margins:
        m = margins[BOUND]
        lines.append(
            f"share of {HEURISTIC_LABELS[BOUND]}: return {_pct(m.get('return_share_pct'))}, "
            f"mean battery {_pct(m.get('mean_energy_uj_share_pct'))}"
        )
    planned = (timing or {}).get("plan_s", {}).get(BOUND)
    if planned:
        lines.append(
            f"{BOUND} planning: {planned['per_episode']:.2f} s per episode, "
            f"{planned['per_uav_episode']:.3f} s per UAV and episode"
        )
    return lines


def margin_text(m: dict[str, Any], key: str, unit: str = "") -> str:
    """``+6.5 +- 1.3 uJ (+1.8 %)``: a margin, its paired 95 % interval when there is one, and
    the margin in percent of the baseline (left out when the baseline is 0)."""
    ci, pct = m.get(f"{key}_ci95"), m.get(f"{key}_pct")
    out = f"{m[key]:+.1f}" + ("" if ci is None else f" +- {ci:.1f}") + unit
    return out if pct is None else f"{out} ({pct:+.1f} %)"


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f} %"


def _seed_range(seeds: list[int]) -> str:
    """``10000-10009`` for consecutive seeds, else the list."""
    if len(seeds) > 1 and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(map(str, seeds))
