"""Deterministic evaluation on fixed seeds, per cluster and fleet-wide, and the heuristic
baselines on the same seeds (each heuristic bound to the evaluation env's core).

Episode ``j`` of an evaluation is ``env.reset(seed=seeds[j])``, so anyone can replay it with the
fleet env alone. Figures are means over the episodes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from multiswipt.config import Scenario
from multiswipt.network import Network


class RowsController:
    """Several controllers, each acting for some rows (UAVs) of one env."""

    def __init__(self, parts: list[tuple[list[int], Any]], n_rows: int) -> None:
        self.parts = parts
        self.n_rows = n_rows

    def act(
        self, obs: np.ndarray, deterministic: bool = True, episode_start: np.ndarray | None = None
    ) -> np.ndarray:
        out = None  # (rows, action width): 2 for a velocity, 1 + slots for the pointer coding
        for rows, ctrl in self.parts:
            start = None if episode_start is None else np.asarray(episode_start)[rows]
            act = np.asarray(ctrl.act(obs[rows], deterministic, start), dtype=np.float32)
            if out is None:
                out = np.zeros((self.n_rows, act.shape[-1]), dtype=np.float32)
            out[rows] = act
        return out

    def reset(self) -> None:
        for _, ctrl in self.parts:
            if hasattr(ctrl, "reset"):
                ctrl.reset()


def run_episodes(
    core,
    controller,
    seeds: list[int],
    keep_trails: bool = False,
    frames: Callable[[Any], None] | None = None,
) -> dict[str, Any]:
    """Run one deterministic episode per seed on ``core``; per-episode cluster and fleet figures."""
    horizon = core.scenario.physics.horizon_slots
    clusters: list[dict[str, np.ndarray]] = []
    fleets: list[dict[str, float]] = []
    trails = batteries = None
    coded = bool(getattr(controller, "codes_motion", False))
    for j, s in enumerate(seeds):
        obs = core.reset_seeded(int(s))
        if hasattr(controller, "reseed"):
            controller.reseed(int(s))
        if hasattr(controller, "reset"):
            controller.reset()
        start = np.ones(core.n_uavs, dtype=bool)
        if frames is not None and j == 0:
            frames(core)
        kept = [core.world.battery_j.copy()] if keep_trails and j == 0 else None
        for _ in range(horizon):
            act = controller.act(obs, deterministic=True, episode_start=start)
            start = None
            obs, _, _, _ = core.step(act, coded=coded)
            if frames is not None and j == 0:
                frames(core)
            if kept is not None:
                kept.append(core.world.battery_j.copy())
        clusters.append(core.metrics.clusters())
        fleets.append(core.metrics.fleet())
        if kept is not None:
            trails = np.array(core.trails)  # (T+1, N, 2)
            batteries = np.array(kept)  # (T+1, N, M)
    return {"clusters": clusters, "fleet": fleets, "trails": trails, "batteries": batteries}


def summarise(network: Network, cluster_ids: list[int], raw: dict[str, Any]) -> dict[str, Any]:
    """Means over episodes: a list of per-cluster dicts and a fleet dict."""
    sizes = network.partition.sizes()
    keys = list(raw["clusters"][0])
    rows = []
    for n, c in enumerate(cluster_ids):
        row: dict[str, Any] = {"cluster": int(c), "n_terminals": int(sizes[c])}
        for k in keys:
            row[k] = float(np.mean([ep[k][n] for ep in raw["clusters"]]))
        for k in ("return", "mean_energy_uj"):  # the spread over seeds, for error bars
            row[f"episode_{k}"] = [float(ep[k][n]) for ep in raw["clusters"]]
        rows.append(row)
    fleet = {k: float(np.mean([ep[k] for ep in raw["fleet"]])) for k in raw["fleet"][0]}
    fleet["episode_returns"] = [float(ep["return"]) for ep in raw["fleet"]]
    fleet["episode_mean_energy_uj"] = [float(ep["mean_energy_uj"]) for ep in raw["fleet"]]
    return {"clusters": rows, "fleet": fleet}


def evaluate_controller(
    scenario: Scenario,
    network: Network,
    make_controller: Callable[[Any], Any],
    seeds: list[int],
    clusters: list[int] | None = None,
    keep_trails: bool = False,
    frames: Callable[[Any], None] | None = None,
) -> dict[str, Any]:
    """Evaluate the controller ``make_controller(core)`` on a fresh env over ``clusters``."""
    from multiswipt.envs.fleet_v0 import FleetEnv

    env = FleetEnv(
        scenario,
        network=network,
        clusters=None if clusters is None else np.asarray(clusters, dtype=np.int64),
    )
    core = env.core
    ctrl = make_controller(core)
    raw = run_episodes(core, ctrl, seeds, keep_trails=keep_trails, frames=frames)
    out = summarise(network, core.cluster_ids.tolist(), raw)
    if keep_trails:
        out["trails"], out["batteries"] = raw["trails"], raw["batteries"]
    planned = getattr(ctrl, "plan_seconds", None)
    if planned:
        # Wall time, so kept apart (``pop_plan_times``) from the reproducible figures.
        per_episode = float(np.sum(planned)) / len(seeds)
        out["plan_s"] = {
            "per_episode": per_episode,
            "per_uav_episode": per_episode / core.n_uavs,
            "episodes": len(seeds),
            "n_uavs": int(core.n_uavs),
        }
    return out


def pop_plan_times(results: dict[str, dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Take the planning times out of evaluation results (by name): what timing.json keeps."""
    return {name: r.pop("plan_s") for name, r in results.items() if "plan_s" in r}


