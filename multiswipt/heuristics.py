"""Non-learned controllers: the baselines any learned policy must beat.

Every controller has a trained policy's ``act``::

    act(obs (N, obs_dim), deterministic=True, episode_start=None)
        -> actions (N, 2) float32 in [-1, 1]

in the env's action coding (``action.mode``: the paper's ``polar`` a0 -> speed
v = (a0 + 1)/2 v_max, a1 -> heading theta = (a1 + 1) pi, or ``velocity``; ``multiswipt.actions``),
so evaluation treats heuristics and learners alike and a coding changes no heuristic's flight.

**They read the simulator, not the observation.** The paper's observation is only the UAV's own
position, which says nothing of batteries or where the terminals are; a heuristic is therefore
bound to a :class:`~multiswipt.envs.core.FleetCore` and reads ``core.world`` (positions,
batteries, terminal positions, mask) at each call. ``obs`` only fixes the number of UAVs. This is
privileged information a learned policy with the ``paper`` observation does not have; with the
``rich`` observation it sees the same things (its own cluster's positions and batteries).

| name   | controller                | what it does                                           |
|--------|---------------------------|--------------------------------------------------------|
| random | :class:`RandomController` | uniform random actions (own generator, reproducible)   |
| hover  | :class:`HoverController`  | fly to the cluster centre (members' mean), hover there |
| greedy | :class:`GreedyController` | fly to the lowest-battery terminal, hover as it charges|
| tour   | :class:`TourController`   | TSP tour of the cluster, dwelling at low batteries     |
| triage | :class:`TriageController` | the neediest terminal that can pay, one with a task    |
|        |                           | first                                                  |
| rollout| :class:`RolloutController`| triage improved by one rollout step, arrivals sampled  |
| oracle | :class:`OracleController` | beam search over the simulator, knowing the arrivals   |

``triage`` reads only what the ``rich`` observation shows (positions, batteries, this slot's task
flags) and the world's own affordability test. ``oracle`` is not a policy anyone could deploy: it
plans each episode with the future task arrivals (``multiswipt.planner``), as an upper reference;
tables label it ``oracle (knows arrivals)``. ``rollout`` is the reference between them: it plans
with the simulator too, but on futures it draws itself (only this slot's task flags are the
episode's), so it is what a planner that knows the model, not the episode, reaches.

All targets lie inside the UAV's region (terminals, or their mean), so no controller but
``random`` ever pays the out-of-bound penalty. Per-UAV work is vectorised over UAVs; only the tour
construction (once per bind) loops over clusters.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from multiswipt import planner
from multiswipt.actions import ActionMode, action_from_motion, motion_from_action


def move_towards(
    position_m: np.ndarray,
    target_m: np.ndarray,
    max_speed_mps: float,
    slot_s: float,
    speed_cap_mps: float | np.ndarray | None = None,
    mode: ActionMode = "polar",
) -> np.ndarray:
    """Actions (N, 2) that fly each UAV straight at its target without overshooting.

    speed v = min(cap, d / tau) (cap = ``speed_cap_mps``, default v_max), heading
    theta = atan2(dy, dx) in [0, 2 pi); returned in the coding ``mode`` (polar:
    a0 = 2 v / v_max - 1, a1 = theta / pi - 1; float32, in [-1, 1]). A target closer than
    cap * tau is reached exactly in one slot (up to
    float32 rounding of the action, about 1e-6 m); a UAV on its target gets speed 0.

    Args:
        position_m: (N, 2) current positions.
        target_m: (N, 2) targets.
        max_speed_mps: v_max, the scale of a0.
        slot_s: slot length tau.
        speed_cap_mps: optional cruise speed (scalar or (N,)), at most v_max.
        mode: the env's action coding (``action.mode``).
    """
    pos = np.asarray(position_m, dtype=float).reshape(-1, 2)
    diff = np.asarray(target_m, dtype=float).reshape(-1, 2) - pos
    dist = np.hypot(diff[:, 0], diff[:, 1])
    cap = max_speed_mps if speed_cap_mps is None else np.minimum(speed_cap_mps, max_speed_mps)
    speed = np.minimum(cap, dist / slot_s)
    heading = np.mod(np.arctan2(diff[:, 1], diff[:, 0]), 2.0 * np.pi)
    return action_from_motion(speed, heading, mode, max_speed_mps)


class _Controller:
    """Shared plumbing: binding to a core, UAV count checks, episode-start detection."""

    name = "controller"
    #: its actions are motions in the core's coding, never residuals (``FleetCore.step(coded=)``)
    codes_motion = True

    def __init__(self, core: Any) -> None:
        self.bind(core)

    def bind(self, core: Any) -> None:
        """Attach to a ``FleetCore`` (its ``world`` is read at every ``act``) and reset."""
        self.core = core
        self.n_uavs = int(core.n_uavs)
        self._build()
        self.reset()

    def _build(self) -> None:
        """Per-bind precomputation (cluster centres, tours)."""

    def reset(self, rows: np.ndarray | None = None) -> None:
        """Start an episode for every UAV, or only for ``rows`` (bool (N,) or indices)."""
        self._last_slot = -1

    @property
    def world(self) -> Any:
        return self.core.world

    def _begin(self, obs: np.ndarray, episode_start: np.ndarray | None) -> None:
        n = np.atleast_2d(np.asarray(obs)).shape[0]
        if n != self.n_uavs:
            raise ValueError(f"obs: {n} rows for {self.n_uavs} UAVs")
        slot = int(self.world.slot)
        if episode_start is not None and np.any(episode_start):
            self.reset(np.asarray(episode_start, dtype=bool).reshape(self.n_uavs))
        elif slot < self._last_slot:
            # The world went back in time: a new episode the caller did not flag.
            self.reset()
        self._last_slot = slot

    def _towards(self, target_m: np.ndarray, speed_cap_mps: float | None = None) -> np.ndarray:
        w = self.world
        return move_towards(
            w.position_m,
            target_m,
            w.physics.max_speed_mps,
            w.physics.slot_s,
            speed_cap_mps,
            self.core.action_mode,
        )

    def act(
        self, obs: np.ndarray, deterministic: bool = True, episode_start: np.ndarray | None = None
    ) -> np.ndarray:
        """(N, 2) float32 actions in [-1, 1] for the bound core's current state."""
        self._begin(obs, episode_start)
        return self._act()

    def _act(self) -> np.ndarray:
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_uavs={self.n_uavs})"


