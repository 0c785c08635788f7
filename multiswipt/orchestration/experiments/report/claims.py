"""The paper's headline claims and the study's own comparisons: paired bootstrap verdicts
over training seeds (the rules are in the package docstring)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from multiswipt.orchestration.experiments.report.tables import done_values
from multiswipt.orchestration.run.paper_table import PAPER_FIG8

BOOTSTRAP_SEED = 2025
BOOTSTRAP_RESAMPLES = 10_000
SUPPORTED, CONTRADICTED, OPEN = "supported", "contradicted", "not resolved at this budget"

# -- claims -------------------------------------------------------------------------------------


def paired_bootstrap(
    a: np.ndarray,
    b: np.ndarray,
    relative: bool,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float, float]:
    """Point estimate and 95 % percentile interval of ``mean(a) - mean(b)`` (in percent of
    ``|mean(b)|`` when ``relative``), resampling the paired seeds together."""

    def stat(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        d = x - y
        return 100.0 * d / np.abs(y) if relative else d

    point = float(stat(a.mean(keepdims=True), b.mean(keepdims=True))[0])
    idx = np.random.default_rng(seed).integers(0, a.size, (resamples, a.size))
    with np.errstate(divide="ignore", invalid="ignore"):
        dist = stat(a[idx].mean(axis=1), b[idx].mean(axis=1))
    dist = dist[np.isfinite(dist)]
    if dist.size == 0:
        return point, math.nan, math.nan
    lo, hi = np.percentile(dist, [2.5, 97.5])
    return point, float(lo), float(hi)


@dataclass
class Comparison:
    """``a`` against ``b`` on one scenario and figure, with the claim's threshold."""

    scenario: str
    a: str
    b: str
    figure: str
    relative: bool
    threshold: float
    paper: float | None
    per_uav: bool = False
    n: int = 0
    point: float = math.nan
    low: float = math.nan
    high: float = math.nan
    verdict: str = OPEN
    note: str = ""  # why there is no figure
    tag: str = ""  # what the layout is to the claim ("hardest layout")

    def compute(self, rows: list[dict[str, Any]], n_uavs: int) -> Comparison:
        va, vb = (done_values(rows, self.scenario, x, self.figure) for x in (self.a, self.b))
        seeds = sorted(set(va) & set(vb))
        self.n = len(seeds)
        if self.n < 2:
            missing = [x for x, v in ((self.a, va), (self.b, vb)) if len(v) < 2]
            self.note = (
                f"fewer than 2 finished seeds of {', '.join(missing)}"
                if missing
                else "fewer than 2 paired seeds"
            )
            return self
        scale = 1.0 / n_uavs if self.per_uav else 1.0
        a = np.array([va[s] for s in seeds]) * scale
        b = np.array([vb[s] for s in seeds]) * scale
        self.point, self.low, self.high = paired_bootstrap(a, b, self.relative)
        if self.low > self.threshold:
            self.verdict = SUPPORTED
        elif self.high < self.threshold:
            self.verdict = CONTRADICTED
        return self

    def ours(self) -> str:
        unit = " %" if self.relative else ""
        if not math.isfinite(self.point):
            return f"- ({self.note})"
        if not math.isfinite(self.low):
            return f"{self.point:+.1f}{unit} (no interval)"
        return f"{self.point:+.1f}{unit} [{self.low:+.1f}, {self.high:+.1f}], n={self.n}"

    def paper_text(self) -> str:
        if self.paper is None:
            return "-"
        return f"{self.paper:+.2f}{' %' if self.relative else ''}"

    def paper_inside(self) -> str:
        if self.paper is None or not math.isfinite(self.low):
            return "-"
        return "yes" if self.low <= self.paper <= self.high else "no"


@dataclass
class Claim:
    text: str
    rule: str
    comparisons: list[Comparison] = field(default_factory=list)
    absent: str = ""

    @property
    def verdict(self) -> str:
        if self.absent or not self.comparisons:
            return OPEN
        verdicts = [c.verdict for c in self.comparisons]
        if all(v == SUPPORTED for v in verdicts):
            return SUPPORTED
        if any(v == CONTRADICTED for v in verdicts):
            return CONTRADICTED
        return OPEN


def _paper_rel(a: str, b: str, key: str) -> float:
    return 100.0 * (PAPER_FIG8[a][key] - PAPER_FIG8[b][key]) / abs(PAPER_FIG8[b][key])


#: A claim before its comparisons are computed: its text, its rule, the algorithms (plain
#: names) it needs, and its comparisons.
_ClaimSpec = tuple[str, str, list[str], list[Comparison]]


def _sac_sk_vs_sac_claims(names: list[str]) -> list[_ClaimSpec]:
    """The claims of SAC-SK against SAC on the figures of the paper's Fig. 8."""
    return [
        (
            "SAC-SK retains +47.86 % more mean terminal energy than SAC (final mean battery)",
            "relative difference sac_sk vs sac > 0 on every layout",
            ["sac_sk", "sac"],
            [Comparison(s, "sac_sk", "sac", "final_energy_uj", True, 0.0, 47.86) for s in names],
        ),
        (
            "SAC-SK's Jain fairness is +65.15 % above SAC's (final Jain index)",
            "relative difference sac_sk vs sac > 0 on every layout",
            ["sac_sk", "sac"],
            [Comparison(s, "sac_sk", "sac", "final_jain", True, 0.0, 65.15) for s in names],
        ),
        (
            "SAC-SK uses 109.252 J less energy than SAC (E_total per UAV)",
            "difference sac - sac_sk in J > 0 on every layout",
            ["sac_sk", "sac"],
            [
                Comparison(s, "sac", "sac_sk", "energy_total_j", False, 0.0, 109.252, per_uav=True)
                for s in names
            ],
        ),
    ]


