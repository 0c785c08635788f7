"""The per-slot reward of each UAV over its own cluster (paper eqs. (22)-(24))."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multiswipt import physics as ph
from multiswipt.config import RewardConfig
from multiswipt.world import SlotOutcome

#: Names of the reward terms, in the order they are summed.
TERMS = ("energy", "fairness", "out_of_bound", "bias", "charging")


@dataclass(frozen=True)
class RewardTerms:
    """Each term of r = -rho1 E_total + rho2 F_energy - R_bar [oob] + rho3 R_w + R_char, per UAV (N,)."""

    energy: np.ndarray        # -rho1 E_total (J)
    fairness: np.ndarray      # rho2 F_energy (uJ), batteries after the slot
    out_of_bound: np.ndarray  # -R_bar when the move left the region
    bias: np.ndarray          # rho3 R_b w_served
    charging: np.ndarray      # dE_charge (uJ) [+ C if the lowest-energy terminal was served]

    @property
    def total(self) -> np.ndarray:
        """The reward r(t) of each UAV."""
        return self.energy + self.fairness + self.out_of_bound + self.bias + self.charging

    def as_dict(self) -> dict[str, np.ndarray]:
        """Terms by name, plus ``total``."""
        return {**{t: getattr(self, t) for t in TERMS}, "total": self.total}


def reward_terms(outcome: SlotOutcome, cfg: RewardConfig) -> RewardTerms:
    """The reward terms of one slot for every UAV, each over its own cluster."""
    f_energy_uj = ph.energy_objective_uj(outcome.battery_j, outcome.mask)
    charge_uj = outcome.charged_j * 1e6
    charging = np.where(outcome.served,
                        charge_uj + np.where(outcome.served_was_lowest, cfg.charging_bonus, 0.0), 0.0)
    return RewardTerms(
        energy=-cfg.energy_weight * outcome.total_j,
        fairness=cfg.fairness_weight * f_energy_uj,
        out_of_bound=np.where(outcome.out_of_bound, -cfg.out_of_bound_penalty, 0.0),
        bias=cfg.bias_weight * cfg.bias_base * outcome.served_weight,
        charging=charging,
    )
