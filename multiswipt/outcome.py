"""What one slot produced: the layout of the per-UAV outcome table, and ``SlotOutcome``.

The per-UAV figures of a slot are the rows of one ``(K, N)`` float table, in ``UAV_FIELDS`` order.
This module is the one home of that layout: the compiled kernel writes rows by the ``R_*``
constants below (plain module-level ints, which numba freezes into the compiled code as constants,
so ``out[R_SERVED, n]`` costs what ``out[3, n]`` does), and the world, rewards, metrics and env
infos read rows by the same names. Nobody indexes the table by a bare number.
"""

from __future__ import annotations

import numpy as np

#: Rows of the per-UAV table, in order (each also a ``SlotOutcome`` attribute of shape (N,)).
UAV_FIELDS: tuple[str, ...] = (
    "speed_mps",
    "heading_rad",
    "out_of_bound",
    "served",
    "served_index",
    "served_was_lowest",
    "served_weight",
    "served_distance_m",
    "downlink_bps",
    "uplink_bps",
    "harvest_w",
    "offload_s",
    "harvest_s",
    "info_s",
    "swipt_s",
    "timing_violation",
    "charged_j",
    "move_j",
    "uav_transmit_j",
    "uav_compute_j",
    "terminal_compute_j",
    "terminal_transmit_j",
    "total_j",
    "tasks_offloaded",
    "tasks_local",
    "tasks_dropped",
    "energy_objective_uj",
)
#: Row of each field by name.
ROW: dict[str, int] = {name: i for i, name in enumerate(UAV_FIELDS)}

# Row constants, one per field: ``R_`` + the field name in capitals (tests/test_world.py checks
# them).
R_SPEED_MPS = 0  # speed flown, clipped to [0, v_max]
R_HEADING_RAD = 1  # heading in [0, 2 pi)
R_OUT_OF_BOUND = 2  # the move was clipped by the flight region (flag)
R_SERVED = 3  # a terminal was served (flag)
R_SERVED_INDEX = 4  # padded index of the served terminal, -1 if none
R_SERVED_WAS_LOWEST = 5  # the served terminal had the lowest battery of its cluster (flag)
R_SERVED_WEIGHT = 6  # w_i of the served terminal, 0 if none
R_SERVED_DISTANCE_M = 7  # horizontal distance to the served terminal, -1 if none
R_DOWNLINK_BPS = 8  # R_down of the served link
R_UPLINK_BPS = 9  # R_up of the served link
R_HARVEST_W = 10  # EH rate E_u->i of the served terminal
R_OFFLOAD_S = 11  # tau_up
R_HARVEST_S = 12  # t_eh
R_INFO_S = 13  # t_id
R_SWIPT_S = 14  # tau_S
R_TIMING_VIOLATION = 15  # tau_up + tau_S > tau (flag)
R_CHARGED_J = 16  # dE_charge
R_MOVE_J = 17  # propulsion energy of the slot
R_UAV_TRANSMIT_J = 18  # E_u_tran
R_UAV_COMPUTE_J = 19  # E_u_com
R_TERMINAL_COMPUTE_J = 20  # sum over the cluster of local compute energy
R_TERMINAL_TRANSMIT_J = 21  # the served terminal's offloading energy
R_TOTAL_J = 22  # E_total
R_TASKS_OFFLOADED = 23  # count
R_TASKS_LOCAL = 24  # count
R_TASKS_DROPPED = 25  # count
R_ENERGY_OBJECTIVE_UJ = 26  # F_energy after the slot


#: Fields held as 0.0 / 1.0 in the table and read back as bool.
FLAG_FIELDS = frozenset({"out_of_bound", "served", "served_was_lowest", "timing_violation"})
#: Fields held as arrays of their own: the positions (N, 2), then the per-terminal ones (N, M).
ARRAY_FIELDS: tuple[str, ...] = (
    "position_m",
    "battery_before_j",
    "battery_j",
    "had_task",
    "offloaded",
    "local",
    "dropped",
    "mask",
)


class SlotOutcome:
    """Everything that happened in one slot.

    Per-UAV fields (N,) are rows of ``table`` (K, N), in ``UAV_FIELDS`` order (see the ``R_*``
    constants for what each holds); each is also an attribute (flags as bool, served_index as
    int). Per-terminal fields are (N, M): battery_before_j, battery_j, had_task, offloaded, local,
    dropped, mask; ``position_m`` is (N, 2).
    """

    __slots__ = (
        "slot",
        "position_m",
        "table",
        "battery_before_j",
        "battery_j",
        "had_task",
        "offloaded",
        "local",
        "dropped",
        "mask",
    )

    def __init__(
        self,
        slot: int,
        position_m: np.ndarray,
        table: np.ndarray,
        battery_before_j: np.ndarray,
        battery_j: np.ndarray,
        had_task: np.ndarray,
        offloaded: np.ndarray,
        local: np.ndarray,
        dropped: np.ndarray,
        mask: np.ndarray,
    ) -> None:
        self.slot = slot
        self.position_m = position_m
        self.table = table
        self.battery_before_j = battery_before_j
        self.battery_j = battery_j
        self.had_task = had_task
        self.offloaded = offloaded
        self.local = local
        self.dropped = dropped
        self.mask = mask

    def fields(self) -> dict[str, np.ndarray]:
        """Every field by name (per-UAV rows and per-terminal arrays)."""
        return {name: getattr(self, name) for name in (*UAV_FIELDS, *ARRAY_FIELDS)}


def _row_property(name: str, row: int) -> property:
    if name in FLAG_FIELDS:
        return property(lambda self: self.table[row] != 0.0)
    if name == "served_index":
        return property(lambda self: self.table[row].astype(np.int64))
    return property(lambda self: self.table[row])


for _name, _row in ROW.items():
    setattr(SlotOutcome, _name, _row_property(_name, _row))
