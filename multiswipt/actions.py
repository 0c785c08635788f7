"""How an agent's action a in [-1, 1]^2 codes a UAV's motion of one slot, and back.

Both codings reach the same motions, the paper's: a speed in [0, v_max] and any heading.

* ``polar`` (the paper's MDP): v = (a0 + 1) / 2 v_max, theta = (a1 + 1) pi. Heading 0 and 2 pi lie
  at the two ends of a1, so "fly east" is a discontinuity a network must learn around.
* ``velocity``: a is the velocity over v_max, v = v_max min(1, |a|), theta = atan2(a1, a0). The
  action that reaches a point d metres away within one slot is then d / (v_max tau), linear in
  the rich observation's relative positions. The square's corners (|a| > 1) fly at v_max.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

ActionMode = Literal["polar", "velocity"]
#: The codings, for the scenario schema and the CLI.
ACTION_MODES: tuple[str, ...] = ("polar", "velocity")


def motion_from_action(
    action: np.ndarray, mode: ActionMode, max_speed_mps: float
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) actions (clipped to [-1, 1]) -> speeds (m/s) and headings (rad, in [0, 2 pi])."""
    a = np.minimum(np.maximum(np.asarray(action, dtype=float).reshape(-1, 2), -1.0), 1.0)
    if mode == "polar":
        return (a[:, 0] + 1.0) * (0.5 * max_speed_mps), (a[:, 1] + 1.0) * np.pi
    if mode == "velocity":
        speed = np.minimum(np.hypot(a[:, 0], a[:, 1]), 1.0) * max_speed_mps
        return speed, np.mod(np.arctan2(a[:, 1], a[:, 0]), 2.0 * np.pi)
    raise ValueError(f"action.mode: unknown coding {mode!r} (expected one of {ACTION_MODES})")


def action_from_motion(
    speed_mps: np.ndarray, heading_rad: np.ndarray, mode: ActionMode, max_speed_mps: float
) -> np.ndarray:
    """Speeds in [0, v_max] and headings in [0, 2 pi) -> (N, 2) float32 actions in [-1, 1]."""
    v = np.asarray(speed_mps, dtype=float).reshape(-1) / max_speed_mps
    theta = np.asarray(heading_rad, dtype=float).reshape(-1)
    if mode == "polar":
        a = np.stack([2.0 * v - 1.0, theta / np.pi - 1.0], axis=1)
    elif mode == "velocity":
        a = np.stack([v * np.cos(theta), v * np.sin(theta)], axis=1)
    else:
        raise ValueError(f"action.mode: unknown coding {mode!r} (expected one of {ACTION_MODES})")
    return np.clip(a, -1.0, 1.0).astype(np.float32)
