"""The paper's headline claims and the study's own comparisons: paired t-interval verdicts over
training seeds, on the direction of a difference and, where the paper gives a figure, on its
magnitude (the rules are in the package docstring)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from multiswipt.orchestration.experiments.report.tables import TRAIN_EP, done_values, floor_cells
from multiswipt.orchestration.run.paper_table import PAPER_FIG8

SUPPORTED, CONTRADICTED, OPEN = "supported", "contradicted", "not resolved at this budget"
#: Every paired seed gives exactly the same figure to both sides (both emptied, as a rule).
TIE = "tie"
#: The interval method of every comparison, as the report names it.
INTERVAL_METHOD = "paired t-interval (95 %, n - 1 degrees of freedom)"

# -- claims -------------------------------------------------------------------------------------


def paired_t(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """Point estimate and 95 % paired t-interval of ``mean(a - b)`` over paired seeds."""
    from scipy import stats

    d = a - b
    point = float(d.mean())
    half = float(stats.t.ppf(0.975, d.size - 1) * d.std(ddof=1) / math.sqrt(d.size))
    return point, point - half, point + half


def in_percent_of(plain: tuple[float, float, float], b: np.ndarray) -> tuple[float, float, float]:
    """A plain difference and its interval in percent of ``|mean(b)|`` (held fixed); NaNs when
    that mean is 0."""
    scale = abs(float(b.mean()))
    if scale == 0.0:
        return math.nan, math.nan, math.nan
    return tuple(100.0 * x / scale for x in plain)


@dataclass
class Comparison:
    """``a`` against ``b`` on one scenario and figure, with the claim's threshold (or, for a
    claim of "about x", the ``band`` its difference must lie within)."""

    scenario: str
    a: str
    b: str
    figure: str
    relative: bool
    threshold: float
    paper: float | None
    per_uav: bool = False
    band: tuple[float, float] | None = None
    #: The paper's plain difference (uJ, a Jain index): a relative comparison's magnitude is
    #: judged on it, since a relative figure over a side at the battery floor means nothing.
    paper_plain: float | None = None
    n: int = 0
    point: float = math.nan
    low: float = math.nan
    high: float = math.nan
    #: The plain difference beside a relative one (the relative is not meaningful when the
    #: second side sits at the battery floor).
    plain: tuple[float, float, float] | None = None
    #: Seeds of ``b`` whose batteries all end at the floor E_min.
    b_at_floor: int = 0
    versions: tuple[str, ...] = ()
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
        self.versions = _versions(rows, self.scenario, (self.a, self.b), seeds)
        scale = 1.0 / n_uavs if self.per_uav else 1.0
        a = np.array([va[s] for s in seeds]) * scale
        b = np.array([vb[s] for s in seeds]) * scale
        if np.array_equal(a, b):
            self.point = self.low = self.high = 0.0
            self.verdict = TIE
            return self
        plain = paired_t(a, b)
        self.point, self.low, self.high = in_percent_of(plain, b) if self.relative else plain
        if self.relative:
            self.plain = plain
            if not math.isfinite(self.point):
                self.note = f"{self.b}'s mean is 0"
            prefix = TRAIN_EP if self.figure.startswith(TRAIN_EP) else ""
            energy = self.figure.removeprefix(prefix) == "final_energy_uj"
            self.b_at_floor = floor_cells(rows, self.scenario, self.b, prefix)[0] if energy else 0
        self.verdict = self._judge()
        return self

    def _judge(self) -> str:
        # a relative interval is the plain one over a positive constant: the same direction,
        # and defined where the second side's mean is 0
        low, high = (self.plain[1], self.plain[2]) if self.plain else (self.low, self.high)
        if not math.isfinite(low):
            return OPEN
        if self.band is not None:
            lo, hi = self.band
            if lo <= low and high <= hi:
                return SUPPORTED
            return CONTRADICTED if high < lo or low > hi else OPEN
        if low > self.threshold:
            return SUPPORTED
        return CONTRADICTED if high < self.threshold else OPEN

    def ours(self) -> str:
        unit = " %" if self.relative else ""
        if self.verdict == TIE:
            return f"+0.0{unit} (every seed equal), n={self.n}"
        if not math.isfinite(self.point):
            return f"- ({self.note})" if self.note else "-"
        if not math.isfinite(self.low):
            return f"{self.point:+.1f}{unit} (no interval)"
        return f"{self.point:+.1f}{unit} [{self.low:+.1f}, {self.high:+.1f}], n={self.n}"

    def plain_text(self) -> str:
        """The plain difference of a relative comparison, and why it is shown."""
        if self.plain is None:
            return "-"
        p, lo, hi = self.plain
        d = 1 if max(abs(p), abs(lo), abs(hi)) >= 10 else 3
        text = f"{p:+.{d}f} [{lo:+.{d}f}, {hi:+.{d}f}]"
        if self.b_at_floor:
            text += f" ({self.b} at the floor in {self.b_at_floor} of {self.n} seeds)"
        return text

    def paper_text(self) -> str:
        if self.paper is None:
            return "-"
        text = f"{self.paper:+.2f}{' %' if self.relative else ''}"
        if self.paper_plain is not None:
            text += f" ({self.paper_plain:+.3g})"
        return text

    def magnitude(self) -> str:
        """Whether the paper's own figure lies inside our interval (the plain difference's
        where the paper's is known): the size of the gain, a question apart from its
        direction."""
        if self.paper_plain is not None and self.plain is not None:
            paper, (_, low, high) = self.paper_plain, self.plain
        else:
            paper, low, high = self.paper, self.low, self.high
        if paper is None or not math.isfinite(low):
            return "-"
        if low <= paper <= high:
            return "paper's inside"
        return "paper's above ours" if paper > high else "paper's below ours"


def _versions(
    rows: list[dict[str, Any]], scenario: str, labels: tuple[str, str], seeds: list[int]
) -> tuple[str, ...]:
    """The code versions that finished the cells a comparison pairs."""
    found = {
        r.get("version") or "unknown"
        for r in rows
        if r["scenario"] == scenario
        and r["algorithm"] in labels
        and r["status"] == "done"
        and int(r["seed"]) in seeds
    }
    return tuple(sorted(found))


@dataclass
class Claim:
    text: str
    rule: str
    comparisons: list[Comparison] = field(default_factory=list)
    absent: str = ""
    #: A tie goes against the claim ("the worst" is not the worst when it ties).
    strict: bool = False

    @property
    def verdict(self) -> str:
        if self.absent or not self.comparisons:
            return OPEN
        verdicts = [c.verdict for c in self.comparisons]
        if self.strict:
            verdicts = [CONTRADICTED if v == TIE else v for v in verdicts]
        if all(v == SUPPORTED for v in verdicts):
            return SUPPORTED
        if any(v == CONTRADICTED for v in verdicts):
            return CONTRADICTED
        return OPEN

    @property
    def magnitude(self) -> str:
        """How many comparisons with a paper figure hold it inside their interval."""
        given = [c for c in self.comparisons if c.magnitude() != "-"]
        if not given:
            return ""
        inside = sum(c.magnitude() == "paper's inside" for c in given)
        return f"paper's figure inside our interval in {inside} of {len(given)}"


def _paper_rel(a: str, b: str, key: str) -> float:
    return 100.0 * (PAPER_FIG8[a][key] - PAPER_FIG8[b][key]) / abs(PAPER_FIG8[b][key])


def _paper_diff(a: str, b: str, key: str) -> float:
    return PAPER_FIG8[a][key] - PAPER_FIG8[b][key]


#: A claim before its comparisons are computed: its text, its rule, the algorithms (plain
#: names) it needs, its comparisons, and whether a tie goes against it.
_ClaimSpec = tuple[str, str, list[str], list[Comparison], bool]


def _sac_sk_vs_sac_claims(names: list[str], p: str) -> list[_ClaimSpec]:
    """The claims of SAC-SK against SAC on the figures of the paper's Fig. 8 (``p``: the
    condition's prefix of the figures)."""
    return [
        (
            "SAC-SK retains +47.86 % more mean terminal energy than SAC (final mean battery)",
            "relative difference sac_sk vs sac > 0 on every layout",
            ["sac_sk", "sac"],
            [
                Comparison(
                    s,
                    "sac_sk",
                    "sac",
                    p + "final_energy_uj",
                    True,
                    0.0,
                    47.86,
                    paper_plain=_paper_diff("sac_sk", "sac", "energy_uj"),
                )
                for s in names
            ],
            False,
        ),
        (
            "SAC-SK's Jain fairness is +65.15 % above SAC's (final Jain index, here over the "
            "energy above E_min, so that an emptied network does not score 1.000)",
            "relative difference sac_sk vs sac of the final Jain index above E_min > 0 on every "
            "layout",
            ["sac_sk", "sac"],
            [
                Comparison(
                    s,
                    "sac_sk",
                    "sac",
                    p + "final_jain_above_min",
                    True,
                    0.0,
                    65.15,
                    paper_plain=_paper_diff("sac_sk", "sac", "jain"),
                )
                for s in names
            ],
            False,
        ),
        (
            "SAC-SK uses 109.252 J less energy than SAC (E_total per UAV)",
            "difference sac - sac_sk in J > 0 on every layout",
            ["sac_sk", "sac"],
            [
                Comparison(
                    s, "sac", "sac_sk", p + "energy_total_j", False, 0.0, 109.252, per_uav=True
                )
                for s in names
            ],
            False,
        ),
    ]


