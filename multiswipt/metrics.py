"""Episode figures per cluster and fleet-wide (docs/MODEL.md, section 1).

A slot is recorded as two array references (its per-UAV table and its batteries); the figures are
computed from the stacked episode when asked for, so recording costs nothing per slot.
"""

from __future__ import annotations

import numpy as np

from multiswipt import physics as ph
from multiswipt.outcome import ROW, SlotOutcome
from multiswipt.reward import T_TOTAL, TERMS, RewardTerms

#: Energy parts of E_total, as SlotOutcome field names.
ENERGY_PARTS = (
    "move_j",
    "uav_transmit_j",
    "uav_compute_j",
    "terminal_compute_j",
    "terminal_transmit_j",
)

#: Per-cluster figures an episode reports, in a stable order. ``mean_*`` / ``jain*`` are time
#: means over the episode's slots, ``final_*`` the value after the last slot. ``jain_above_min``
#: is Jain's index over energy above E_min (0 when every battery is at the floor);
#: ``alive_share`` the share of terminals that can still pay for an offload at the end;
#: ``energy_total_no_tx_j`` is E_total without the UAV's transmit energy.
FIGURES = (
    "return",
    *(f"reward_{t}" for t in TERMS),
    "mean_energy_uj",
    "final_energy_uj",
    "jain",
    "final_jain",
    "jain_above_min",
    "final_jain_above_min",
    "alive_share",
    "energy_total_j",
    "energy_total_no_tx_j",
    *(f"energy_{p}" for p in ENERGY_PARTS),
    "tasks_offloaded",
    "tasks_local",
    "tasks_dropped",
    "served_slots",
    "out_of_bound_slots",
    "timing_violations",
    "slots",
)
#: Fleet figures that are not sums over clusters (recomputed over all terminals at once).
_POOLED = (
    "mean_energy_uj",
    "final_energy_uj",
    "jain",
    "final_jain",
    "jain_above_min",
    "final_jain_above_min",
    "alive_share",
    "slots",
)
_SUMMED = {
    "energy_total_j": "total_j",
    **{f"energy_{p}": p for p in ENERGY_PARTS},
    "tasks_offloaded": "tasks_offloaded",
    "tasks_local": "tasks_local",
    "tasks_dropped": "tasks_dropped",
    "served_slots": "served",
    "out_of_bound_slots": "out_of_bound",
    "timing_violations": "timing_violation",
}


class EpisodeMetrics:
    """Accumulates one episode for N clusters, slot by slot, with no loop over clusters."""

    def __init__(self, n_clusters: int, battery_min_j: float = 0.0, alive_j: float = 0.0) -> None:
        """``battery_min_j``: E_min; ``alive_j``: the battery a terminal needs to pay for an
        offload at the best link (E_min + reserve + offload energy at distance 0)."""
        self.n = n_clusters
        self.battery_min_j = battery_min_j
        self.alive_j = alive_j
        self._tables: list[np.ndarray] = []
        self._rewards: list[np.ndarray] = []
        self._batteries: list[np.ndarray] = []
        self._mask: np.ndarray | None = None

    def add(self, outcome: SlotOutcome, terms: RewardTerms) -> None:
        """Fold one slot into the episode."""
        self._tables.append(outcome.table)
        self._rewards.append(terms.stacked)
        self._batteries.append(outcome.battery_j)
        self._mask = outcome.mask

    @property
    def slots(self) -> int:
        """Slots recorded so far."""
        return len(self._tables)

    def clusters(self) -> dict[str, np.ndarray]:
        """Per-cluster figures (N,): sums over the episode, time means for energy and fairness."""
        out = {k: np.zeros(self.n) for k in FIGURES}
        if not self._tables:
            return out
        tables = np.sum(self._tables, axis=0)  # (K, N) sums over slots
        rewards = np.sum(self._rewards, axis=0)  # (len(TERMS) + 1, N)
        batteries = np.stack(self._batteries)  # (T, N, M)
        mask = self._mask
        for i, t in enumerate(TERMS):
            out[f"reward_{t}"] = rewards[i]
        out["return"] = rewards[T_TOTAL]
        for name, field in _SUMMED.items():
            out[name] = tables[ROW[field]]
        out["energy_total_no_tx_j"] = out["energy_total_j"] - out["energy_uav_transmit_j"]
        self._battery_figures(out, batteries, np.broadcast_to(mask, batteries.shape))
        out["slots"] = np.full(self.n, float(self.slots))
        return out

    def _battery_figures(self, out: dict, batteries: np.ndarray, mask: np.ndarray) -> None:
        """Energy and fairness figures from batteries ``(T, ..., M)`` over the terminals ``mask``
        marks along the last axis; results have the shape of the middle axes."""
        means = ph.mean_energy(batteries, mask) * 1e6
        jains = ph.jain_index(batteries, mask)
        above = ph.jain_above_floor(batteries, self.battery_min_j, mask)
        out["mean_energy_uj"] = means.mean(axis=0)
        out["final_energy_uj"] = means[-1]
        out["jain"] = jains.mean(axis=0)
        out["final_jain"] = jains[-1]
        out["jain_above_min"] = above.mean(axis=0)
        out["final_jain_above_min"] = above[-1]
        out["alive_share"] = ph.mean_energy(batteries[-1] > self.alive_j, mask[-1])

    def fleet(self) -> dict[str, float]:
        """Fleet-wide figures: sums over clusters; energy and fairness over all terminals at
        once."""
        per = self.clusters()
        out = {k: float(v.sum()) for k, v in per.items() if k not in _POOLED}
        out["slots"] = float(self.slots)
        out["return_per_uav"] = out["return"] / max(self.n, 1)
        if not self._batteries:
            out.update({k: 0.0 for k in _POOLED if k != "slots"})
            return out
        real = np.stack(self._batteries)[:, self._mask]  # (T, I) all terminals of the fleet
        pooled: dict[str, np.ndarray] = {}
        self._battery_figures(pooled, real, np.ones(real.shape, dtype=bool))
        out.update({k: float(v) for k, v in pooled.items()})
        return out