def _cluster_centres_m(world: Any) -> np.ndarray:
    """(N, 2) mean position of each cluster's real terminals."""
    m = world.mask[..., None]
    return np.sum(np.where(m, world.terminal_xy_m, 0.0), axis=1) / np.maximum(m.sum(axis=1), 1)


class RandomController(_Controller):
    """Uniform random actions in [-1, 1]^2 from its own generator.

    ``deterministic`` is ignored (a random baseline stays random). ``reset`` does not reseed, so
    successive episodes differ; the same seed gives the same sequence of actions.
    """

    name = "random"

    def __init__(self, core: Any, seed: int = 0) -> None:
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        super().__init__(core)

    def reseed(self, seed: int) -> None:
        """Restart the action stream from ``seed``."""
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)

    def _act(self) -> np.ndarray:
        a = self.rng.uniform(-1.0, 1.0, size=(self.n_uavs, 2)).astype(np.float32)
        mode = self.core.action_mode
        if mode == "polar":
            return a
        # The same motions under any coding: uniform speed and heading, re-coded.
        return action_from_motion(
            *motion_from_action(a, "polar", self.world.physics.max_speed_mps),
            mode,
            self.world.physics.max_speed_mps,
        )


class HoverController(_Controller):
    """Fly to the cluster centre (mean of its terminals) and hover there.

    Speed min(cap, d / tau): the last slot lands exactly on the centre, then speed 0.
    """

    name = "hover"

    def __init__(self, core: Any, speed_cap_mps: float | None = None) -> None:
        self.speed_cap_mps = speed_cap_mps
        super().__init__(core)

    def _build(self) -> None:
        self.target_m = _cluster_centres_m(self.world)

    def _act(self) -> np.ndarray:
        return self._towards(self.target_m, self.speed_cap_mps)


