"""The per-slot reward of each UAV over its own cluster (paper eqs. (22)-(24))."""

from __future__ import annotations

import numpy as np

from multiswipt.config import RewardConfig
from multiswipt.outcome import (
    R_CHARGED_J,
    R_ENERGY_OBJECTIVE_UJ,
    R_OUT_OF_BOUND,
    R_SERVED_WAS_LOWEST,
    R_SERVED_WEIGHT,
    R_TOTAL_J,
    SlotOutcome,
)

#: Names of the reward terms, in the order they are summed.
TERMS = ("energy", "fairness", "out_of_bound", "bias", "charging")
# Rows of ``RewardTerms.stacked``: the terms in ``TERMS`` order, then the total.
T_ENERGY, T_FAIRNESS, T_OUT_OF_BOUND, T_BIAS, T_CHARGING, T_TOTAL = range(len(TERMS) + 1)


class RewardTerms:
    """Each term of r = -rho1 E_total + rho2 F_energy - R_bar [oob] + rho3 R_w + R_char, per UAV.

    ``stacked`` is (len(TERMS) + 1, N): the terms in ``TERMS`` order, then the total.
    """

    __slots__ = ("stacked",)

    def __init__(self, stacked: np.ndarray) -> None:
        self.stacked = stacked

    energy = property(lambda self: self.stacked[T_ENERGY], doc="-rho1 E_total (J)")
    fairness = property(
        lambda self: self.stacked[T_FAIRNESS], doc="rho2 F_energy (uJ), batteries after the slot"
    )
    out_of_bound = property(
        lambda self: self.stacked[T_OUT_OF_BOUND], doc="-R_bar when the move left the region"
    )
    bias = property(lambda self: self.stacked[T_BIAS], doc="rho3 R_b w_served")
    charging = property(
        lambda self: self.stacked[T_CHARGING],
        doc="dE_charge (uJ), + C if the lowest-energy terminal was served",
    )
    total = property(lambda self: self.stacked[T_TOTAL], doc="the reward r(t) of each UAV")

    def as_dict(self) -> dict[str, np.ndarray]:
        """Terms by name, plus ``total``."""
        return {**{t: self.stacked[i] for i, t in enumerate(TERMS)}, "total": self.total}


def reward_terms(outcome: SlotOutcome, cfg: RewardConfig) -> RewardTerms:
    """The reward terms of one slot for every UAV, each over its own cluster."""
    t = outcome.table
    out = np.empty((len(TERMS) + 1, t.shape[1]))
    np.multiply(t[R_TOTAL_J], -cfg.energy_weight, out=out[T_ENERGY])
    np.multiply(t[R_ENERGY_OBJECTIVE_UJ], cfg.fairness_weight, out=out[T_FAIRNESS])
    np.multiply(t[R_OUT_OF_BOUND], -cfg.out_of_bound_penalty, out=out[T_OUT_OF_BOUND])
    # The served weight and the charged energy are 0 in a slot without service.
    np.multiply(t[R_SERVED_WEIGHT], cfg.bias_weight * cfg.bias_base, out=out[T_BIAS])
    np.multiply(t[R_SERVED_WAS_LOWEST], cfg.charging_bonus, out=out[T_CHARGING])
    out[T_CHARGING] += t[R_CHARGED_J] * 1e6
    np.add.reduce(out[:T_TOTAL], axis=0, out=out[T_TOTAL])
    return RewardTerms(out)
