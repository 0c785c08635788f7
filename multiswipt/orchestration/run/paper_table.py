"""Our evaluation figures beside the paper's Fig. 8 row (``multiswipt evaluate RUN --paper``).

The paper (IEEE IoT-J, DOI 10.1109/JIOT.2025.3574332, Fig. 8) reports, per algorithm, the mean
terminal energy, Jain's fairness index and the total energy over a 30 s episode, from one training
run, without saying whether the first two are final or time-mean values. So each of ours is given
both ways, on the held-out evaluation seeds and (with ``train.reset_seed``) on the training
episode, with the fairness figures a drained network cannot game and E_total taken apart.
"""

from __future__ import annotations

from typing import Any

#: Fig. 8: mean terminal energy (uJ), Jain fairness, total energy over 30 s (J).
PAPER_FIG8: dict[str, dict[str, float]] = {
    "sac_sk": {"energy_uj": 615.86, "jain": 0.981, "energy_total_j": 3821.03},
    "sac": {"energy_uj": 416.53, "jain": 0.594, "energy_total_j": 3930.28},
    "td3": {"energy_uj": 327.43, "jain": 0.627, "energy_total_j": 3844.83},
    "ddpg": {"energy_uj": 354.93, "jain": 0.598, "energy_total_j": 3853.87},
    "ppo": {"energy_uj": 15.58, "jain": 0.222, "energy_total_j": 3952.12},
}

#: (label, unit, our fleet figure, the paper's figure or None, per UAV)
ROWS: tuple[tuple[str, str, str, str | None, bool], ...] = (
    ("mean terminal energy, final", "uJ", "final_energy_uj", "energy_uj", False),
    ("mean terminal energy, time mean", "uJ", "mean_energy_uj", "energy_uj", False),
    ("Jain fairness, final", "", "final_jain", "jain", False),
    ("Jain fairness, time mean", "", "jain", "jain", False),
    ("Jain over energy above E_min, final", "", "final_jain_above_min", None, False),
    ("Jain over energy above E_min, time mean", "", "jain_above_min", None, False),
    ("terminals alive at the end (can pay an offload)", "share", "alive_share", None, False),
    ("total energy E_total over the episode", "J", "energy_total_j", "energy_total_j", True),
    ("E_total without UAV transmit energy", "J", "energy_total_no_tx_j", None, True),
    ("propulsion energy alone", "J", "energy_move_j", None, True),
)


def paper_rows(
    algorithm: str, n_uavs: int, columns: dict[str, dict[str, float]]
) -> list[dict[str, Any]]:
    """One row per figure: the paper's value for ``algorithm`` and ours per column
    (``{column name: fleet figures}``); energies per UAV."""
    paper = PAPER_FIG8.get(algorithm, {})
    rows = []
    for label, unit, ours, theirs, per_uav in ROWS:
        row: dict[str, Any] = {
            "figure": label,
            "unit": unit,
            "paper": paper.get(theirs) if theirs else None,
        }
        for name, fleet in columns.items():
            value = fleet[ours]
            row[name] = value / max(n_uavs, 1) if per_uav else value
        rows.append(row)
    return rows


def print_paper_table(console, algorithm: str, n_uavs: int, rows: list[dict[str, Any]]) -> None:
    from rich.table import Table

    where = f"Fig. 8 row '{algorithm}'" if algorithm in PAPER_FIG8 else "no Fig. 8 row"
    per = f", energies per UAV of {n_uavs}" if n_uavs > 1 else ""
    t = Table(
        title=f"{algorithm} beside the paper ({where}; final or time mean not stated there{per})"
    )
    names = [k for k in rows[0] if k not in ("figure", "unit", "paper")]
    for col in ("figure", "unit", "paper", *names):
        t.add_column(col, justify="left" if col == "figure" else "right", overflow="fold")
    for r in rows:
        cells = [_fmt(r["paper"]), *(_fmt(r[n]) for n in names)]
        t.add_row(r["figure"], r["unit"], *cells)
    console.print(t)


def _fmt(v: float | None) -> str:
    if v is None:
        return "-"
    return f"{v:.3f}" if abs(v) < 10 else f"{v:.2f}"