class GreedyController(_Controller):
    """Fly to the cluster's lowest-battery terminal and hover over it while it charges.

    The target changes only when it is full (within ``full_tol`` of E_max) or another terminal's
    battery is lower than the target's by more than ``margin_fraction`` E_max (hysteresis, so the
    UAV does not dither between terminals of nearly equal energy).
    """

    name = "greedy"

    def __init__(
        self,
        core: Any,
        margin_fraction: float = 0.05,
        full_fraction: float = 0.999,
        speed_cap_mps: float | None = None,
    ) -> None:
        self.margin_fraction = float(margin_fraction)
        self.full_fraction = float(full_fraction)
        self.speed_cap_mps = speed_cap_mps
        self.target = np.zeros(0, dtype=np.int64)
        super().__init__(core)

    def reset(self, rows: np.ndarray | None = None) -> None:
        super().reset(rows)
        if rows is None or self.target.shape[0] != self.n_uavs:
            self.target = np.full(self.n_uavs, -1, dtype=np.int64)
        else:
            self.target[np.asarray(rows)] = -1

    def _act(self) -> np.ndarray:
        w = self.world
        e_max = w.physics.battery_max_j
        battery = np.where(w.mask, w.battery_j, np.inf)
        rows = np.arange(self.n_uavs)
        lowest = np.argmin(battery, axis=1)
        has = self.target >= 0
        current = np.where(has, battery[rows, np.maximum(self.target, 0)], np.inf)
        full = current >= self.full_fraction * e_max
        if_full = np.argmin(
            np.where(np.arange(w.width) == self.target[:, None], np.inf, battery), axis=1
        )
        undercut = battery[rows, lowest] < current - self.margin_fraction * e_max
        new = np.where(~has | undercut, lowest, np.where(full, if_full, self.target))
        # A full target whose cluster has no other real terminal stays the target.
        new = np.where(np.isfinite(battery[rows, new]), new, np.where(has, self.target, lowest))
        self.target = new
        return self._towards(w.terminal_xy_m[rows, new], self.speed_cap_mps)


class TourController(_Controller):
    """A charging tour: a travelling-salesman cycle over each cluster's terminals.

    The cycle comes from ``networkx.algorithms.approximation.traveling_salesman_problem``
    (Christofides on the complete graph with Euclidean weights), built once per bind. At each
    episode start the tour is rotated to begin at the lowest-battery terminal, then the UAV visits
    the stops in order, cyclically, and dwells at a stop while its battery is below the cluster's
    mean, for at most ``max_dwell_slots`` slots.

    Attributes:
        tours: per UAV, the cycle as padded terminal indices (each real terminal exactly once).
    """

    name = "tour"

    def __init__(
        self,
        core: Any,
        max_dwell_slots: int = 3,
        arrive_tol_m: float = 1e-3,
        speed_cap_mps: float | None = None,
    ) -> None:
        self.max_dwell_slots = int(max_dwell_slots)
        self.arrive_tol_m = float(arrive_tol_m)
        self.speed_cap_mps = speed_cap_mps
        self.pointer = np.zeros(0, dtype=np.int64)
        self.dwell = np.zeros(0, dtype=np.int64)
        super().__init__(core)

    def _build(self) -> None:
        w = self.world
        self.tours: list[np.ndarray] = []
        self.lengths = np.zeros(self.n_uavs, dtype=np.int64)
        self.order = np.zeros((self.n_uavs, w.width), dtype=np.int64)  # padded, cyclic per row
        for n in range(self.n_uavs):  # once per bind
            members = np.flatnonzero(w.mask[n])
            cycle = members[_tsp_order(w.terminal_xy_m[n, members])]
            self.tours.append(cycle)
            self.lengths[n] = cycle.size
            self.order[n, : cycle.size] = cycle

    def global_tours(self) -> list[np.ndarray]:
        """Each tour as global terminal indices (``world.index``)."""
        return [self.world.index[n, t] for n, t in enumerate(self.tours)]

    def reset(self, rows: np.ndarray | None = None) -> None:
        super().reset(rows)
        w = self.world
        battery = np.where(w.mask, w.battery_j, np.inf)
        lowest = np.argmin(battery, axis=1)
        # Position of the lowest-battery terminal in each tour.
        start = np.argmax(self.order == lowest[:, None], axis=1)
        if rows is None or self.pointer.shape[0] != self.n_uavs:
            self.pointer = start
            self.dwell = np.zeros(self.n_uavs, dtype=np.int64)
        else:
            sel = np.asarray(rows)
            self.pointer[sel] = start[sel]
            self.dwell[sel] = 0

    def current_stop(self) -> np.ndarray:
        """(N,) padded index of each UAV's current stop."""
        return self.order[np.arange(self.n_uavs), self.pointer]

    def _act(self) -> np.ndarray:
        w = self.world
        rows = np.arange(self.n_uavs)
        stop = self.current_stop()
        d = np.hypot(*(w.terminal_xy_m[rows, stop] - w.position_m).T)
        at_stop = d <= self.arrive_tol_m
        mean = np.sum(np.where(w.mask, w.battery_j, 0.0), axis=1) / np.maximum(
            w.mask.sum(axis=1), 1
        )
        low = w.battery_j[rows, stop] < mean
        self.dwell = np.where(at_stop, self.dwell + 1, 0)
        # Slot 1 at a stop is its arrival; it stays for up to max_dwell_slots more while low.
        leave = at_stop & (~low | (self.dwell > self.max_dwell_slots))
        self.pointer = np.where(leave, (self.pointer + 1) % self.lengths, self.pointer)
        self.dwell = np.where(leave, 0, self.dwell)
        return self._towards(w.terminal_xy_m[rows, self.current_stop()], self.speed_cap_mps)


