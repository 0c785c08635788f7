"""The report of a study folder, from its finished cells alone: ``cells.csv``, ``summary.csv``,
plots, and ``report.md`` with a verdict on each of the paper's headline claims.

Intervals:

* per (scenario, algorithm), over training seeds: the mean and its 95 % t-interval, from the
  seeds actually finished (``summary.csv`` states n);
* a claim compares two algorithms on one scenario, paired by training seed (the same seed and
  the same evaluation episodes): a percentile bootstrap (``BOOTSTRAP_RESAMPLES`` resamples of the
  seeds, numpy generator seeded ``BOOTSTRAP_SEED``) of the relative difference of the means,
  ``(mean a - mean b) / |mean b|``, or of the plain difference for claims in units.

Verdict of one comparison with threshold t (0 for "a is better", 10000 for "over 10000 above"):
supported when the whole 95 % interval lies beyond t, contradicted when it lies wholly on the
other side, else not resolved at this budget (also with fewer than 2 paired seeds). A claim made
of several comparisons (layouts, opponents) is supported when all are, contradicted when any is,
else not resolved. Whether the paper's own figure lies inside our interval is reported beside.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from multiswipt.heuristics import HEURISTIC_LABELS
from multiswipt.metrics import FIGURES
from multiswipt.orchestration.experiments.bounds import bounds_section
from multiswipt.orchestration.run.evaluation import BOUND
from multiswipt.orchestration.run.folder import read_csv, read_json, write_csv
from multiswipt.orchestration.run.paper_table import PAPER_FIG8

BOOTSTRAP_SEED = 2025
BOOTSTRAP_RESAMPLES = 10_000
#: Training-episode figures carry this prefix in cells.csv (the paper's reset evaluates there).
TRAIN_EP = "train_episode_"
_UNIT_RANGE = {"jain", "final_jain", "jain_above_min", "final_jain_above_min", "alive_share"}
_NON_NEGATIVE = {"mean_energy_uj", "final_energy_uj", "slots", "tasks_offloaded", "tasks_local",
                 "tasks_dropped", "served_slots", "out_of_bound_slots", "timing_violations"}
#: The Fig. 8 panels: (our figure, the paper's key, axis label, per UAV).
FIG8 = (("final_energy_uj", "energy_uj", "final mean terminal energy (uJ)", False),
        ("final_jain", "jain", "final Jain fairness index", False),
        ("energy_total_j", "energy_total_j", "E_total over the episode, per UAV (J)", True))
SUPPORTED, CONTRADICTED, OPEN = "supported", "contradicted", "not resolved at this budget"


def _bounds(figure: str) -> tuple[float, float]:
    base = figure.removeprefix(TRAIN_EP)
    if base in _UNIT_RANGE:
        return 0.0, 1.0
    if base in _NON_NEGATIVE or base.startswith("energy_"):
        return 0.0, math.inf
    return -math.inf, math.inf


# -- cells.csv and summary.csv ------------------------------------------------------------------

def cell_rows(study, out: Path, commands: list[dict[str, Any]] | None = None
              ) -> list[dict[str, Any]]:
    """One row per cell: its state and, when done, the code version that finished it (from
    ``commands``, study.json's) and every evaluation figure (held-out seeds, and the training
    episode under ``train.reset_seed`` with the ``train_episode_`` prefix)."""
    from multiswipt.orchestration.experiments.cells import cell_root, cell_run

    rows = []
    for c in study.cells:
        status, run = cell_run(cell_root(out, c))
        row: dict[str, Any] = {"scenario": c.scenario, "algorithm": c.algorithm,
                               "learner": c.spec.agent.algorithm, "seed": c.seed, "status": status,
                               "n_uavs": c.spec.fleet.n_uavs, "train_steps": c.spec.train.steps,
                               "run": "" if run is None else str(run.relative_to(out))}
        if run is not None and status == "done":
            m = read_json(run / "metrics.json")
            timing = read_json(run / "timing.json") if (run / "timing.json").exists() else {}
            row["train_wall_s"] = timing.get("train_wall_s")
            row["version"] = cell_version(commands or [], finished_at(run / "run.log"))
            fleet = m["eval"]["policy"]["fleet"] or {}
            row.update({k: fleet.get(k) for k in FIGURES})
            own = (m.get("eval_training_seed") or {}).get("policy", {}).get("fleet") or {}
            row.update({TRAIN_EP + k: own.get(k) for k in FIGURES if own})
        rows.append(row)
    return rows


def cell_columns(rows: list[dict[str, Any]]) -> list[str]:
    head = ["scenario", "algorithm", "learner", "seed", "status", "n_uavs", "train_steps",
            "train_wall_s", "version", "run"]
    tail = [*FIGURES, *(TRAIN_EP + k for k in FIGURES)]
    have = {k for r in rows for k in r}
    return head + [k for k in tail if k in have]


def done_values(rows: list[dict[str, Any]], scenario: str, algorithm: str, figure: str
                ) -> dict[int, float]:
    """``{seed: value}`` of a figure over the done cells of one configuration."""
    return {int(r["seed"]): float(r[figure]) for r in rows
            if r["scenario"] == scenario and r["algorithm"] == algorithm and r["status"] == "done"
            and r.get(figure) is not None}


def summary_rows(study, rows: list[dict[str, Any]], baselines: dict[str, dict[str, Any]]
                 ) -> list[dict[str, Any]]:
    """Long format: per scenario, algorithm and figure the mean over seeds, its 95 % t-interval
    and n; the heuristics as references (their mean over the evaluation episodes, n blank)."""
    from multiswipt.orchestration.run.report import mean_interval

    figures = [k for k in cell_columns(rows) if k in FIGURES or k.startswith(TRAIN_EP)]
    out = []
    for name in study.scenarios:
        for label in study.spec.algorithms:
            for k in figures:
                v = np.array(list(done_values(rows, name, label, k).values()), float)
                m, lo, hi = mean_interval(v, _bounds(k))
                out.append({"scenario": name, "algorithm": label, "kind": "learner", "figure": k,
                            "n": int(v.size), "mean": m, "ci95_low": lo, "ci95_high": hi,
                            "std": float(v.std(ddof=1)) if v.size > 1 else None})
        b = baselines.get(name, {})
        held_out = b.get("baselines", {})
        on_training = (b.get("training_episode") or {}).get("baselines", {})
        for prefix, found in (("", held_out), (TRAIN_EP, on_training)):
            for h, res in found.items():
                for k in FIGURES:
                    if k in res["fleet"]:
                        out.append({"scenario": name, "algorithm": h, "kind": "heuristic",
                                    "figure": prefix + k, "n": "", "mean": res["fleet"][k],
                                    "ci95_low": "", "ci95_high": "", "std": ""})
    return out


# -- time and code versions ---------------------------------------------------------------------

#: The run.log line that closes a finished cell: its stamp is when the cell was done.
_DONE_LINE = re.compile(r"^(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d)  status: done")


def finished_at(log: Path) -> float | None:
    """Epoch seconds of a cell's last ``status: done`` line in its run.log, if any."""
    from multiswipt.orchestration.experiments.cells import stamp_epoch

    if not log.exists():
        return None
    found = None
    for line in log.read_text(encoding="utf-8", errors="replace").splitlines():
        m = _DONE_LINE.match(line)
        if m:
            found = m.group(1)
    return None if found is None else stamp_epoch(found)