def _ranking_claims(names: list[str], labels: set[str]) -> list[_ClaimSpec]:
    """The claims that rank the learners: the others behind SAC-SK, PPO the worst, SAC-SK the
    best; each compares only the learners of the study."""
    behind = [
        Comparison(s, "sac_sk", b, k, True, 0.0, _paper_rel("sac_sk", b, pk))
        for s in names
        for b in ("td3", "ddpg", "ppo")
        if b in labels
        for k, pk in (("final_energy_uj", "energy_uj"), ("final_jain", "jain"))
    ]
    worst = [
        Comparison(s, a, "ppo", "final_energy_uj", True, 0.0, _paper_rel(a, "ppo", "energy_uj"))
        for s in names
        for a in ("sac_sk", "sac", "td3", "ddpg")
        if a in labels
    ]
    others = [x for x in ("sac", "td3", "ddpg", "ppo") if x in labels]
    best = [Comparison(s, "sac_sk", b, "return", False, 0.0, None) for s in names for b in others]
    return [
        (
            "TD3, DDPG and PPO are behind SAC-SK (final mean energy and Jain)",
            "relative difference sac_sk vs each > 0, both figures, every layout",
            ["sac_sk", "td3", "ddpg", "ppo"],
            behind,
        ),
        (
            "PPO is the worst (final mean energy below every other learner's)",
            "relative difference of each learner vs ppo > 0, every layout",
            ["ppo", "sac_sk"],
            worst,
        ),
        (
            "SAC-SK is the best on all three layouts (average return)",
            "difference of returns sac_sk - each of sac, td3, ddpg, ppo > 0, every layout",
            ["sac_sk", "sac"],
            best,
        ),
    ]


def _return_gaps(names: list[str], rows: list[dict[str, Any]]) -> list[Comparison]:
    """SAC-SK against SAC in return on each layout: > 0 on the hardest one (the lowest SAC-SK
    mean return in ``rows``; the paper's gap there is about 4000), > 10000 on the others."""
    means = {
        s: np.mean(list(done_values(rows, s, "sac_sk", "return").values()) or [np.inf])
        for s in names
    }
    hardest = min(means, key=means.get)
    gaps = []
    for s in names:
        c = Comparison(
            s,
            "sac_sk",
            "sac",
            "return",
            False,
            0.0 if s == hardest else 10_000.0,
            4000.0 if s == hardest else 10_000.0,
        )
        c.tag = "hardest layout" if s == hardest else ""
        gaps.append(c)
    return gaps


def paper_claims(study, rows: list[dict[str, Any]]) -> list[Claim]:
    """The paper's headline claims (docs/STUDIES.md), each over every scenario of the study that
    holds the algorithms it names (by their plain names: ``sac_sk``, ``sac``, ...)."""
    labels = set(study.spec.algorithms)
    names = list(study.scenarios)
    n_uavs = {c.scenario: c.spec.fleet.n_uavs for c in study.cells}

    def claim(text: str, rule: str, needs: list[str], comps: list[Comparison]) -> Claim:
        lacking = [x for x in needs if x not in labels]
        if lacking:
            return Claim(text, rule, [], absent=f"{', '.join(lacking)} not in this study")
        return Claim(text, rule, [c.compute(rows, n_uavs[c.scenario]) for c in comps])

    claims = [
        claim(*spec) for spec in (*_sac_sk_vs_sac_claims(names), *_ranking_claims(names, labels))
    ]
    gap = claim(
        "SAC-SK's return is about 4000 above SAC's on the hardest layout and over 10000 "
        "on the others",
        "difference of returns sac_sk - sac > 0 on the hardest layout "
        "(the lowest SAC-SK mean return here), > 10000 on the others",
        ["sac_sk", "sac"],
        [],
    )
    if not gap.absent:
        gap.comparisons = [c.compute(rows, n_uavs[c.scenario]) for c in _return_gaps(names, rows)]
    claims.append(gap)
    return claims


def ablation_pairs(study) -> list[tuple[str, str]]:
    """Each ablation (a variant with a name of its own, of a learner in the study) against
    SAC-SK, for what the part it lacks adds, and against the learner it configures when that
    is not SAC-SK, for what the part it has brings to that learner."""
    from multiswipt.config import LEARNERS

    labels = study.spec.algorithms
    pairs = []
    for label in labels:
        if label in LEARNERS:
            continue
        base = study.spec.base_algorithm(label)
        if "sac_sk" in labels and base in ("sac_sk", "sac"):
            pairs.append(("sac_sk", label))
        if base != "sac_sk" and base in labels:
            pairs.append((label, base))
    return pairs


def extra_comparisons(study, rows: list[dict[str, Any]]) -> list[Comparison]:
    """The study's ``report.comparisons``, then the ablations' pairs."""
    pairs = list(study.spec.report.comparisons) + ablation_pairs(study)
    n_uavs = {c.scenario: c.spec.fleet.n_uavs for c in study.cells}
    return [
        Comparison(s, a, b, k, rel, 0.0, None).compute(rows, n_uavs[s])
        for a, b in pairs
        for s in study.scenarios
        for k, rel in (("return", False), ("final_energy_uj", True), ("final_jain", True))
    ]