def triage_targets(world: Any) -> np.ndarray:
    """(N,) padded index of each UAV's ``triage`` target, -1 to hover.

    The lowest-battery terminal that can pay for an offload (the world's own test, at the best
    link) and has a task this slot within one slot's flight (v_max tau plus the service radius);
    else the lowest-battery terminal that can pay; else none.
    """
    p = world.physics
    diff = world.terminal_xy_m - world.position_m[:, None, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    battery = world.battery_j
    pay = world.mask & world.can_pay_offload(battery)
    reach_m = p.max_speed_mps * p.slot_s + world.serve_radius_m
    urgent = pay & world.tasks & (dist <= reach_m)
    # One argmin over a key that ranks every urgent terminal before every other payer.
    key = np.where(urgent, battery, np.where(pay, battery + 2.0 * p.battery_max_j, np.inf))
    target = np.argmin(key, axis=1)
    return np.where(np.isfinite(key[np.arange(world.n_uavs), target]), target, -1)


def triage_goal_m(world: Any) -> np.ndarray:
    """(N, 2) where ``triage`` flies each UAV: its target terminal, or its own position to hover."""
    target = triage_targets(world)
    rows = np.arange(world.n_uavs)
    return np.where(
        (target >= 0)[:, None], world.terminal_xy_m[rows, np.maximum(target, 0)], world.position_m
    )


def triage_actions(world: Any, mode: ActionMode) -> np.ndarray:
    """(N, 2) actions of ``triage`` for every row of ``world``: straight at the target at up to
    v_max (arriving exactly), or speed 0 with no target."""
    goal = triage_goal_m(world)
    return move_towards(
        world.position_m, goal, world.physics.max_speed_mps, world.physics.slot_s, mode=mode
    )


class TriageController(_Controller):
    """The neediest terminal that can still pay for its offload, one with a task first.

    Each slot: fly to the lowest-battery terminal that can pay for an offload and has a task this
    slot within one slot's flight; else to the lowest-battery terminal that can pay; else hover.
    No memory: the same state gives the same move (so ``oracle`` can roll it out).
    """

    name = "triage"

    def _act(self) -> np.ndarray:
        return triage_actions(self.world, self.core.action_mode)


class RolloutController(_Controller):
    """``triage`` improved by one step of policy iteration, without knowing the arrivals.

    Each slot, each UAV tries every move of the oracle's move set (``triage``'s move, hover, and
    "fly to terminal k" at each speed), each followed by ``triage`` to the horizon on ``samples``
    futures that it draws itself (this slot's task flags are the world's, every later slot's
    arrivals Bernoulli(p) draws, the same futures for every move), and flies the move of best
    mean gain over ``triage``'s move among those whose gain exceeds ``z`` standard errors; else
    ``triage``'s move. With exact means this is never below ``triage`` (the policy-improvement
    theorem); with ``samples`` draws it is an estimate of it, and the ``z`` test keeps the
    maximum over tens of noisy means from choosing luck. It reads the
    model (the task probability) and the world's state, never the episode's future, so it is
    what a planner that knows the simulator but not the arrivals reaches: the headroom above
    ``triage`` open to a policy, where ``oracle``'s further gain is knowledge of the future.
    """

    name = "rollout"
    label = "rollout (samples arrivals)"

    def __init__(self, core: Any, samples: int = 64, seed: int = 0, z: float = 2.0) -> None:
        if samples < 1:
            raise ValueError(f"rollout: samples {samples} is below 1")
        self.samples, self.seed, self.z = int(samples), int(seed), float(z)
        super().__init__(core)

    def _build(self) -> None:
        self.moves = planner.MoveSet(
            rule=True,
            hover=True,
            speeds_mps=planner.speeds_of(self.world.physics, planner.DEFAULT_SPEEDS),
        )

    def reset(self, rows: np.ndarray | None = None) -> None:
        super().reset(rows)
        self.rng = np.random.default_rng(self.seed)  # the same draws for every episode's start

    def _rule(self, world: Any) -> np.ndarray:
        return triage_actions(world, self.core.action_mode)

    def _act(self) -> np.ndarray:
        w, mode, k = self.world, self.core.action_mode, self.samples
        n, m, slot = self.n_uavs, w.width, int(w.slot)
        acts, valid = planner.move_actions(w, self.moves, self._rule, mode)  # (N, C, 2), (N, C)
        c = acts.shape[1]
        trial = w.take(np.repeat(np.arange(n), c * k))  # rows (UAV, move, sample)
        later = w.physics.horizon_slots - slot
        u = self.rng.random((later, n, 1, k, m))  # one set of futures per UAV, shared by moves
        trial.redraw_arrivals(slot, np.broadcast_to(u, (later, n, c, k, m)).reshape(later, -1, m))
        first = np.repeat(acts.reshape(n * c, 2), k, axis=0)
        total = self.core.slot_reward(trial.step(*trial.action_to_motion(first, mode)))
        while trial.slot < w.physics.horizon_slots:
            total = total + self.core.slot_reward(
                trial.step(*trial.action_to_motion(self._rule(trial), mode))
            )
        # each move against the rule's on the same futures: its mean gain and that gain's
        # standard error; a move replaces the rule's only where its gain is clear of the noise
        # (``z`` standard errors), else the maximum over tens of noisy means picks luck
        gain = total.reshape(n, c, k) - total.reshape(n, c, k)[:, :1]
        best = planner.clear_best(gain, valid, self.z, np.zeros(n, dtype=np.int64))
        self.choices = best  # each UAV's move index in the move set (0: triage's own move)
        return acts[np.arange(n), best].astype(np.float32)


class OracleController(_Controller):
    """A privileged upper reference: each episode planned with its task arrivals known.

    At an episode's first slot (or whenever the world is not where the plan expects it) it plans
    the rest of the episode with ``planner.plan_episode``: a beam search of ``beam_width`` states
    per UAV over the move set (``triage``'s own move, hover, and "fly to terminal k" at each of
    ``speeds``), each child finished by ``triage`` on a copy of the simulator. The plan is then
    replayed. Deterministic, and never below ``triage`` on an episode.

    Settings default to the bound core's ``scenario.eval.oracle``. ``plan_seconds`` holds the
    wall time of each planning call (``plan_uavs`` the UAVs it planned for).
    """

    name = "oracle"
    label = "oracle (knows arrivals)"

    def __init__(
        self,
        core: Any,
        beam_width: int | None = None,
        hover: bool | None = None,
        speeds: list[float | str] | None = None,
    ) -> None:
        cfg = getattr(getattr(getattr(core, "scenario", None), "eval", None), "oracle", None)
        self.beam_width = int(
            beam_width
            if beam_width is not None
            else getattr(cfg, "beam_width", planner.DEFAULT_BEAM_WIDTH)
        )
        self.hover = bool(hover if hover is not None else getattr(cfg, "hover", True))
        self.speed_names = list(
            speeds if speeds is not None else getattr(cfg, "speeds", planner.DEFAULT_SPEEDS)
        )
        if self.beam_width < 1:
            raise ValueError(f"eval.oracle.beam_width: {self.beam_width} is below 1")
        self.plan_seconds: list[float] = []
        self.plan_uavs = 0
        super().__init__(core)

    def _build(self) -> None:
        self.moves = planner.MoveSet(
            rule=True,
            hover=self.hover,
            speeds_mps=planner.speeds_of(self.world.physics, self.speed_names),
        )
        self._plan: np.ndarray | None = None

    def reset(self, rows: np.ndarray | None = None) -> None:
        super().reset(rows)
        self._plan = None  # any row's new episode: plan again from the world as it is

    def _rule(self, world: Any) -> np.ndarray:
        return triage_actions(world, self.core.action_mode)

    def _make_plan(self) -> None:
        w = self.world
        t0 = time.perf_counter()
        actions, _ = planner.plan_episode(
            w, self._rule, self.core.slot_reward, self.core.action_mode, self.beam_width, self.moves
        )
        self.plan_seconds.append(time.perf_counter() - t0)
        self.plan_uavs = self.n_uavs
        # The states the plan passes through, to notice a world that left it.
        copy = w.take(np.arange(self.n_uavs))
        self._expect = [(copy.position_m.copy(), copy.battery_j.copy())]
        for a in actions[:-1]:
            copy.step(*copy.action_to_motion(a, self.core.action_mode))
            self._expect.append((copy.position_m.copy(), copy.battery_j.copy()))
        self._plan, self._plan_start = actions, int(w.slot)

    def _on_plan(self) -> bool:
        w = self.world
        if self._plan is None:
            return False
        k = int(w.slot) - self._plan_start
        if not 0 <= k < self._plan.shape[0]:
            return False
        pos, bat = self._expect[k]
        return np.array_equal(pos, w.position_m) and np.array_equal(bat, w.battery_j)

    def _act(self) -> np.ndarray:
        if not self._on_plan():
            self._make_plan()
        return self._plan[int(self.world.slot) - self._plan_start].copy()


def _tsp_order(xy_m: np.ndarray) -> np.ndarray:
    """A short cycle through the points (indices, each once), by networkx's Christofides."""
    n = xy_m.shape[0]
    if n <= 3:  # every cycle through three points or fewer has the same length
        return np.arange(n)
    # networkx is imported here, not above: the schema reads this module's registry, and the
    # command line should not pay for networkx before a tour is built.
    import networkx as nx
    from networkx.algorithms import approximation as nx_approx

    g = nx.Graph()
    diff = xy_m[:, None, :] - xy_m[None, :, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    iu, ju = np.triu_indices(n, 1)
    g.add_weighted_edges_from(zip(iu.tolist(), ju.tolist(), dist[iu, ju].tolist()))
    path = nx_approx.traveling_salesman_problem(
        g, weight="weight", cycle=True, method=nx_approx.christofides
    )
    # The cycle repeats its first node at the end; keep first visits only.
    seen: dict[int, None] = dict.fromkeys(int(v) for v in path)
    return np.asarray(list(seen), dtype=np.int64)


#: Every heuristic, by its ``name`` (what ``agent.algorithm`` and ``eval.baselines`` accept).
HEURISTICS: dict[str, type[_Controller]] = {
    c.name: c
    for c in (
        RandomController,
        HoverController,
        GreedyController,
        TourController,
        TriageController,
        RolloutController,
        OracleController,
    )
}
HEURISTIC_NAMES: tuple[str, ...] = tuple(HEURISTICS)
#: The baselines a scenario evaluates unless it names its own (``eval.baselines``): all but
#: ``rollout``, whose sampled futures cost tens of seconds per ten episodes on ``large_area``.
DEFAULT_BASELINES: tuple[str, ...] = tuple(n for n in HEURISTIC_NAMES if n != "rollout")
#: How tables name each heuristic (the privileged one says so).
HEURISTIC_LABELS: dict[str, str] = {n: getattr(c, "label", n) for n, c in HEURISTICS.items()}


def make_heuristic(name: str, core: Any, seed: int = 0, **kwargs: Any) -> _Controller:
    """The heuristic called ``name`` bound to ``core`` (``seed`` is used by ``random`` only)."""
    if name not in HEURISTICS:
        raise ValueError(
            f"agent.algorithm: unknown heuristic {name!r} "
            f"(choose from {', '.join(HEURISTIC_NAMES)})"
        )
    cls = HEURISTICS[name]
    if cls is RandomController:
        return cls(core, seed=seed, **kwargs)
    return cls(core, **kwargs)
