"""A beam search over the real simulator that knows the episode's task arrivals: ``oracle``.

The clusters are independent (no UAV's move changes another's outcome), so each UAV plans alone,
and all UAVs plan together as rows of one planning world (``World.take``). At each slot every
state of a UAV's beam tries every move of the move set for one slot; each child is then finished
with the base rule (``rollout``, the heuristic ``triage``) to the horizon on the same planning
world, and scored by its whole episode's return: what it earned so far, this slot's reward and the
rule's rollout. The ``beam_width`` best distinct children per UAV make the next beam. The best
whole trajectory seen anywhere is the plan.

Why it is never below the rule: the root's children include the rule's own move, whose score is
the rule's own episode, and the plan is the best trajectory scored. Why it is not an optimum: the
search sees only the moves of its set, one slot deep from each beam state, and judges each by the
rule's continuation. It is an upper *reference*, privileged (it reads the future task arrivals,
which no observation shows), not a deployable policy and not a proven bound.

Work per episode and UAV: about ``beam_width x moves x T^2 / 2`` row-slots of the world, all
UAVs and children in one vectorised step (the numba slot kernel), so the figure of
``docs/BASELINES.md`` holds for fleets of any size per UAV.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import Field, model_validator

from multiswipt import physics as ph
from multiswipt.actions import ActionMode, action_from_motion
from multiswipt.scenario_input import _shown
from multiswipt.schema import _field_error, _Section

# Like the heuristics, the planner reads a ``World`` through duck typing (``take``, ``set_state``,
# ``step``, ``action_to_motion``), so it sits below the schema that lists it.
World = Any
#: The search's defaults (``eval.oracle``), chosen by the beam-width table of docs/BASELINES.md.
DEFAULT_BEAM_WIDTH = 16
MAX_BEAM_WIDTH = 64
DEFAULT_SPEEDS: tuple[str, ...] = ("max",)
#: Speeds by name: v_max, and the speed of least propulsion power.
SPEED_NAMES = ("max", "economy")
#: Return differences below this (reward units) are ties.
SCORE_RESOLUTION = 1e-3


def clear_best(gain: np.ndarray, valid: np.ndarray, z: float, fallback: np.ndarray) -> np.ndarray:
    """(N,) each row's choice of best mean gain ``gain`` (N, C, K samples, against the
    fallback's move on the same futures) among the ``valid`` (N, C) choices whose gain exceeds
    ``z`` standard errors; else ``fallback``. The ``z`` test keeps the maximum over tens of
    noisy means from choosing luck."""
    k = gain.shape[2]
    mean = gain.mean(axis=2)
    error = gain.std(axis=2, ddof=1) / np.sqrt(k) if k > 1 else np.zeros_like(mean)
    clear = valid & (mean - z * error > SCORE_RESOLUTION)
    best = np.argmax(np.where(clear, mean, -np.inf), axis=1)
    return np.where(clear.any(axis=1), best, fallback)


#: A rule that acts for every row of a world: ``rollout(world) -> (N, 2)`` float32 actions.
Rollout = Callable[[World], np.ndarray]
#: Each row's reward of a slot from the slot's outcome: ``slot_reward(outcome) -> (N,)``.
SlotReward = Callable[[Any], np.ndarray]


def economy_speed_mps(p: Any) -> float:
    """The speed of least propulsion power P(v) in [0, v_max] (eq. (12); about 10.2 m/s with the
    paper's rotor): on a 0.001 m/s grid, which is finer than any action's float32 resolution."""
    v = np.linspace(0.0, p.max_speed_mps, int(p.max_speed_mps * 1000) + 1)
    power = ph.propulsion_power_w(
        v,
        p.blade_power_w,
        p.induced_power_w,
        p.tip_speed_mps,
        p.hover_induced_velocity_mps,
        p.fuselage_drag_ratio,
        p.air_density_kg_m3,
        p.rotor_solidity,
        p.rotor_disc_area_m2,
    )
    return float(v[int(np.argmin(power))])


@dataclass(frozen=True)
class MoveSet:
    """The moves each beam state tries for one slot.

    ``rule``: the rollout rule's own move. ``hover``: stay (speed 0). ``speeds_mps``: for each
    speed, "fly at it towards terminal k" for every terminal k of the cluster (arriving exactly
    when closer than one slot's flight)."""

    rule: bool = True
    hover: bool = True
    speeds_mps: tuple[float, ...] = ()

    def count(self, width: int) -> int:
        """Moves per beam state for clusters padded to ``width`` terminals."""
        return int(self.rule) + int(self.hover) + width * len(self.speeds_mps)


def move_actions(
    world: World, moves: MoveSet, rollout: Rollout, mode: ActionMode
) -> tuple[np.ndarray, np.ndarray]:
    """Every move of ``moves`` for every row: actions (N, C, 2) float32 and validity (N, C)
    (a move towards a padding slot is not a move)."""
    p = world.physics
    n, m = world.n_uavs, world.width
    acts, valid = [], []
    if moves.rule:
        acts.append(rollout(world)[:, None, :])
        valid.append(np.ones((n, 1), dtype=bool))
    if moves.hover:
        acts.append(action_from_motion(np.zeros(n), np.zeros(n), mode, p.max_speed_mps)[:, None, :])
        valid.append(np.ones((n, 1), dtype=bool))
    if moves.speeds_mps:
        diff = world.terminal_xy_m - world.position_m[:, None, :]  # (N, M, 2)
        dist = np.hypot(diff[..., 0], diff[..., 1])
        heading = np.mod(np.arctan2(diff[..., 1], diff[..., 0]), 2.0 * np.pi)
        for cap in moves.speeds_mps:
            speed = np.minimum(min(cap, p.max_speed_mps), dist / p.slot_s)
            a = action_from_motion(speed.ravel(), heading.ravel(), mode, p.max_speed_mps)
            acts.append(a.reshape(n, m, 2))
            valid.append(world.mask)
    return np.concatenate(acts, axis=1), np.concatenate(valid, axis=1)


def _finish(
    world: World, rollout: Rollout, reward: SlotReward, mode: ActionMode, horizon: int
) -> tuple[np.ndarray, np.ndarray]:
    """Run ``rollout`` on ``world`` from its slot to the horizon: each row's summed reward and the
    actions taken, (S, N, 2)."""
    total = np.zeros(world.n_uavs)
    taken = np.zeros((horizon - world.slot, world.n_uavs, 2), dtype=np.float32)
    for k in range(taken.shape[0]):
        a = rollout(world)
        taken[k] = a
        total += reward(world.step(*world.action_to_motion(a, mode)))
    return total, taken


def _distinct_best(score: np.ndarray, state: np.ndarray, width: int) -> np.ndarray:
    """Indices of the ``width`` highest scores whose states differ (ties: the lower index)."""
    order = np.argsort(-score, kind="stable")
    order = order[np.isfinite(score[order])]
    _, first = np.unique(state[order], axis=0, return_index=True)
    return order[np.sort(first)[:width]]


def plan_episode(
    world: World,
    rollout: Rollout,
    reward: SlotReward,
    mode: ActionMode,
    beam_width: int,
    moves: MoveSet,
) -> tuple[np.ndarray, np.ndarray]:
    """The best action sequence found for every UAV from the world's current state to the horizon.

    Returns (actions (S, N, 2) float32 in the env's coding, S = slots left; each UAV's planned
    return over those slots). ``world`` itself is not changed.
    """
    n, m, t0 = world.n_uavs, world.width, world.slot
    horizon = world.physics.horizon_slots
    steps = horizon - t0
    b = int(beam_width)
    c = moves.count(m)
    beam_world = world.take(np.repeat(np.arange(n), b))  # rows (UAV, beam)
    child_world = world.take(np.repeat(np.arange(n), b * c))  # rows (UAV, beam, move)
    pos = np.repeat(world.position_m[:, None], b, axis=1)  # (N, B, 2)
    bat = np.repeat(world.battery_j[:, None], b, axis=1)  # (N, B, M)
    alive = np.zeros((n, b), dtype=bool)
    alive[:, 0] = True
    earned = np.zeros((n, b))  # return of each beam state's prefix
    history = np.zeros((n, b, 0, 2), dtype=np.float32)  # its actions so far
    best, best_key = np.full(n, -np.inf), np.full(n, -np.inf)
    best_actions = np.zeros((steps, n, 2), dtype=np.float32)
    for t in range(t0, horizon):
        beam_world.set_state(t, pos.reshape(n * b, 2), bat.reshape(n * b, m))
        acts, valid = move_actions(beam_world, moves, rollout, mode)  # (N*B, C, 2), (N*B, C)
        valid = valid.reshape(n, b, c) & alive[..., None]
        child_world.set_state(
            t,
            np.repeat(pos.reshape(n * b, 2), c, axis=0),
            np.repeat(bat.reshape(n * b, m), c, axis=0),
        )
        first = acts.reshape(n * b * c, 2)
        r = reward(child_world.step(*child_world.action_to_motion(first, mode)))
        child_pos, child_bat = child_world.position_m.copy(), child_world.battery_j.copy()
        rest, rest_actions = _finish(child_world, rollout, reward, mode, horizon)
        # Scores rounded to SCORE_RESOLUTION: a tie from float32 action rounding (the codings
        # of one motion differ by about 1e-6 m) is broken by the move's order, the same in any
        # coding.
        exact = (earned[..., None] + (r + rest).reshape(n, b, c)).reshape(n, b * c)
        flat = np.where(valid.reshape(n, b * c), np.round(exact / SCORE_RESOLUTION), -np.inf)
        # The best whole trajectory so far, per UAV: its prefix, this move, the rule's rollout.
        top = np.argmax(flat, axis=1)
        better = flat[np.arange(n), top] > best_key
        for u in np.flatnonzero(better):
            k = int(top[u])
            row = u * b * c + k
            best_key[u], best[u] = flat[u, k], exact[u, k]
            best_actions[: t - t0, u] = history[u, k // c]
            best_actions[t - t0, u] = first[row]
            best_actions[t - t0 + 1 :, u] = rest_actions[:, row]
        if t + 1 == horizon:
            break
        # The next beam: each UAV's best distinct children (their state after this slot).
        # States that differ by less than a millimetre and a nano-joule are one state.
        child_state = np.concatenate(
            [np.round(child_pos / 1e-3), np.round(child_bat / 1e-9)], axis=1
        ).reshape(n, b * c, 2 + m)
        new_pos, new_bat = np.zeros_like(pos), np.zeros_like(bat)
        new_alive = np.zeros_like(alive)
        new_earned = np.zeros_like(earned)
        new_history = np.zeros((n, b, t - t0 + 1, 2), dtype=np.float32)
        for u in range(n):  # a few calls per UAV and slot; the heavy work is the stepping above
            keep = _distinct_best(flat[u], child_state[u], b)
            j = np.arange(keep.size)
            rows = u * b * c + keep
            new_pos[u, j], new_bat[u, j] = child_pos[rows], child_bat[rows]
            new_alive[u, j] = True
            new_earned[u, j] = earned[u, keep // c] + r[rows]
            new_history[u, j, :-1] = history[u, keep // c]
            new_history[u, j, -1] = first[rows]
        pos, bat, alive, earned, history = new_pos, new_bat, new_alive, new_earned, new_history
    return best_actions, best


def speeds_of(p: Any, names: Sequence[float | str]) -> tuple[float, ...]:
    """Speeds in m/s from the settings' names (``max``: v_max; ``economy``: the speed of least
    propulsion power) and numbers (m/s, at most v_max)."""
    out = []
    for s in names:
        if s == "max":
            out.append(p.max_speed_mps)
        elif s == "economy":
            out.append(economy_speed_mps(p))
        else:
            out.append(min(float(s), p.max_speed_mps))
    return tuple(dict.fromkeys(out))


class OracleConfig(_Section):
    """``eval.oracle``: the search of the ``oracle`` reference (``plan_episode``). Each beam state
    tries triage's own move (always, so the oracle is never below triage), hover, and "fly to
    terminal k" at each speed, each finished by triage with the episode's task arrivals known."""

    beam_width: int = Field(
        DEFAULT_BEAM_WIDTH,
        ge=1,
        le=MAX_BEAM_WIDTH,
        description="states kept per UAV and slot",
    )
    hover: bool = Field(True, description="try hovering in place")
    speeds: list[float | str] = Field(
        default_factory=lambda: list(DEFAULT_SPEEDS),
        min_length=0,
        max_length=4,
        description="cruise speeds of the fly-to-terminal moves: m/s, max (v_max) or economy "
        "(the speed of least propulsion power)",
    )

    @model_validator(mode="after")
    def _check(self) -> OracleConfig:
        for v in self.speeds:
            if isinstance(v, str) and v not in SPEED_NAMES:
                raise _field_error(
                    "speeds",
                    f"{_shown(v)} is not a speed (a number of m/s, or one of "
                    f"{', '.join(SPEED_NAMES)})",
                )
            if not isinstance(v, str) and not 0 < v <= 1000:
                raise _field_error("speeds", f"{v!r} m/s is not a speed in (0, 1000]")
        return self
