"""Episode figures per cluster and fleet-wide (MODEL_NOTES, "Objectives and metrics")."""

from __future__ import annotations

import numpy as np

from multiswipt import physics as ph
from multiswipt.reward import TERMS, RewardTerms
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


class EpisodeMetrics:
    """Accumulates one episode for N clusters, slot by slot, with no loop over clusters."""

    def __init__(self, n_clusters: int) -> None:
        self.n = n_clusters
        self._sums = {k: np.zeros(n_clusters) for k in FIGURES}
        self._fleet_energy_uj = 0.0
        self._fleet_jain = 0.0
        self._final_battery: np.ndarray | None = None
        self._mask: np.ndarray | None = None

    def add(self, outcome: SlotOutcome, terms: RewardTerms) -> None:
        """Fold one slot into the episode."""
        s = self._sums
        s["return"] += terms.total
        for t in TERMS:
            s[f"reward_{t}"] += getattr(terms, t)
        mask = outcome.mask
        s["mean_energy_uj"] += ph.mean_energy(outcome.battery_j, mask) * 1e6
        s["jain"] += ph.jain_index(outcome.battery_j, mask)
        s["energy_total_j"] += outcome.total_j
        for p in ENERGY_PARTS:
            s[f"energy_{p}"] += getattr(outcome, p)
        s["tasks_offloaded"] += outcome.offloaded.sum(axis=1)
        s["tasks_local"] += outcome.local.sum(axis=1)
        s["tasks_dropped"] += outcome.dropped.sum(axis=1)
        s["served_slots"] += outcome.served
        s["out_of_bound_slots"] += outcome.out_of_bound
        s["timing_violations"] += outcome.timing_violation
        s["slots"] += 1.0
        real = outcome.battery_j[mask]
        self._fleet_energy_uj += float(real.mean()) * 1e6
        self._fleet_jain += float(ph.jain_index(real))
        self._final_battery = outcome.battery_j
        self._mask = mask

    def clusters(self) -> dict[str, np.ndarray]:
        """Per-cluster figures (N,): sums over the episode, time means for energy and fairness."""
        out = {k: v.copy() for k, v in self._sums.items()}
        slots = np.maximum(out["slots"], 1.0)
        out["mean_energy_uj"] /= slots
        out["jain"] /= slots
        if self._final_battery is not None:
            out["final_energy_uj"] = ph.mean_energy(self._final_battery, self._mask) * 1e6
            out["final_jain"] = ph.jain_index(self._final_battery, self._mask)
        return out

    def fleet(self) -> dict[str, float]:
        """Fleet-wide figures: sums over clusters; energy and fairness over all terminals at once."""
        per = self.clusters()
        out = {k: float(v.sum()) for k, v in per.items() if k not in
               ("mean_energy_uj", "final_energy_uj", "jain", "final_jain", "slots")}
        slots = max(float(self._sums["slots"][0]) if self.n else 0.0, 1.0)
        out["slots"] = slots
        out["mean_energy_uj"] = self._fleet_energy_uj / slots
        out["jain"] = self._fleet_jain / slots
        if self._final_battery is not None:
            real = self._final_battery[self._mask]
            out["final_energy_uj"] = float(real.mean()) * 1e6
            out["final_jain"] = float(ph.jain_index(real))
        out["return_per_uav"] = out["return"] / max(self.n, 1)
        return out