def cell_version(commands: list[dict[str, Any]], done_s: float | None) -> str:
    """The code version of the invocation under way when a cell finished ("" if unknown)."""
    from multiswipt.orchestration.experiments.cells import stamp_epoch

    if done_s is None:
        return ""
    version = ""
    for c in commands:  # in the order they ran
        if stamp_epoch(c["started"]) <= done_s:
            version = c["version"]
    return version


def study_wall(commands: list[dict[str, Any]]) -> tuple[float, int, int]:
    """``(seconds, parts, parts without an end)`` over the invocations that trained: each from
    its start to its recorded end, so the time between parts does not count."""
    from multiswipt.orchestration.experiments.cells import stamp_epoch

    timed = [c for c in commands if c.get("ended")]
    wall = sum(stamp_epoch(c["ended"]) - stamp_epoch(c["started"]) for c in timed)
    return wall, len(timed), len(commands) - len(timed)


# -- claims -------------------------------------------------------------------------------------

def paired_bootstrap(a: np.ndarray, b: np.ndarray, relative: bool,
                     resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED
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
            self.note = (f"fewer than 2 finished seeds of {', '.join(missing)}" if missing
                         else "fewer than 2 paired seeds")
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


def paper_claims(study, rows: list[dict[str, Any]]) -> list[Claim]:
    """The paper's headline claims (docs/STUDIES.md), each over every scenario of the study that
    holds the algorithms it names (by their plain names: ``sac_sk``, ``sac``, ...)."""
    labels = set(study.spec.algorithms)
    names = list(study.scenarios)
    n_uavs = {c.scenario: c.spec.fleet.n_uavs for c in study.cells}
    others = [x for x in ("sac", "td3", "ddpg", "ppo") if x in labels]

    def claim(text: str, rule: str, needs: list[str], comps: list[Comparison]) -> Claim:
        lacking = [x for x in needs if x not in labels]
        if lacking:
            return Claim(text, rule, [], absent=f"{', '.join(lacking)} not in this study")
        return Claim(text, rule, [c.compute(rows, n_uavs[c.scenario]) for c in comps])

    claims = [
        claim("SAC-SK retains +47.86 % more mean terminal energy than SAC (final mean battery)",
              "relative difference sac_sk vs sac > 0 on every layout", ["sac_sk", "sac"],
              [Comparison(s, "sac_sk", "sac", "final_energy_uj", True, 0.0, 47.86) for s in names]),
        claim("SAC-SK's Jain fairness is +65.15 % above SAC's (final Jain index)",
              "relative difference sac_sk vs sac > 0 on every layout", ["sac_sk", "sac"],
              [Comparison(s, "sac_sk", "sac", "final_jain", True, 0.0, 65.15) for s in names]),
        claim("SAC-SK uses 109.252 J less energy than SAC (E_total per UAV)",
              "difference sac - sac_sk in J > 0 on every layout", ["sac_sk", "sac"],
              [Comparison(s, "sac", "sac_sk", "energy_total_j", False, 0.0, 109.252, per_uav=True)
               for s in names]),
    ]
    behind = [Comparison(s, "sac_sk", b, k, True, 0.0, _paper_rel("sac_sk", b, pk))
              for s in names for b in ("td3", "ddpg", "ppo") if b in labels
              for k, pk in (("final_energy_uj", "energy_uj"), ("final_jain", "jain"))]
    claims.append(claim("TD3, DDPG and PPO are behind SAC-SK (final mean energy and Jain)",
                        "relative difference sac_sk vs each > 0, both figures, every layout",
                        ["sac_sk", "td3", "ddpg", "ppo"], behind))
    worst = [Comparison(s, a, "ppo", "final_energy_uj", True, 0.0, _paper_rel(a, "ppo", "energy_uj"))
             for s in names for a in ("sac_sk", "sac", "td3", "ddpg") if a in labels]
    claims.append(claim("PPO is the worst (final mean energy below every other learner's)",
                        "relative difference of each learner vs ppo > 0, every layout",
                        ["ppo", "sac_sk"], worst))
    best = [Comparison(s, "sac_sk", b, "return", False, 0.0, None) for s in names for b in others]
    claims.append(claim("SAC-SK is the best on all three layouts (average return)",
                        "difference of returns sac_sk - each of sac, td3, ddpg, ppo > 0, every "
                        "layout", ["sac_sk", "sac"], best))
    gap = claim("SAC-SK's return is about 4000 above SAC's on the hardest layout and over 10000 "
                "on the others", "difference of returns sac_sk - sac > 0 on the hardest layout "
                "(the lowest SAC-SK mean return here), > 10000 on the others", ["sac_sk", "sac"], [])
    if not gap.absent:
        means = {s: np.mean(list(done_values(rows, s, "sac_sk", "return").values()) or [np.inf])
                 for s in names}
        hardest = min(means, key=means.get)
        gap.comparisons = [Comparison(s, "sac_sk", "sac", "return", False,
                                      0.0 if s == hardest else 10_000.0,
                                      4000.0 if s == hardest else 10_000.0).compute(rows, n_uavs[s])
                           for s in names]
        for c in gap.comparisons:
            c.tag = "hardest layout" if c.scenario == hardest else ""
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
    return [Comparison(s, a, b, k, rel, 0.0, None).compute(rows, n_uavs[s])
            for a, b in pairs for s in study.scenarios
            for k, rel in (("return", False), ("final_energy_uj", True), ("final_jain", True))]


# -- plots --------------------------------------------------------------------------------------

def _curves(out: Path, rows: list[dict[str, Any]], scenario: str, label: str
            ) -> list[tuple[np.ndarray, np.ndarray]]:
    """(episodes, fleet returns) of each done cell of one configuration."""
    got = []
    for r in rows:
        if r["scenario"] != scenario or r["algorithm"] != label or r["status"] != "done":
            continue
        path = out / r["run"] / "curves.csv"
        if not path.exists():
            continue
        fleet = [x for x in read_csv(path) if x["cluster"] == "fleet"]
        if fleet:
            got.append((np.array([int(x["episode"]) for x in fleet]),
                        np.array([float(x["return"]) for x in fleet])))
    return got


_HEURISTIC_LINES = (":", "--", "-.", (0, (6, 2, 1, 2, 1, 2)), (0, (1, 4)), (0, (8, 3)))


def _heuristic_style(j: int) -> dict[str, Any]:
    """The j-th heuristic's reference line: black, one dash pattern each."""
    return {"color": "k", "lw": 1.0, "alpha": 0.8, "ls": _HEURISTIC_LINES[j % len(_HEURISTIC_LINES)]}


def learning_plot(out: Path, rows: list[dict[str, Any]], study, scenario: str,
                  baselines: dict[str, Any], path: Path) -> bool:
    """Mean training return per episode over seeds with a 95 % t-band, per algorithm, and the
    heuristics on the training episode (or the evaluation seeds) as dashed lines."""
    from multiswipt.orchestration.run.report import _colour, _figure, _save, _smooth, t_half_width

    fig = _figure((9.5, 4.5))
    ax = fig.add_subplot(111)
    drawn = False
    for k, label in enumerate(study.spec.algorithms):
        runs = _curves(out, rows, scenario, label)
        if not runs:
            continue
        n_ep = min(len(e) for e, _ in runs)
        width = max(1, n_ep // 40)
        y = np.stack([_smooth(r[:n_ep], width) for _, r in runs])
        x = runs[0][0][:n_ep]
        m = y.mean(axis=0)
        ax.plot(x, m, color=_colour(k), lw=1.3, label=f"{label} (n={len(runs)})")
        if len(runs) > 1:
            half = t_half_width(y)
            ax.fill_between(x, m - half, m + half, color=_colour(k), alpha=0.2, lw=0)
        drawn = True
    if not drawn:
        return False
    ref = baselines.get("training_episode") or baselines
    where = "training episode" if baselines.get("training_episode") else "evaluation seeds"
    for j, (h, res) in enumerate(ref.get("baselines", {}).items()):
        ax.axhline(res["fleet"]["return"], label=f"{HEURISTIC_LABELS.get(h, h)} ({where})",
                   **_heuristic_style(j))
    ax.set_xlabel("training episode")
    ax.set_ylabel("fleet return per episode (reward units)")
    ax.set_title(f"{scenario}: training return, mean over seeds with 95 % t-band")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3)
    _save(fig, path)
    return True


def paper_layout(study, scenario: str) -> bool:
    """Whether the paper's Fig. 8 values apply: one UAV over one of the paper's layouts."""
    sc = study.scenarios[scenario]
    return sc.layout.kind == "paper" and sc.fleet.n_uavs == 1


def paper_row(study, scenario: str, label: str) -> dict[str, float] | None:
    """The paper's Fig. 8 row of ``label`` on ``scenario``, if it has one there."""
    if not paper_layout(study, scenario) or study.spec.base_algorithm(label) != label:
        return None
    return PAPER_FIG8.get(label)


def fig8_plot(study, summary: list[dict[str, Any]], scenario: str, n_uavs: int, path: Path
              ) -> bool:
    """The Fig. 8 figures per algorithm: our mean over seeds with its 95 % t-interval, the
    paper's value beside it (black cross), the heuristics as dashed lines."""
    from multiswipt.orchestration.run.report import _colour, _figure, _save

    labels = study.spec.algorithms
    look = {(r["algorithm"], r["figure"]): r for r in summary if r["scenario"] == scenario}
    if not any(look.get((a, "final_energy_uj"), {}).get("n") for a in labels):
        return False
    fig = _figure((4.2 * len(FIG8), 4.6))
    for p, (ours, theirs, ylabel, per_uav) in enumerate(FIG8):
        ax = fig.add_subplot(1, len(FIG8), p + 1)
        scale = 1.0 / n_uavs if per_uav else 1.0
        x = np.arange(len(labels))
        for i, a in enumerate(labels):
            r = look.get((a, ours))
            if r is None or not r["n"]:
                continue
            m = r["mean"] * scale
            err = np.array([[m - r["ci95_low"] * scale], [r["ci95_high"] * scale - m]])
            ax.bar(i, m, width=0.55, color=_colour(i), alpha=0.85)
            ax.errorbar(i, m, yerr=np.clip(err, 0, None), color="k", capsize=3, lw=1)
            paper = paper_row(study, scenario, a)
            if paper is not None:
                ax.plot(i + 0.38, paper[theirs], marker="x", color="k", ms=7, mew=1.6,
                        ls="none", label="paper, Fig. 8")
        heur = sorted({r["algorithm"] for r in summary if r["scenario"] == scenario
                       and r["kind"] == "heuristic" and r["figure"] == ours})
        for j, h in enumerate(heur):
            v = look[(h, ours)]["mean"] * scale
            ax.axhline(v, label=HEURISTIC_LABELS.get(h, h), **_heuristic_style(j))
        ax.set_xticks(x)
        ax.set_xticklabels(labels, rotation=35, ha="right", fontsize=8)
        ax.set_ylabel(ylabel)
        ax.grid(axis="y", alpha=0.3)
        if p == 0:
            handles, names = ax.get_legend_handles_labels()
            uniq = dict(zip(names, handles))
            ax.legend(uniq.values(), uniq.keys(), fontsize=7, loc="best")
    fig.subplots_adjust(wspace=0.38)
    marks = " (x: the paper's value)" if paper_layout(study, scenario) else ""
    fig.suptitle(f"{scenario}: held-out evaluation, mean over training seeds with 95 % "
                 f"t-interval{marks}", fontsize=10)
    _save(fig, path)
    return True


# -- report.md ----------------------------------------------------------------------------------

def _fmt(v: Any, digits: int = 1) -> str:
    if v is None or v == "" or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    v = float(v)
    if abs(v) < 10:
        digits = max(digits, 3)
    return f"{v:.{digits}f}"


def _interval(r: dict[str, Any] | None, scale: float = 1.0) -> str:
    if r is None or not r.get("n"):
        return "missing"
    m = float(r["mean"]) * scale
    if r["n"] < 2:
        return f"{_fmt(m)} (n=1)"
    return f"{_fmt(m)} [{_fmt(float(r['ci95_low']) * scale)}, {_fmt(float(r['ci95_high']) * scale)}]"


def _budget(study) -> str:
    steps = sorted({c.spec.train.steps for c in study.cells})
    horizon = study.cells[0].spec.physics.horizon_slots
    profiles = sorted({c.spec.agent.profile for c in study.cells})
    reset = sorted({str(c.spec.train.reset_seed) for c in study.cells})
    eps = ", ".join(f"{s} steps ({-(-s // horizon)} episodes of {horizon} slots)" for s in steps)
    how = ("a fresh episode each time" if reset == ["None"] else
           "every training episode is that episode of the layout, the paper's reset")
    return (f"train.steps = {eps} per cell; agent.profile = {', '.join(profiles)}; "
            f"train.reset_seed = {', '.join(reset)} ({how})")


def floor_cells(rows: list[dict[str, Any]], scenario: str, algorithm: str) -> tuple[int, int]:
    """(cells whose batteries all end at the floor, done cells) of one configuration: final
    Jain 1 with no terminal alive, the fairness of an emptied network."""
    done = [r for r in rows if r["scenario"] == scenario and r["algorithm"] == algorithm
            and r["status"] == "done"]
    floor = sum(float(r["final_jain"]) > 1.0 - 1e-9 and float(r["alive_share"]) == 0.0
                for r in done)
    return floor, len(done)


def _floor_note(claim: Claim, rows: list[dict[str, Any]]) -> list[str]:
    """For a claim on the final Jain index or battery: the cells that emptied every battery."""
    figures = {x.figure for x in claim.comparisons}
    pairs = dict.fromkeys((x.scenario, name) for x in claim.comparisons
                          if x.figure in ("final_jain", "final_energy_uj") for name in (x.a, x.b))
    counts = {pair: floor_cells(rows, *pair) for pair in pairs}
    found = [f"{a} {k} of {n} on {s}" for (s, a), (k, n) in counts.items() if k]
    if not found:
        return []
    text = [f"Cells whose batteries all end at the floor E_min (none alive): {'; '.join(found)}."]
    if "final_jain" in figures:
        text.append("Their final Jain index is 1.000 (every battery equal): the index scores an "
                    "emptied network as perfectly fair; `alive_share` in `cells.csv` shows the cost.")

    def emptied(scenario: str, label: str) -> bool:
        k, n = counts[(scenario, label)]
        return n > 0 and k == n

    ties = [f"{x.a} vs {x.b} on {x.scenario}" for x in claim.comparisons
            if x.figure == "final_energy_uj" and emptied(x.scenario, x.a) and emptied(x.scenario, x.b)]
    if ties:
        text.append(f"Both sides of {'; '.join(ties)} end every seed so: they tie at E_min, "
                    "+0.0 % with no spread, not resolved.")
    return [" ".join(text), ""]


#: Seeds whose held-out returns agree within this share of their mean learned one behaviour.
AGREE_REL = 1e-3


def agreeing_configurations(study, rows: list[dict[str, Any]]) -> list[tuple[str, str, float, float]]:
    """``(scenario, algorithm, lowest, highest return)`` of each configuration with at least 3
    done seeds whose held-out returns all lie within ``AGREE_REL`` of their mean: seeds that
    learned one and the same behaviour whatever their seed (a collapse, as a rule)."""
    found = []
    for name in study.scenarios:
        for label in study.spec.algorithms:
            v = np.array(list(done_values(rows, name, label, "return").values()))
            if v.size >= 3 and np.ptp(v) <= AGREE_REL * max(abs(float(v.mean())), 1.0):
                found.append((name, label, float(v.min()), float(v.max())))
    return found


def _agree_note(study, rows: list[dict[str, Any]]) -> list[str]:
    found = agreeing_configurations(study, rows)
    if not found:
        return []
    listed = "; ".join(f"`{a}` on {s} ({lo:.2f} to {hi:.2f})" for s, a, lo, hi in found)
    return ["**Seeds that agree.** Every seed of these configurations scores the same held-out "
            f"return, within {AGREE_REL:.1%} of it: {listed}. They learned one behaviour whatever "
            "their seed (compare their E_total and alive share below), which as a rule is a "
            "collapsed policy rather than an answer to the layout; read their comparisons so.", ""]


def rules_section(study, rows: list[dict[str, Any]], summary: list[dict[str, Any]]) -> list[str]:
    """Per layout: the best heuristic against the best learner, on return and final battery,
    and how many learned cells beat the best heuristic at all."""
    look = {(r["scenario"], r["algorithm"], r["figure"]): r for r in summary}
    out = ["## Learners against the hand-written rules", "",
           "The best heuristic of each layout on the same evaluation seeds, against the learner "
           "with the highest mean over seeds [95 % t-interval], and the learned cells (every "
           "algorithm and seed) above that heuristic.", "",
           "| layout | figure | best rule | best learner | learned cells above the best rule |",
           "|---|---|---|---|---|"]
    body = []
    for name in study.scenarios:
        for figure, label in (("return", "return"), ("final_energy_uj", "final energy (uJ)")):
            # The deployable rules: the oracle knows the future, so it is a bound, not a rule.
            rules = {r["algorithm"]: float(r["mean"]) for r in summary if r["scenario"] == name
                     and r["kind"] == "heuristic" and r["figure"] == figure
                     and r["algorithm"] != BOUND}
            learned = {a: look[(name, a, figure)] for a in study.spec.algorithms
                       if look.get((name, a, figure), {}).get("n")}
            if not rules or not learned:
                continue
            rule = max(rules, key=rules.get)
            best = max(learned, key=lambda a: float(learned[a]["mean"]))
            values = [v for a in study.spec.algorithms
                      for v in done_values(rows, name, a, figure).values()]
            above = sum(v > rules[rule] for v in values)
            body.append(f"| {name} | {label} | {rule} {_fmt(rules[rule])} | {best} "
                        f"{_interval(learned[best])} | {above} of {len(values)} |")
    return out + body + [""] if body else []


def render_report(study, rows, summary, claims, extras, plots: list[str],
                  info: dict[str, Any]) -> str:
    from multiswipt.orchestration.experiments.cells import FINISHED

    total = len(rows)
    done = sum(r["status"] == "done" for r in rows)
    missing = [r for r in rows if r["status"] != "done"]
    seeds = study.scenarios[next(iter(study.scenarios))].eval.seed_list
    from multiswipt.orchestration.experiments.cells import code_version, duration_text

    cmds = info.get("commands") or []
    last = cmds[-1] if cmds else {"command": "(no cells trained yet)", "version": code_version()}
    made = Counter(r.get("version") or "unknown" for r in rows if r["status"] == "done")
    versions = "; ".join(f"`{v}` finished {n} cell(s)" for v, n in made.items())
    wall, parts, open_parts = study_wall(cmds)
    lines = [f"# Study `{study.spec.name}`", "",
             f"- command: `{last['command']}`"
             + (f" (and {len(cmds) - 1} earlier invocation(s), listed in `study.json`)"
                if len(cmds) > 1 else ""),
             f"- report written by: `{code_version()}`",
             f"- code version: `{last['version']}`"
             + (f" (by cell: {versions}; the invocation under way when each cell finished, "
                "`version` in `cells.csv`)" if len(made) > 1 else ""),
             f"- budget: {_budget(study)}",
             f"- training seeds: {', '.join(map(str, study.spec.seed_list))}; evaluation seeds "
             f"(shared by every cell and by the heuristics): {', '.join(map(str, seeds))}",
             f"- cells: {done} of {total} done",
             f"- wall time: {duration_text(wall)} over {parts} part(s) (each invocation from its "
             "start to its end in `study.json`; the time between parts is not counted)"
             + (f"; {open_parts} invocation(s) without a recorded end left out"
                if open_parts else ""),
             ""]
    if missing:
        lines += ["**Missing cells** (not done; their figures are left out of every interval):", ""]
        groups: dict[tuple[str, str, str], list[str]] = {}
        for r in missing:
            groups.setdefault((r["scenario"], r["algorithm"], r["status"]), []).append(str(r["seed"]))
        lines += [f"- `{s}/{a}`, seeds {', '.join(seeds)}: {status}"
                  + ("" if status in FINISHED else " (a later `multiswipt study` continues them)")
                  for (s, a, status), seeds in groups.items()]
        lines.append("")
    method = ("Figures of the held-out evaluation (fleet-wide, mean over the evaluation episodes "
              "of each cell). Each comparison pairs the two algorithms by training seed; its "
              f"interval is a 95 % percentile bootstrap of the seeds ({BOOTSTRAP_RESAMPLES} "
              f"resamples, numpy generator seed {BOOTSTRAP_SEED}) of the relative difference of "
              "the means (% of the second algorithm's mean) or, for figures in units, of the "
              "difference. A comparison is **supported** when the whole interval lies beyond its "
              "threshold, **contradicted** when it lies wholly on the other side, else **not "
              "resolved at this budget**")
    lines += ["## The paper's headline claims", ""]
    if claims and all(c.absent for c in claims):
        lines += ["None is tested here: the claims compare the plain learners `sac_sk`, `sac`, "
                  "`td3`, `ddpg` and `ppo`, and this study names none of them.", ""]
        claims = []
    else:
        lines += [method + "; a claim is supported when all its comparisons are, contradicted "
                  "when any is. \"paper in CI\" says whether the paper's own figure lies inside "
                  "our interval (the direction and the size of a gain are different questions).", ""]
    for k, c in enumerate(claims, 1):
        lines.append(f"### {k}. {c.text}: **{c.verdict}**")
        lines.append("")
        lines.append(f"Rule: {c.rule}.")
        lines.append("")
        if c.absent:
            lines += [f"Not tested here: {c.absent}.", ""]
            continue
        lines += ["| layout | comparison | figure | ours [95 % CI] | paper | paper in CI | verdict |",
                  "|---|---|---|---|---|---|---|"]
        for x in c.comparisons:
            tag = f" ({x.tag})" if x.tag else ""
            lines.append(f"| {x.scenario}{tag} | {x.a} vs {x.b} | {x.figure}"
                         f"{' per UAV' if x.per_uav else ''} | {x.ours()} | {x.paper_text()} | "
                         f"{x.paper_inside()} | {x.verdict} |")
        lines.append("")
        lines += _floor_note(c, rows)
    lines += rules_section(study, rows, summary)
    lines += bounds_section(study, rows, summary)
    lines += _agree_note(study, rows)
    if extras:
        lines += ["## Other comparisons (ablations and the study's own pairs)" if claims
                  else "## Comparisons", "",
                  ("Same rule, threshold 0" if claims else method + "; the threshold is 0")
                  + ": a positive difference means the first is ahead.", ""]
        named = list(dict.fromkeys(x for pair in ablation_pairs(study) for x in pair
                                   if x in study.spec.variants))
        if named:
            lines += ["Each ablation is set against SAC-SK (what the part it lacks adds) and "
                      "against the learner it configures (what the part it has brings to it):", ""]
            for label in named:
                v = study.spec.variants[label]
                hp = ", ".join(f"{k}={val}" for k, val in v.hyperparameters.items())
                lines.append(f"- `{label}`: {v.algorithm}" + (f" with {hp}" if hp else ""))
            lines.append("")
        lines += ["| layout | comparison | figure | ours [95 % CI] | verdict |", "|---|---|---|---|---|"]
        lines += [f"| {x.scenario} | {x.a} vs {x.b} | {x.figure} | {x.ours()} | {x.verdict} |"
                  for x in extras]
        lines.append("")
    paper_any = any(paper_layout(study, name) for name in study.scenarios)
    lines += ["## Fig. 8 figures" if paper_any else "## Figures", "",
              "Mean over training seeds [95 % t-interval] of the held-out evaluation"
              + ("; the paper's value (one run, final or time mean not stated) in the last "
                 "columns" if paper_any else "") + ". Time means and every other figure are in "
              "`summary.csv`.", ""]
    look = {(r["scenario"], r["algorithm"], r["figure"]): r for r in summary}
    for name in study.scenarios:
        n_uavs = next(c.spec.fleet.n_uavs for c in study.cells if c.scenario == name)
        extra = paper_layout(study, name)
        lines += [f"### {name}", "",
                  "| algorithm | n | return | final energy (uJ) | final Jain | alive at the end "
                  "| E_total per UAV (J) |" + (" paper energy | paper Jain | paper E_total |" if extra else ""),
                  "|---|---|---|---|---|---|---|" + ("---|---|---|" if extra else "")]
        for label in study.spec.algorithms:
            r = look.get((name, label, "final_energy_uj"))
            paper = paper_row(study, name, label)
            p = [_fmt(paper[k], 2) if paper else "-" for k in ("energy_uj", "jain", "energy_total_j")]
            lines.append(f"| {label} | {r['n'] if r else 0} | {_interval(look.get((name, label, 'return')))} | "
                         f"{_interval(r)} | {_interval(look.get((name, label, 'final_jain')))} | "
                         f"{_interval(look.get((name, label, 'alive_share')))} | "
                         f"{_interval(look.get((name, label, 'energy_total_j')), 1.0 / n_uavs)} |"
                         + (" " + " | ".join(p) + " |" if extra else ""))
        heur = sorted({r["algorithm"] for r in summary if r["scenario"] == name and r["kind"] == "heuristic"})
        for h in heur:
            g = {k: look.get((name, h, k), {}).get("mean") for k in
                 ("return", "final_energy_uj", "final_jain", "alive_share", "energy_total_j")}
            e = None if g["energy_total_j"] is None else g["energy_total_j"] / n_uavs
            lines.append(f"| *{HEURISTIC_LABELS.get(h, h)}* (heuristic) | - | {_fmt(g['return'])} | {_fmt(g['final_energy_uj'])} | "
                         f"{_fmt(g['final_jain'])} | {_fmt(g['alive_share'])} | {_fmt(e)} |"
                         + (" - | - | - |" if extra else ""))
        lines.append("")
    if plots:
        lines += ["## Plots", ""]
        lines += [f"![{p}](plots/{p})" for p in plots]
        lines.append("")
    lines += ["## Files", "",
              "- `cells.csv`: one row per cell (status, run folder, every evaluation figure, "
              "final and time mean; `train_episode_*` on the training episode)",
              "- `summary.csv`: per scenario, algorithm and figure: n, mean, 95 % t-interval "
              "(heuristics: their mean, as references)",
              "- `cells/<scenario>/<algorithm>/s<seed>/<run>/`: each cell's run folder", ""]
    return "\n".join(lines)


def write_report(study, out: Path, emit=None) -> Path:
    """Write cells.csv, summary.csv, the plots and report.md into the study folder ``out``."""
    from multiswipt.orchestration.run.folder import atomic_write_text

    info = read_json(out / "study.json") if (out / "study.json").exists() else {}
    rows = cell_rows(study, out, info.get("commands"))
    write_csv(out / "cells.csv", rows, cell_columns(rows))
    baselines = {name: read_json(out / "baselines" / f"{name}.json") for name in study.scenarios
                 if (out / "baselines" / f"{name}.json").exists()}
    summary = summary_rows(study, rows, baselines)
    write_csv(out / "summary.csv", summary)
    claims = paper_claims(study, rows)
    extras = extra_comparisons(study, rows)
    (out / "plots").mkdir(exist_ok=True)
    plots = []
    for name in study.scenarios:
        n_uavs = next(c.spec.fleet.n_uavs for c in study.cells if c.scenario == name)
        if learning_plot(out, rows, study, name, baselines.get(name, {}),
                         out / "plots" / f"learning_{name}.png"):
            plots.append(f"learning_{name}.png")
        if fig8_plot(study, summary, name, n_uavs, out / "plots" / f"fig8_{name}.png"):
            plots.append(f"fig8_{name}.png")
    atomic_write_text(out / "report.md", render_report(study, rows, summary, claims, extras,
                                                       plots, info))
    if emit is not None:
        done = sum(r["status"] == "done" for r in rows)
        emit(f"report: {out / 'report.md'} ({done}/{len(rows)} cells done)")
        for c in claims:
            if not c.absent:
                emit(f"  {c.verdict}: {c.text}")
    return out / "report.md"
