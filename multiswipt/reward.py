"""The per-slot reward of each UAV over its own cluster (paper eqs. (22)-(24))."""

from __future__ import annotations

import numpy as np

from multiswipt.config import RewardConfig
from multiswipt.slot_kernel import ROW
from multiswipt.world import SlotOutcome

#: Names of the reward terms, in the order they are summed.
TERMS = ("energy", "fairness", "out_of_bound", "bias", "charging")


class RewardTerms:
    """Each term of r = -rho1 E_total + rho2 F_energy - R_bar [oob] + rho3 R_w + R_char, per UAV.

    ``stacked`` is (len(TERMS) + 1, N): the terms in ``TERMS`` order, then the total.
    """

    __slots__ = ("stacked",)

    def __init__(self, stacked: np.ndarray) -> None:
        self.stacked = stacked

    energy = property(lambda self: self.stacked[0], doc="-rho1 E_total (J)")
    fairness = property(lambda self: self.stacked[1], doc="rho2 F_energy (uJ), batteries after the slot")
    out_of_bound = property(lambda self: self.stacked[2], doc="-R_bar when the move left the region")
    bias = property(lambda self: self.stacked[3], doc="rho3 R_b w_served")
    charging = property(lambda self: self.stacked[4],
                        doc="dE_charge (uJ), + C if the lowest-energy terminal was served")
    total = property(lambda self: self.stacked[5], doc="the reward r(t) of each UAV")

    def as_dict(self) -> dict[str, np.ndarray]:
        """Terms by name, plus ``total``."""
        return {**{t: self.stacked[i] for i, t in enumerate(TERMS)}, "total": self.total}


def reward_terms(outcome: SlotOutcome, cfg: RewardConfig) -> RewardTerms:
    """The reward terms of one slot for every UAV, each over its own cluster."""
    t, row = outcome.table, ROW
    out = np.empty((len(TERMS) + 1, t.shape[1]))
    np.multiply(t[row["total_j"]], -cfg.energy_weight, out=out[0])
    np.multiply(t[row["energy_objective_uj"]], cfg.fairness_weight, out=out[1])
    np.multiply(t[row["out_of_bound"]], -cfg.out_of_bound_penalty, out=out[2])
    # The served weight and the charged energy are 0 in a slot without service.
    np.multiply(t[row["served_weight"]], cfg.bias_weight * cfg.bias_base, out=out[3])
    np.multiply(t[row["served_was_lowest"]], cfg.charging_bonus, out=out[4])
    out[4] += t[row["charged_j"]] * 1e6
    np.add.reduce(out[:5], axis=0, out=out[5])
    return RewardTerms(out)