def _ranking_claims(names: list[str], labels: set[str], p: str) -> list[_ClaimSpec]:
    """The claims that rank the learners: the others behind SAC-SK, PPO the worst (a tie is
    not the worst), SAC-SK the best; each compares only the learners of the study."""
    behind = [
        Comparison(
            s,
            "sac_sk",
            b,
            p + k,
            True,
            0.0,
            _paper_rel("sac_sk", b, pk),
            paper_plain=_paper_diff("sac_sk", b, pk),
        )
        for s in names
        for b in ("td3", "ddpg", "ppo")
        if b in labels
        for k, pk in (("final_energy_uj", "energy_uj"), ("final_jain_above_min", "jain"))
    ]
    worst = [
        Comparison(
            s,
            a,
            "ppo",
            p + "final_energy_uj",
            True,
            0.0,
            _paper_rel(a, "ppo", "energy_uj"),
            paper_plain=_paper_diff(a, "ppo", "energy_uj"),
        )
        for s in names
        for a in ("sac_sk", "sac", "td3", "ddpg")
        if a in labels
    ]
    others = [x for x in ("sac", "td3", "ddpg", "ppo") if x in labels]
    best = [
        Comparison(s, "sac_sk", b, p + "return", False, 0.0, None) for s in names for b in others
    ]
    return [
        (
            "TD3, DDPG and PPO are behind SAC-SK (final mean energy and Jain)",
            "relative difference sac_sk vs each > 0, final battery and Jain above E_min, every "
            "layout",
            ["sac_sk", "td3", "ddpg", "ppo"],
            behind,
            False,
        ),
        (
            "PPO is the worst (final mean energy below every other learner's)",
            "relative difference of each learner vs ppo > 0, every layout; a tie is against",
            ["ppo", "sac_sk"],
            worst,
            True,
        ),
        (
            "SAC-SK is the best on all three layouts (average return)",
            "difference of returns sac_sk - each of sac, td3, ddpg, ppo > 0, every layout",
            ["sac_sk", "sac"],
            best,
            False,
        ),
    ]


