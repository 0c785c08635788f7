"""Episode figures per cluster and fleet-wide (MODEL_NOTES, "Objectives and metrics").

A slot is recorded as two array references (its per-UAV table and its batteries); the figures are
computed from the stacked episode when asked for, so recording costs nothing per slot.
"""

from __future__ import annotations

import numpy as np

from multiswipt import physics as ph
from multiswipt.reward import TERMS, RewardTerms
from multiswipt.slot_kernel import ROW
from multiswipt.world import SlotOutcome

#: Energy parts of E_total, as SlotOutcome field names.
ENERGY_PARTS = ("move_j", "uav_transmit_j", "uav_compute_j", "terminal_compute_j", "terminal_transmit_j")

#: Per-cluster figures an episode reports, in a stable order.
FIGURES = (
    "return", *(f"reward_{t}" for t in TERMS),
    "mean_energy_uj", "final_energy_uj", "jain", "final_jain",
    "energy_total_j", *(f"energy_{p}" for p in ENERGY_PARTS),
    "tasks_offloaded", "tasks_local", "tasks_dropped",
    "served_slots", "out_of_bound_slots", "timing_violations", "slots",
)
_SUMMED = {
    "energy_total_j": "total_j", **{f"energy_{p}": p for p in ENERGY_PARTS},
    "tasks_offloaded": "tasks_offloaded", "tasks_local": "tasks_local", "tasks_dropped": "tasks_dropped",
    "served_slots": "served", "out_of_bound_slots": "out_of_bound", "timing_violations": "timing_violation",
}


class EpisodeMetrics:
    """Accumulates one episode for N clusters, slot by slot, with no loop over clusters."""

    def __init__(self, n_clusters: int) -> None:
        self.n = n_clusters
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
        tables = np.sum(self._tables, axis=0)          # (K, N) sums over slots
        rewards = np.sum(self._rewards, axis=0)        # (len(TERMS) + 1, N)
        batteries = np.stack(self._batteries)          # (T, N, M)
        mask = self._mask
        for i, t in enumerate(TERMS):
            out[f"reward_{t}"] = rewards[i]
        out["return"] = rewards[len(TERMS)]
        for name, field in _SUMMED.items():
            out[name] = tables[ROW[field]]
        means = ph.mean_energy(batteries, mask) * 1e6  # (T, N)
        jains = ph.jain_index(batteries, mask)
        out["mean_energy_uj"] = means.mean(axis=0)
        out["jain"] = jains.mean(axis=0)
        out["final_energy_uj"] = means[-1]
        out["final_jain"] = jains[-1]
        out["slots"] = np.full(self.n, float(self.slots))
        return out

    def fleet(self) -> dict[str, float]:
        """Fleet-wide figures: sums over clusters; energy and fairness over all terminals at once."""
        per = self.clusters()
        out = {k: float(v.sum()) for k, v in per.items() if k not in
               ("mean_energy_uj", "final_energy_uj", "jain", "final_jain", "slots")}
        out["slots"] = float(self.slots)
        out["return_per_uav"] = out["return"] / max(self.n, 1)
        if not self._batteries:
            out.update(mean_energy_uj=0.0, final_energy_uj=0.0, jain=0.0, final_jain=0.0)
            return out
        real = np.stack(self._batteries)[:, self._mask]  # (T, I) all terminals of the fleet
        means = real.mean(axis=1) * 1e6
        jains = ph.jain_index(real)
        out["mean_energy_uj"] = float(means.mean())
        out["jain"] = float(jains.mean())
        out["final_energy_uj"] = float(means[-1])
        out["final_jain"] = float(jains[-1])
        return out