def heuristic_factory(name: str, seed: int) -> Callable[[Any], Any]:
    """``core -> controller`` for a heuristic baseline."""
    from multiswipt.heuristics import make_heuristic

    return lambda core: make_heuristic(name, core, seed=seed)


def evaluate_baselines(
    scenario: Scenario,
    network: Network,
    seeds: list[int],
    names: list[str] | None = None,
    keep_trails: bool = False,
) -> dict[str, dict[str, Any]]:
    """Every baseline of ``eval.baselines`` on the fleet, on the same seeds."""
    names = list(scenario.eval.baselines if names is None else names)
    return {
        n: evaluate_controller(
            scenario, network, heuristic_factory(n, seeds[0]), seeds, keep_trails=keep_trails
        )
        for n in names
    }


#: Figures compared against the baselines (summary, clusters.csv, margins).
COMPARED = ("return", "mean_energy_uj", "final_energy_uj", "jain")
#: Figures also given as a share of a baseline (of the upper reference, ``BOUND``, above all).
SHARED = ("return", "mean_energy_uj")
#: The upper reference every learner is read against, and the rule it must beat.
BOUND = "oracle"
RULE = "triage"


def share_pct(value: float, of: float) -> float | None:
    """``value`` as a percentage of ``of`` (None when ``of`` is 0)."""
    return 100.0 * value / of if abs(of) > 1e-12 else None


#: Each shared figure's per-episode values in a fleet dict (``summarise``), for paired intervals.
EPISODE_VALUES = {"return": "episode_returns", "mean_energy_uj": "episode_mean_energy_uj"}


def margins(policy_fleet: dict[str, float], baselines: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Policy minus baseline, fleet-wide, for each compared figure (and in percent of the
    baseline), and the policy's return and mean battery as a share of the baseline's. For those
    two, ``<figure>_ci95``: half the width of the 95 % paired t-interval of the difference over
    the evaluation episodes (the same seeds for both), None with fewer than two episodes."""
    from multiswipt.orchestration.run.report import t_half_width

    out: dict[str, Any] = {}
    for name, res in baselines.items():
        b = res["fleet"]
        d: dict[str, float | None] = {}
        for k in COMPARED:
            diff = policy_fleet[k] - b[k]
            d[k] = diff
            d[f"{k}_pct"] = 100.0 * diff / abs(b[k]) if abs(b[k]) > 1e-12 else None
        for k in SHARED:
            d[f"{k}_share_pct"] = share_pct(policy_fleet[k], b[k])
            ours, theirs = policy_fleet.get(EPISODE_VALUES[k]), b.get(EPISODE_VALUES[k])
            paired = ours is not None and theirs is not None and len(ours) == len(theirs) >= 2
            d[f"{k}_ci95"] = float(t_half_width(np.subtract(ours, theirs))) if paired else None
        out[name] = d
    return out


def cluster_table(
    policy: dict[str, Any], baselines: dict[str, dict[str, Any]], statuses: dict[int, str]
) -> list[dict[str, Any]]:
    """``clusters.csv``: one row per cluster (its status from ``statuses``, done when absent),
    the policy's figures, each baseline's, and the policy's difference to each."""
    from multiswipt.metrics import ENERGY_PARTS

    rows = []
    by = {c["cluster"]: c for c in policy["clusters"]}
    for k in sorted(set(by) | set(statuses)):
        row: dict[str, Any] = {"cluster": k, "status": statuses.get(k, "done")}
        c = by.get(k)
        if c is not None:
            row.update(
                {
                    "n_terminals": c["n_terminals"],
                    "return": c["return"],
                    "mean_energy_uj": c["mean_energy_uj"],
                    "final_energy_uj": c["final_energy_uj"],
                    "jain": c["jain"],
                    "final_jain": c["final_jain"],
                    "energy_total_j": c["energy_total_j"],
                    **{f"energy_{p}": c[f"energy_{p}"] for p in ENERGY_PARTS},
                    "tasks_offloaded": c["tasks_offloaded"],
                    "tasks_local": c["tasks_local"],
                    "tasks_dropped": c["tasks_dropped"],
                    "out_of_bound_slots": c["out_of_bound_slots"],
                }
            )
        for name, res in baselines.items():
            b = next((x for x in res["clusters"] if x["cluster"] == k), None)
            if b is None:
                continue
            for key in COMPARED:
                row[f"{name}_{key}"] = b[key]
                if c is not None:
                    row[f"{key}_vs_{name}"] = c[key] - b[key]
            if name == BOUND and c is not None:
                for key in SHARED:
                    row[f"{key}_pct_of_{name}"] = share_pct(c[key], b[key])
        rows.append(row)
    return rows