#: "About 4000" on the hardest layout: the difference must lie within half to 1.5 times it.
ABOUT_4000 = (2000.0, 6000.0)


def _return_gaps(names: list[str], rows: list[dict[str, Any]], p: str) -> list[Comparison]:
    """SAC-SK against SAC in return on each layout: about 4000 on the hardest one (the lowest
    SAC-SK mean return in ``rows``), > 10000 on the others."""
    means = {
        s: np.mean(list(done_values(rows, s, "sac_sk", p + "return").values()) or [np.inf])
        for s in names
    }
    hardest = min(means, key=means.get)
    gaps = []
    for s in names:
        band = ABOUT_4000 if s == hardest else None
        paper = 4000.0 if s == hardest else 10_000.0
        c = Comparison(s, "sac_sk", "sac", p + "return", False, 10_000.0, paper, band=band)
        c.tag = "hardest layout" if s == hardest else ""
        gaps.append(c)
    return gaps


def paper_claims(study, rows: list[dict[str, Any]], prefix: str = "") -> list[Claim]:
    """The paper's headline claims (docs/STUDIES.md) on the figures of one condition (``prefix``
    ``train_episode_``: the training episode, the paper's; ``""``: the held-out seeds), each
    over every scenario of the study that holds the algorithms it names (by their plain names:
    ``sac_sk``, ``sac``, ...)."""
    labels = set(study.spec.algorithms)
    names = list(study.scenarios)
    n_uavs = {c.scenario: c.spec.fleet.n_uavs for c in study.cells}

    def claim(text: str, rule: str, needs: list[str], comps: list[Comparison], strict: bool):
        lacking = [x for x in needs if x not in labels]
        if lacking:
            return Claim(text, rule, [], absent=f"{', '.join(lacking)} not in this study")
        done = [c.compute(rows, n_uavs[c.scenario]) for c in comps]
        return Claim(text, rule, done, strict=strict)

    specs = (*_sac_sk_vs_sac_claims(names, prefix), *_ranking_claims(names, labels, prefix))
    claims = [claim(*spec) for spec in specs]
    claims.append(
        claim(
            "SAC-SK's return is about 4000 above SAC's on the hardest layout and over 10000 "
            "on the others",
            f"difference of returns sac_sk - sac within {ABOUT_4000[0]:.0f} to "
            f"{ABOUT_4000[1]:.0f} on the hardest layout (the lowest SAC-SK mean return here), "
            "> 10000 on the others",
            ["sac_sk", "sac"],
            _return_gaps(names, rows, prefix) if "sac_sk" in labels else [],
            False,
        )
    )
    return claims


def claim_pairs(claims: list[Claim]) -> list[tuple[str, str]]:
    """The pairs the claims compare, each once whichever way round, in order."""
    out: dict[frozenset, tuple[str, str]] = {}
    for claim in claims:
        for c in claim.comparisons:
            out.setdefault(frozenset((c.a, c.b)), (c.a, c.b))
    return list(out.values())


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


def extra_comparisons(study, rows: list[dict[str, Any]], prefix: str = "") -> list[Comparison]:
    """The study's ``report.comparisons``, then the ablations' pairs, on one condition's
    figures."""
    pairs = list(study.spec.report.comparisons) + ablation_pairs(study)
    n_uavs = {c.scenario: c.spec.fleet.n_uavs for c in study.cells}
    figures = (("return", False), ("final_energy_uj", True), ("final_jain_above_min", True))
    return [
        Comparison(s, a, b, prefix + k, rel, 0.0, None).compute(rows, n_uavs[s])
        for a, b in pairs
        for s in study.scenarios
        for k, rel in figures
    ]
