"""What both environments share: a world, its observations, rewards, infos and episode metrics.

The single-UAV gymnasium env and the PettingZoo fleet env are thin faces over one ``FleetCore``,
so with one UAV they produce the same numbers step for step.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from multiswipt.actions import action_from_motion
from multiswipt.config import Scenario
from multiswipt.metrics import EpisodeMetrics
from multiswipt.network import Network, build_network, build_world
from multiswipt.outcome import ROW, UAV_FIELDS, SlotOutcome
from multiswipt.reward import T_TOTAL, TERMS, reward_terms

#: Scalar info keys of every slot, per UAV: the world's per-UAV fields, then the reward terms.
INFO_KEYS = (
    *(k for k in UAV_FIELDS if k != "served_index"),
    *(f"reward_{t}" for t in TERMS),
    "reward",
)
_INFO_ROWS = np.array([ROW[k] for k in UAV_FIELDS if k != "served_index"])
_INFO_INDEX = {k: i for i, k in enumerate(INFO_KEYS)}
#: Global values at the head of the rich observation: time left, own position (x, y).
RICH_GLOBALS = 3
#: Features per terminal slot in the rich observation (``observation.rank`` appends "rank",
#: ``observation.triage`` then "triage").
RICH_TERMINAL_FEATURES = ("dx", "dy", "battery", "task", "present")
#: Goals of ``FleetCore.action_for_goal`` besides a terminal index.
RULE_MOVE, HOVER = -1, -2


def rich_terminal_features(observation: Any) -> tuple[str, ...]:
    """The features of one terminal slot of the rich observation (``observation``: the
    scenario's ``observation`` section)."""
    extra = ("rank",) * bool(observation.rank) + ("triage",) * bool(observation.triage)
    return (*RICH_TERMINAL_FEATURES, *extra)


class Breakdown(Mapping):
    """``info["breakdown"]``: one UAV's figures of a slot (``INFO_KEYS``) as a read-only mapping
    of floats; ``dict(b)`` copies it. It is a view of the step's info table, so a 64-UAV step
    builds no dictionaries."""

    __slots__ = ("_row",)

    def __init__(self, row: np.ndarray) -> None:
        self._row = row

    def __getitem__(self, key: str) -> float:
        return float(self._row[_INFO_INDEX[key]])

    def __iter__(self) -> Iterator[str]:
        return iter(INFO_KEYS)

    def __len__(self) -> int:
        return len(INFO_KEYS)

    def __repr__(self) -> str:
        return f"Breakdown({dict(self)!r})"


class FleetCore:
    """N UAVs over their clusters: reset, step on agent actions, observations, rewards, infos."""

    def __init__(
        self, scenario: Scenario, network: Network | None = None, clusters: np.ndarray | None = None
    ) -> None:
        self.scenario = scenario
        self.network = network if network is not None else build_network(scenario)
        pad = scenario.observation.max_terminals
        self.world = build_world(scenario, self.network, clusters, pad_to=pad)
        self.n_uavs = self.world.n_uavs
        self.cluster_ids = self.world.cluster_ids
        self._cluster_list = self.cluster_ids.tolist()
        regions = self.world.regions_m
        self.region_centre_m = 0.5 * (regions[:, :2] + regions[:, 2:])
        self.region_half_m = np.maximum(0.5 * (regions[:, 2:] - regions[:, :2]), 1e-9)
        # One length scale for the whole fleet (all clusters, even when simulating a subset), so a
        # shared policy sees metres the same way everywhere.
        all_regions = self.network.partition.regions_m
        self.rich_scale_m = float(
            max(np.max(0.5 * (all_regions[:, 2:] - all_regions[:, :2])), 1e-9)
        )
        self._bind_rows()
        self.mode = scenario.observation.mode
        self.order = scenario.observation.order
        self.features = rich_terminal_features(scenario.observation)
        #: the coding of actions (``multiswipt.actions``); heuristics code their motions in it
        self.action_mode = scenario.action.mode
        self.observation_space = self._make_observation_space()
        #: ``action.snap: slot``: the action scores the anchor and every terminal slot
        self.pointer = scenario.action.snap == "slot"
        width = 1 + self.world.width if self.pointer else 2
        self.action_space = spaces.Box(-1.0, 1.0, shape=(width,), dtype=np.float32)
        #: ``action.residual``: the rule an agent's action is added to (None: the action is the
        #: motion), and the action's weight
        self.residual = None if scenario.action.residual == "none" else scenario.action.residual
        self.residual_scale = float(scenario.action.residual_scale)
        #: ``action.snap: terminal``: the action aims at a point, the UAV flies to the terminal
        #: nearest it
        self.snap = scenario.action.snap == "terminal"
        p = scenario.physics
        #: a terminal below this battery cannot pay for an offload even at the best link
        self.alive_j = p.battery_min_j + p.reserve_j + self.world.best_offload_j
        self.metrics = self._new_metrics()
        self.last_outcome: SlotOutcome | None = None
        self.rng: np.random.Generator | None = None
        self.trails: list[np.ndarray] = []

    def _bind_rows(self) -> None:
        """What the core derives from its world's rows: the padding mask as a factor and the
        served terminal's global index lookup."""
        w = self.world
        self._mask3 = w.mask[..., None].astype(float)
        self._index_ext = np.concatenate([w.index, np.full((w.n_uavs, 1), -1)], axis=1).ravel()
        self._index_base = np.arange(w.n_uavs) * (w.width + 1)

    def _new_metrics(self) -> EpisodeMetrics:
        return EpisodeMetrics(self.n_uavs, self.scenario.physics.battery_min_j, self.alive_j)

    # -- spaces and observations ----------------------------------------------------------------
    def _make_observation_space(self) -> spaces.Box:
        if self.mode == "paper":
            return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        m, extra = self.world.width, len(self.features) - len(RICH_TERMINAL_FEATURES)
        low = np.concatenate(
            [[0.0, -1.0, -1.0], np.tile([-2.0, -2.0, 0.0, 0.0, 0.0] + [0.0] * extra, m)]
        )
        high = np.concatenate(
            [[1.0, 1.0, 1.0], np.tile([2.0, 2.0, 1.0, 1.0, 1.0] + [1.0] * extra, m)]
        )
        return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)

    def observations(self) -> np.ndarray:
        """(N, obs_dim) float32 observations of every UAV."""
        w = self.world
        if self.mode == "paper":
            # The paper's state (x_u, y_u), scaled to [-1, 1] over the UAV's own region.
            return ((w.position_m - self.region_centre_m) / self.region_half_m).astype(np.float32)
        # Rich: [time left, own position in the region, then per terminal slot
        # (dx, dy) / scale, battery / E_max, task flag, present flag], zero for padding slots.
        n, m, f = self.n_uavs, w.width, len(self.features)
        obs = np.empty((n, RICH_GLOBALS + f * m), dtype=np.float32)
        obs[:, 0] = 1.0 - w.slot / w.physics.horizon_slots
        obs[:, 1:3] = (w.position_m - self.region_centre_m) / self.region_half_m
        feats = obs[:, 3:].reshape(n, m, f)
        rel = (w.terminal_xy_m - w.position_m[:, None, :]) * (self._mask3 / self.rich_scale_m)
        feats[..., :2] = np.minimum(np.maximum(rel, -2.0), 2.0)
        feats[..., 2] = w.battery_j * (1.0 / w.physics.battery_max_j)
        feats[..., 3] = w.tasks
        feats[..., 4] = w.mask
        if "rank" in self.features:
            # Battery rank in the cluster over its size minus one: 0 is the lowest (the terminal
            # whose service earns the charging bonus C), 1 the highest; 0 for padding.
            by_battery = np.argsort(np.where(w.mask, w.battery_j, np.inf), axis=1, kind="stable")
            rank = np.empty((n, m))
            np.put_along_axis(rank, by_battery, np.arange(m, dtype=float)[None, :], axis=1)
            size = np.maximum(w.mask.sum(axis=1, keepdims=True) - 1, 1)
            feats[..., self.features.index("rank")] = np.where(w.mask, rank / size, 0.0)
        if "triage" in self.features:
            # 1 on the terminal ``triage`` would fly to now (none when it would hover): what the
            # anchored snap's zero action does, so an offset from it reads as a choice
            from multiswipt.heuristics import triage_targets

            target = triage_targets(w)
            flag = feats[..., self.features.index("triage")]
            flag[:] = 0.0
            rows = np.flatnonzero(target >= 0)
            flag[rows, target[rows]] = 1.0
        if self.order != "index":
            feats[:] = np.take_along_axis(feats, self.slot_order()[..., None], axis=1)
        return obs

    def slot_order(self) -> np.ndarray:
        """(N, width) terminal slots in the rich observation's order (``observation.order``).

        ``battery``: lowest battery first. ``servable``: first the terminals that can pay for an
        offload at the best link (battery >= ``alive_j``), lowest battery first, then the others,
        lowest first. Padding is last in both. The neediest terminal then sits in slot 0 whatever
        its index, so a shared policy need not learn an argmin over slots.
        """
        w = self.world
        key = w.battery_j.copy()
        if self.order == "servable":
            # Batteries are at most E_max: 2 E_max moves the unservable behind every servable one.
            key += np.where(w.battery_j < self.alive_j, 2.0 * w.physics.battery_max_j, 0.0)
        key[~w.mask] = np.inf
        return np.argsort(key, axis=1, kind="stable")

    # -- episode --------------------------------------------------------------------------------
    def reset(self, key: int) -> np.ndarray:
        """Start an episode from an episode key; returns the observations."""
        self.world.reset(key)
        self.metrics = self._new_metrics()
        self.last_outcome = None
        return self.observations()

    def slot_reward(self, outcome: SlotOutcome) -> np.ndarray:
        """(N,) reward of each row of a slot's outcome (of this world or of a planning copy)."""
        return reward_terms(outcome, self.scenario.reward).stacked[T_TOTAL]

    def coded_motion(self, actions: np.ndarray) -> np.ndarray:
        """(N, 2) agent actions -> the motions flown, coded in ``action_mode``.

        With ``action.residual: triage`` (residual policy learning) the motion is ``triage``'s
        velocity at this state plus ``residual_scale`` times the agent's action, clipped like any
        action; with ``action.snap: terminal`` the flight to the terminal the action points at;
        otherwise the action itself.
        """
        if self.snap:
            return self._snapped(actions)
        if self.pointer:
            return self._pointed(actions)
        if self.residual is None:
            return actions
        from multiswipt.heuristics import triage_actions

        a = np.asarray(actions, dtype=float).reshape(self.n_uavs, 2)
        return triage_actions(self.world, self.action_mode) + self.residual_scale * a

    def _snapped(self, actions: np.ndarray) -> np.ndarray:
        """``action.snap: terminal``: the point the action's motion would reach in one slot picks
        the nearest terminal of the UAV's cluster, and the UAV flies straight at it (at up to
        v_max, arriving exactly when it is within v_max tau). The beam is a few metres wide, so
        an action need only point at a terminal, not hit it.

        With ``action.residual: triage`` as well (the anchored snap) the point is ``triage``'s
        goal (its target terminal, or the UAV's own position where it would hover) moved by
        ``residual_scale`` times that motion, and the goal itself is one of the candidates: the
        zero action flies exactly ``triage``, a small one stays with it, and a larger one names
        another terminal."""
        from multiswipt.heuristics import move_towards, triage_goal_m

        w, p = self.world, self.world.physics
        rows = np.arange(self.n_uavs)
        speed, heading = w.action_to_motion(actions, self.action_mode)
        step_m = (speed * p.slot_s)[:, None] * np.stack([np.cos(heading), np.sin(heading)], 1)
        candidates, valid = w.terminal_xy_m, w.mask
        if self.residual is None:
            aim = w.position_m + step_m
        else:
            anchor = triage_goal_m(w)
            aim = anchor + self.residual_scale * step_m
            candidates = np.concatenate([candidates, anchor[:, None, :]], axis=1)
            valid = np.concatenate([valid, np.ones((self.n_uavs, 1), dtype=bool)], axis=1)
        gap = np.sum((candidates - aim[:, None, :]) ** 2, axis=2)
        nearest = np.argmin(np.where(valid, gap, np.inf), axis=1)
        goal = candidates[rows, nearest]
        return move_towards(w.position_m, goal, p.max_speed_mps, p.slot_s, mode=self.action_mode)

    def choice_slots(self) -> np.ndarray:
        """(N, width) the terminal (padded index) in each slot of the observation."""
        if self.order == "index":
            return np.broadcast_to(np.arange(self.world.width), self.world.mask.shape)
        return self.slot_order()

    def choice_mask(self, slots: np.ndarray | None = None) -> np.ndarray:
        """(N, 1 + width) bool: which pointer choices (``action.snap: slot``) name a goal now:
        the anchor (choice 0) always, choice 1 + j where observation slot j holds a terminal
        (``slots``: ``choice_slots()``, when the caller has it already)."""
        slots = self.choice_slots() if slots is None else slots
        rows = np.arange(self.n_uavs)[:, None]
        anchor = np.ones((self.n_uavs, 1), dtype=bool)
        return np.concatenate([anchor, self.world.mask[rows, slots]], axis=1)

    def _pointed(self, actions: np.ndarray) -> np.ndarray:
        """``action.snap: slot``: the action scores 1 + width choices: choice 0 the anchor
        (``triage``'s goal with ``action.residual: triage``, else the UAV's own position: hover)
        and choice 1 + j the terminal in observation slot j. The UAV flies straight at the goal
        of the best-scored choice among the anchor and the present terminals (the first of a
        tie, so the zero action flies the anchor), as the snap flies its terminal."""
        from multiswipt.heuristics import move_towards, triage_goal_m

        w, p = self.world, self.world.physics
        terminal = self.pointed_terminals(actions)
        anchor = w.position_m if self.residual is None else triage_goal_m(w)
        chosen = w.terminal_xy_m[np.arange(self.n_uavs), np.maximum(terminal, 0)]
        goal = np.where((terminal >= 0)[:, None], chosen, anchor)
        return move_towards(w.position_m, goal, p.max_speed_mps, p.slot_s, mode=self.action_mode)

    def pointer_choices(self, actions: np.ndarray, slots: np.ndarray | None = None) -> np.ndarray:
        """(N,) the choice each pointer action (``action.snap: slot``) makes: its best-scored
        valid one (the first of a tie), 0 the anchor, 1 + j the terminal in observation slot j."""
        scores = np.asarray(actions, dtype=float).reshape(self.n_uavs, 1 + self.world.width)
        return np.argmax(np.where(self.choice_mask(slots), scores, -np.inf), axis=1)

    def pointed_terminals(self, actions: np.ndarray) -> np.ndarray:
        """(N,) the padded terminal each pointer action (``action.snap: slot``) names: that of
        its best-scored valid choice (the first of a tie), -1 for choice 0, the anchor."""
        slots = self.choice_slots()
        return self.chosen_terminals(self.pointer_choices(actions, slots), slots)

    def chosen_terminals(self, choice: np.ndarray, slots: np.ndarray | None = None) -> np.ndarray:
        """(N,) the padded terminal of each pointer choice (1 + j: observation slot j's), -1 for
        choice 0, the anchor."""
        slots = self.choice_slots() if slots is None else slots
        terminal = slots[np.arange(self.n_uavs), np.maximum(choice - 1, 0)]
        return np.where(choice > 0, terminal, -1)

    def view(self, world: Any, rows: np.ndarray) -> FleetCore:
        """This core over ``world``, a planning copy of its world whose row r is UAV ``rows[r]``
        (``World.take``): the observations, choices and coding of actions of the copy's rows are
        what those UAVs would see and fly in its state. For planning only: it keeps no metrics."""
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        view = copy.copy(self)
        view.world, view.n_uavs = world, int(world.n_uavs)
        view.cluster_ids = self.cluster_ids[rows]
        view._cluster_list = view.cluster_ids.tolist()
        view.region_centre_m = self.region_centre_m[rows]
        view.region_half_m = self.region_half_m[rows]
        view._bind_rows()
        view.metrics, view.last_outcome, view.trails = None, None, []
        return view

    def action_for_goal(self, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N,) goals -> (N, 2) agent actions that fly them, and (N,) whether each flies its goal
        exactly. A goal is a padded terminal index (straight at it at up to v_max), ``RULE_MOVE``
        (the anchor rule's move, ``triage``'s where there is no anchor) or ``HOVER``: the inverse
        of ``coded_motion`` for these moves, which records a rule's episodes in the agent's
        action space (``multiswipt.demonstrations``).

        Where the action space cannot fly a goal (the anchored snap reaches the terminals within
        ``residual_scale`` of a slot's flight of the anchor, a residual is clipped to [-1, 1])
        the action is the nearest it has, and not exact."""
        from multiswipt.heuristics import move_towards, triage_actions, triage_goal_m

        w, p = self.world, self.world.physics
        rows = np.arange(self.n_uavs)
        goal = np.asarray(goal, dtype=np.int64).reshape(self.n_uavs)
        # the rule's goal only where a move or the anchor needs it: a rule-free coding of other
        # goals (hover, a terminal) computes no rule
        ruled = (goal == RULE_MOVE).any() or (self.snap and self.residual is not None)
        rule_xy = triage_goal_m(w) if ruled else w.position_m
        goal_xy = np.where(
            (goal >= 0)[:, None], w.terminal_xy_m[rows, np.maximum(goal, 0)], w.position_m
        )
        goal_xy = np.where((goal == RULE_MOVE)[:, None], rule_xy, goal_xy)
        mode, v_max = self.action_mode, p.max_speed_mps
        motion = move_towards(w.position_m, goal_xy, v_max, p.slot_s, mode=mode)
        if self.pointer:
            # the terminal's slot; the anchor for the rule's move (and for hover without one)
            at = np.argmax(self.choice_slots() == np.maximum(goal, 0)[:, None], axis=1)
            choice = np.where(goal >= 0, 1 + at, 0)
            actions = np.zeros((self.n_uavs, 1 + w.width), dtype=np.float32)
            actions[rows, choice] = 1.0
        elif self.snap:
            anchored = self.residual is not None
            base = rule_xy if anchored else w.position_m
            step_m = (goal_xy - base) / (self.residual_scale if anchored else 1.0)
            speed = np.minimum(np.hypot(step_m[:, 0], step_m[:, 1]) / p.slot_s, v_max)
            heading = np.mod(np.arctan2(step_m[:, 1], step_m[:, 0]), 2.0 * np.pi)
            actions = action_from_motion(speed, heading, mode, v_max)
        elif self.residual is None:
            actions = motion
        else:
            rule = triage_actions(w, mode)
            a = np.where((goal == RULE_MOVE)[:, None], 0.0, (motion - rule) / self.residual_scale)
            actions = np.clip(a, -1.0, 1.0).astype(np.float32)
        exact = np.all(np.abs(self.coded_motion(actions) - motion) <= 1e-5, axis=1)
        return actions, exact

    def step(
        self, actions: np.ndarray, coded: bool = False
    ) -> tuple[np.ndarray, np.ndarray, bool, np.ndarray]:
        """Apply (N, 2) agent actions (``coded``: motions already coded in ``action_mode``, as the
        heuristics give them); returns (observations, rewards, truncated, info table (N, K))."""
        motion = actions if coded else self.coded_motion(actions)
        speed, heading = self.world.action_to_motion(motion, self.action_mode)
        outcome = self.world.step(speed, heading)
        terms = reward_terms(outcome, self.scenario.reward)
        self.metrics.add(outcome, terms)
        self.last_outcome = outcome
        self.trails.append(outcome.position_m)
        rewards = terms.stacked
        table = np.concatenate([outcome.table[_INFO_ROWS], rewards]).T
        return self.observations(), rewards[T_TOTAL], self.world.done, table

    def infos(self, table: np.ndarray | None) -> list[dict]:
        """One info dict per UAV: cluster id, slot, served terminal, batteries and the breakdown.

        After a step, ``info["breakdown"]`` is a ``Breakdown``, a mapping of floats with one key
        per ``INFO_KEYS`` entry (rates, harvest, timing, every energy term, every reward term and
        the reward); the infos of ``reset`` have none (no slot has run). After the last slot
        ``info["episode_metrics"]`` holds the cluster's episode figures (not
        ``episode``: gymnasium's and SB3's episode recorders own that key).
        """
        w = self.world
        batteries = list(w.battery_j)
        if table is None:
            return [
                {"cluster": c, "slot": w.slot, "battery_j": b}
                for c, b in zip(self._cluster_list, batteries)
            ]
        out = self.last_outcome
        # Padded index -1 (nobody served) lands on the -1 appended to each row.
        served_global = self._index_ext[self._index_base + out.served_index % (w.width + 1)]
        records = [Breakdown(row) for row in table]
        slot = w.slot
        infos = [
            {"cluster": c, "slot": slot, "served_terminal": g, "battery_j": b, "breakdown": r}
            for c, g, b, r in zip(self._cluster_list, served_global.tolist(), batteries, records)
        ]
        if w.done:
            per = self.metrics.clusters()
            names = list(per)
            stacked = np.stack([per[k] for k in names], axis=1).tolist()
            for d, vals in zip(infos, stacked):
                d["episode_metrics"] = dict(zip(names, vals))
        return infos

    def reset_seeded(self, seed: int | None) -> np.ndarray:
        """Reset from a seed (reseeds the env's generator) or from the next key of the generator."""
        if seed is not None or self.rng is None:
            self.rng = np.random.default_rng(seed)
        key = int(self.rng.integers(0, 2**63 - 1))
        self.trails = [self.world.starts_m.copy()]
        obs = self.reset(key)
        return obs
