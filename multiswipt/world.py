"""The simulator state of N UAVs over their clusters' terminals, stepped one slot at a time.

Terminals are held per cluster in padded (N, M) arrays (M = largest cluster, ``mask`` marks real
terminals), with a leading UAV axis on everything, so one slot for the whole fleet is a fixed
number of numpy calls: no Python loop over UAVs or terminals. One slot of the model lives here and
only here; ``reward`` and ``metrics`` read the ``SlotOutcome`` it returns.
"""

from __future__ import annotations

import copy

import numpy as np

from multiswipt import links, slot_kernel, streams
from multiswipt import physics as ph
from multiswipt.actions import ActionMode, motion_from_action
from multiswipt.config import PhysicsConfig
from multiswipt.links import L_OFFLOAD_J, LinkTable
from multiswipt.outcome import UAV_FIELDS, SlotOutcome

#: Arrays with a leading UAV axis (besides the task plan, whose UAV axis is the second).
_ROW_ARRAYS = (
    "regions_m",
    "starts_m",
    "cluster_ids",
    "index",
    "mask",
    "terminal_xy_m",
    "weights",
    "initial_battery_j",
    "position_m",
    "battery_j",
    "_region_lo",
    "_region_hi",
    "_txy",
)


class World:
    """N UAVs, each over its own cluster of terminals and inside its own flight region.

    Args:
        physics: the model's parameters.
        terminal_xy_m: (I, 2) terminal positions.
        labels: (I,) cluster (= UAV) index of each terminal, 0..N-1.
        regions_m: (N, 4) flight regions (x_min, y_min, x_max, y_max).
        starts_m: (N, 2) UAV start positions.
        weights: (I,) accessibility weights w_i of the reward.
        initial_battery_j: (I,) battery at reset (unless resampled).
        cluster_ids: (N,) global id of each cluster, which keys its random stream (default 0..N-1).
        pad_to: padded terminal width M (default: the largest cluster).
        battery_resample: draw fresh initial batteries from the cluster streams every episode.
        battery_fractions: range of resampled batteries, as fractions of E_max.
        exact_links: evaluate the physics functions at every served distance instead of the link
            table (see ``LinkTable``); slower, for verification.
    """

    def __init__(
        self,
        physics: PhysicsConfig,
        terminal_xy_m: np.ndarray,
        labels: np.ndarray,
        regions_m: np.ndarray,
        starts_m: np.ndarray,
        weights: np.ndarray,
        initial_battery_j: np.ndarray,
        cluster_ids: np.ndarray | None = None,
        pad_to: int | None = None,
        battery_resample: bool = False,
        battery_fractions: tuple[float, float] = (0.25, 0.75),
        exact_links: bool = False,
    ) -> None:
        self.physics = physics
        labels = np.asarray(labels, dtype=np.int64)
        self.regions_m = np.asarray(regions_m, dtype=float).reshape(-1, 4)
        self.n_uavs = self.regions_m.shape[0]
        self.starts_m = np.asarray(starts_m, dtype=float).reshape(self.n_uavs, 2)
        self.cluster_ids = (
            np.arange(self.n_uavs)
            if cluster_ids is None
            else np.asarray(cluster_ids, dtype=np.int64)
        )
        sizes = np.bincount(labels, minlength=self.n_uavs)
        if sizes.shape[0] != self.n_uavs or np.any(sizes == 0):
            raise ValueError(
                f"labels: every cluster 0..{self.n_uavs - 1} needs at least one terminal"
            )
        width = int(sizes.max()) if pad_to is None else int(pad_to)
        if width < sizes.max():
            raise ValueError(f"pad_to: {width} is smaller than the largest cluster ({sizes.max()})")
        self.width = width
        # Padded index table: row n lists cluster n's terminals in their original order.
        order = np.argsort(labels, kind="stable")
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        rank = np.arange(labels.size) - np.repeat(starts, sizes)
        self.index = np.full((self.n_uavs, width), -1, dtype=np.int64)
        self.index[labels[order], rank] = order
        self.mask = self.index >= 0
        safe = np.where(self.mask, self.index, 0)
        self.terminal_xy_m = np.where(
            self.mask[..., None], np.asarray(terminal_xy_m, float)[safe], 0.0
        )
        self.weights = np.where(self.mask, np.asarray(weights, float)[safe], 0.0)
        self.initial_battery_j = np.where(
            self.mask, np.asarray(initial_battery_j, float)[safe], 0.0
        )
        self.battery_resample = battery_resample
        self.battery_fractions = battery_fractions
        self.exact_links = exact_links
        self._constants()
        self.episode_key = 0
        self.reset(0)

    def _constants(self) -> None:
        p = self.physics
        self.beam_radius_m = ph.beam_radius_m(p.altitude_m, p.beamwidth_rad)
        self.local_compute_j = ph.compute_energy_j(
            p.task_bits, p.cycles_per_bit, p.terminal_cpu_hz, p.capacitance, p.cpu_exponent
        )
        self.uav_compute_j = ph.compute_energy_j(
            p.task_bits, p.cycles_per_bit, p.uav_cpu_hz, p.capacitance, p.cpu_exponent
        )
        self.uav_compute_s = ph.compute_time_s(p.task_bits, p.cycles_per_bit, p.uav_cpu_hz)
        self.drain_j = p.daily_drain_w * p.slot_s
        self.serve_radius_m = links.service_radius_m(p)
        self.link_table = LinkTable.of(p, max(self.serve_radius_m, 0.0))
        # Offloading energy grows with distance, so its worst case inside the service radius
        # tells which terminals can afford to offload without evaluating every link.
        self.max_offload_j = float(self.link_table.values[L_OFFLOAD_J, -1])
        #: offloading energy at the best link (straight below the UAV)
        self.best_offload_j = float(self.link_figures(np.zeros(1))[L_OFFLOAD_J, 0])
        self._region_lo = self.regions_m[:, :2].copy()
        self._region_hi = self.regions_m[:, 2:].copy()
        self._flat_base = np.arange(self.n_uavs) * self.width
        self.use_kernel = slot_kernel.AVAILABLE and not self.exact_links
        self._kernel_params = slot_kernel.param_vector(
            max_speed_mps=p.max_speed_mps,
            slot_s=p.slot_s,
            battery_floor_j=p.battery_min_j + p.reserve_j,
            local_compute_j=self.local_compute_j,
            uav_compute_j=self.uav_compute_j,
            uav_compute_s=self.uav_compute_s,
            drain_j=self.drain_j,
            battery_min_j=p.battery_min_j,
            battery_max_j=p.battery_max_j,
            uav_transmit_power_w=p.uav_transmit_power_w,
            serve_radius_m=self.serve_radius_m,
            max_offload_j=self.max_offload_j,
            link_scale=self.link_table.scale,
            blade_power_w=p.blade_power_w,
            induced_power_w=p.induced_power_w,
            tip_speed_mps=p.tip_speed_mps,
            hover_induced_velocity_mps=p.hover_induced_velocity_mps,
            fuselage_drag_ratio=p.fuselage_drag_ratio,
            air_density_kg_m3=p.air_density_kg_m3,
            rotor_solidity=p.rotor_solidity,
            rotor_disc_area_m2=p.rotor_disc_area_m2,
        )
        self._txy = np.ascontiguousarray(self.terminal_xy_m)

    def link_figures(self, dist_m: np.ndarray) -> np.ndarray:
        """``links.LINK_FIELDS`` at distances within the service radius (table or exact)."""
        return (
            links.link_figures(self.physics, dist_m)
            if self.exact_links
            else self.link_table(dist_m)
        )

    def can_pay_offload(
        self, battery_j: np.ndarray, dist_m: np.ndarray | None = None
    ) -> np.ndarray:
        """Whether a terminal can pay for its offload (eq. (14) with the reserve delta_e):
        E_i - (E_min + delta_e) above E_i_tran at ``dist_m`` (clipped to the service radius), or at
        the best link (straight below the UAV) when ``dist_m`` is None. The slot's own test."""
        p = self.physics
        budget_j = np.asarray(battery_j, dtype=float) - (p.battery_min_j + p.reserve_j)
        if dist_m is None:
            return self.best_offload_j < budget_j
        offload_j = self.link_figures(np.minimum(dist_m, self.serve_radius_m))[L_OFFLOAD_J]
        return offload_j < budget_j

    # -- copies for planning -----------------------------------------------------------------
    def take(self, rows: np.ndarray) -> World:
        """A world of the UAV rows ``rows`` of this one (repeats allowed), in its current state.

        Row r of the copy is row ``rows[r]`` here: same terminals, region, cluster id (so the same
        task arrivals) and state, and it steps exactly as that row would (rows never interact).
        A planner steps such copies to try several moves of one UAV at once.
        """
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        new = copy.copy(self)
        for name in _ROW_ARRAYS:
            setattr(new, name, np.ascontiguousarray(getattr(self, name)[rows]))
        new._task_plan = np.ascontiguousarray(self._task_plan[:, rows])
        new.tasks = new._task_plan[min(self.slot, self.physics.horizon_slots)]
        new.n_uavs = rows.size
        new._flat_base = np.arange(new.n_uavs) * self.width
        return new

    def redraw_arrivals(self, later_than: int, draws: np.ndarray) -> None:
        """Replace the task arrivals of every slot after ``later_than`` (this slot's stay) with
        Bernoulli(p) draws from the uniforms ``draws`` (slots after ``later_than``, N, M): a
        planner's copy that does not know the episode's future."""
        s = int(later_than) + 1
        plan = self._task_plan.copy()
        plan[s:] = (np.asarray(draws) < self.physics.task_probability) & self.mask[None]
        self._task_plan = plan
        self.tasks = plan[min(self.slot, self.physics.horizon_slots)]

    def set_state(self, slot: int, position_m: np.ndarray, battery_j: np.ndarray) -> None:
        """Put every UAV at ``position_m`` (N, 2) with batteries ``battery_j`` (N, M) at ``slot``
        of the current episode (its task arrivals are kept)."""
        self.slot = int(slot)
        self.position_m = np.array(position_m, dtype=float).reshape(self.n_uavs, 2)
        self.battery_j = np.array(battery_j, dtype=float).reshape(self.n_uavs, self.width)
        self.tasks = self._task_plan[min(self.slot, self.physics.horizon_slots)]

    # -- state -----------------------------------------------------------------------------
    def reset(self, episode_key: int) -> None:
        """Start an episode: UAVs at their starts, batteries at their initial levels, slot 0's
        tasks.

        The whole episode's task arrivals are drawn here, in one call over slots and clusters.
        """
        p = self.physics
        self.episode_key = int(episode_key)
        self.slot = 0
        self.position_m = self.starts_m.copy()
        if self.battery_resample:
            lo, hi = self.battery_fractions
            u = streams.stream_uniform(
                self.episode_key, self.cluster_ids, 0, streams.BATTERY, self.width
            )
            self.battery_j = np.where(self.mask, (lo + (hi - lo) * u) * p.battery_max_j, 0.0)
        else:
            self.battery_j = self.initial_battery_j.copy()
        slots = np.arange(p.horizon_slots + 1)
        u = streams.stream_uniform(
            self.episode_key, self.cluster_ids, slots, streams.TASKS, self.width
        )
        self._task_plan = (u < p.task_probability) & self.mask
        self.tasks = self._task_plan[0]

    def action_to_motion(
        self, action: np.ndarray, mode: ActionMode = "polar"
    ) -> tuple[np.ndarray, np.ndarray]:
        """Agent actions (N, 2) in [-1, 1]^2 -> speeds and headings (``multiswipt.actions``; the
        paper's ``polar`` coding: v = (a0 + 1)/2 v_max, theta = (a1 + 1) pi)."""
        a = np.asarray(action, dtype=float).reshape(self.n_uavs, 2)
        return motion_from_action(a, mode, self.physics.max_speed_mps)

    # -- one slot ---------------------------------------------------------------------------
    def step(self, speed_mps: np.ndarray, heading_rad: np.ndarray) -> SlotOutcome:
        """Advance every UAV by one slot; returns the slot's outcome."""
        if not self.use_kernel:
            return self.step_numpy(speed_mps, heading_rad)
        n, m = self.n_uavs, self.width
        speed = np.asarray(speed_mps, dtype=float).reshape(n)
        heading = np.asarray(heading_rad, dtype=float).reshape(n)
        position = np.empty((n, 2))
        table = np.empty((len(UAV_FIELDS), n))
        battery = np.empty((n, m))
        offloaded = np.empty((n, m), dtype=bool)
        local = np.empty((n, m), dtype=bool)
        dropped = np.empty((n, m), dtype=bool)
        slot_kernel.slot(
            speed,
            heading,
            self.position_m,
            self.regions_m,
            self._txy,
            self.mask,
            self.battery_j,
            self.tasks,
            self.weights,
            self.link_table.rows,
            self.link_table.slopes,
            self._kernel_params,
            position,
            table,
            battery,
            offloaded,
            local,
            dropped,
        )
        return self._finish_slot(position, table, battery, offloaded, local, dropped)

    def step_numpy(self, speed_mps: np.ndarray, heading_rad: np.ndarray) -> SlotOutcome:
        """The same slot in plain numpy: the readable reference, the step where numba is missing and
        the step of ``exact_links``. Tested against the kernel over the same link table (to
        rounding) and, separately, with the table against exact links (tests/test_world.py)."""
        p = self.physics
        speed, heading, position, out_of_bound = self._motion(speed_mps, heading_rad)
        battery, tasks = self.battery_j, self.tasks
        budget_j = battery - (p.battery_min_j + p.reserve_j)
        pick, flat, served, d_s = self._greedy_pick(position, budget_j)
        on = served.astype(float)
        b_s = battery.ravel()[flat]
        link = self._served_link(d_s, b_s, served, on)
        lowest_j = np.minimum.reduce(np.where(self.mask, battery, np.inf), axis=1)

        # Where each task went: offloaded to the UAV, computed locally if affordable, or dropped.
        offloaded = np.zeros(battery.shape, dtype=bool)
        offloaded.ravel()[flat] = served
        local = tasks & ~offloaded & (budget_j > self.local_compute_j)
        dropped = tasks & ~offloaded & ~local
        energy, new_battery = self._slot_energy(speed, served, on, flat, local, link)

        per_uav = dict(
            speed_mps=speed,
            heading_rad=np.mod(heading, 2 * np.pi),
            out_of_bound=out_of_bound,
            served=served,
            served_index=np.where(served, pick, -1),
            served_was_lowest=served & (b_s <= lowest_j),
            served_weight=self.weights.ravel()[flat] * on,
            served_distance_m=np.where(served, d_s, -1.0),
            **link,
            **energy,
            tasks_offloaded=offloaded.sum(axis=1),
            tasks_local=local.sum(axis=1),
            tasks_dropped=dropped.sum(axis=1),
            energy_objective_uj=ph.energy_objective_uj(new_battery, self.mask),  # eq. (17)
        )
        table = np.stack([np.asarray(per_uav[f], dtype=float) for f in UAV_FIELDS])
        return self._finish_slot(position, table, new_battery, offloaded, local, dropped)

    def _motion(
        self, speed_mps: np.ndarray, heading_rad: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The move of the slot: speed clipped to [0, v_max] and heading (N,), the new position
        (N, 2) clamped to each UAV's flight region, and whether the clamp bit (N,)."""
        p = self.physics
        speed = np.minimum(
            np.maximum(np.asarray(speed_mps, dtype=float).reshape(self.n_uavs), 0.0),
            p.max_speed_mps,
        )
        heading = np.asarray(heading_rad, dtype=float).reshape(self.n_uavs)
        direction = np.empty((self.n_uavs, 2))
        np.cos(heading, out=direction[:, 0])
        np.sin(heading, out=direction[:, 1])
        wanted = self.position_m + direction * (speed * p.slot_s)[:, None]
        position = np.minimum(np.maximum(wanted, self._region_lo), self._region_hi)
        out_of_bound = np.logical_or.reduce(position != wanted, axis=1)
        return speed, heading, position, out_of_bound

    def _greedy_pick(
        self, position: np.ndarray, budget_j: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The greedy rule: each UAV serves the nearest terminal with a task that the beam, R_min
        on both links (together: the service radius) and its own energy (eq. (14)) allow.

        ``budget_j`` (N, M) is E_i - (E_min + delta_e). Returns, per UAV (N,): the picked column,
        its flat index into the (N, M) arrays, whether it is served, and its horizontal distance.
        """
        # Horizontal distance from each UAV to its own cluster's terminals, (N, M).
        diff = self.terminal_xy_m - position[:, None, :]
        dist = np.hypot(diff[..., 0], diff[..., 1])
        servable = self.tasks & (dist <= self.serve_radius_m)
        tight = servable & (budget_j <= self.max_offload_j)
        if tight.any():
            # Rare: a terminal near its reserve; check its own offloading energy.
            servable &= ~tight | self.can_pay_offload(self.battery_j, dist)
        pick = np.where(servable, dist, np.inf).argmin(axis=1)
        flat = self._flat_base + pick
        return pick, flat, servable.ravel()[flat], dist.ravel()[flat]

    def _served_link(
        self, d_s: np.ndarray, b_s: np.ndarray, served: np.ndarray, on: np.ndarray
    ) -> dict[str, np.ndarray]:
        """The served terminal's link, SWIPT timing and harvest, (N,); zero where nobody is served.

        Rates R_down, R_up (eqs. (5), (6)), the EH rate (eqs. (7), (8)), tau_up, t_id, t_eh and
        tau_S = max(t_c, t_eh, t_id), with eq. (1)'s tau_up + tau_S <= tau checked. Keyed by
        ``UAV_FIELDS`` names; ``terminal_transmit_j`` is the served terminal's offloading energy.
        """
        p = self.physics
        down, up, tau_up, offload_j, t_id, harvest_w = (
            self.link_figures(np.minimum(d_s, self.serve_radius_m)) * on[None, :]
        )
        t_eh = ph.harvest_time_s(b_s, p.battery_max_j, harvest_w, p.slot_s, tau_up) * on
        tau_s = ph.swipt_time_s(self.uav_compute_s * on, t_eh, t_id)
        return dict(
            downlink_bps=down,
            uplink_bps=up,
            harvest_w=harvest_w,
            offload_s=tau_up,
            harvest_s=t_eh,
            info_s=t_id,
            swipt_s=tau_s,
            timing_violation=served & (tau_up + tau_s > p.slot_s * (1.0 + 1e-12)),
            charged_j=harvest_w * t_eh,
            terminal_transmit_j=offload_j,
        )

    def _slot_energy(
        self,
        speed: np.ndarray,
        served: np.ndarray,
        on: np.ndarray,
        flat: np.ndarray,
        local: np.ndarray,
        link: dict[str, np.ndarray],
    ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Energies of the slot, (N,) keyed by ``UAV_FIELDS`` names, and the batteries after it
        (N, M): the UAV's E_u-move, E_u_tran and E_u_com (eq. (12); computing by eqs. (9), (11)),
        the terminals' local computing and offloading, E_total, and the battery update
        E_i(t+1) (eq. (15))."""
        p = self.physics
        move_j = (
            ph.propulsion_power_w(
                speed,
                p.blade_power_w,
                p.induced_power_w,
                p.tip_speed_mps,
                p.hover_induced_velocity_mps,
                p.fuselage_drag_ratio,
                p.air_density_kg_m3,
                p.rotor_solidity,
                p.rotor_disc_area_m2,
            )
            * p.slot_s
        )
        uav_tx_j = ph.uav_transmit_energy_j(
            p.uav_transmit_power_w, link["info_s"], link["harvest_s"], served
        )
        battery = self.battery_j
        term_com = local * self.local_compute_j
        # Only the served terminal (one per cluster) transmits and harvests.
        term_tx = np.zeros(battery.shape)
        term_tx.ravel()[flat] = link["terminal_transmit_j"]
        gain_j = np.zeros(battery.shape)
        gain_j.ravel()[flat] = link["charged_j"]
        new_battery = (
            ph.battery_update_j(
                battery, self.drain_j, term_com, term_tx, gain_j, p.battery_min_j, p.battery_max_j
            )
            * self.mask
        )
        term_com_sum = np.add.reduce(term_com, axis=1)
        uav_com_j = self.uav_compute_j * on
        total_j = move_j + uav_tx_j + uav_com_j + term_com_sum + link["terminal_transmit_j"]
        energy = dict(
            move_j=move_j,
            uav_transmit_j=uav_tx_j,
            uav_compute_j=uav_com_j,
            terminal_compute_j=term_com_sum,
            total_j=total_j,
        )
        return energy, new_battery

    def _finish_slot(
        self,
        position: np.ndarray,
        table: np.ndarray,
        new_battery: np.ndarray,
        offloaded: np.ndarray,
        local: np.ndarray,
        dropped: np.ndarray,
    ) -> SlotOutcome:
        """The slot's outcome (read before the state moves on), then the world at the next slot:
        the new positions and batteries and the next slot's task arrivals."""
        outcome = SlotOutcome(
            self.slot,
            position,
            table,
            self.battery_j,
            new_battery,
            self.tasks,
            offloaded,
            local,
            dropped,
            self.mask,
        )
        self.position_m = position
        self.battery_j = new_battery
        self.slot += 1
        self.tasks = self._task_plan[min(self.slot, self.physics.horizon_slots)]
        return outcome

    @property
    def done(self) -> bool:
        """Whether the horizon T has been reached."""
        return self.slot >= self.physics.horizon_slots
