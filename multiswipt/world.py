"""The simulator state of N UAVs over their clusters' terminals, stepped one slot at a time.

Terminals are held per cluster in padded (N, M) arrays (M = largest cluster, ``mask`` marks real
terminals), with a leading UAV axis on everything, so one slot for the whole fleet is a fixed
number of numpy calls: no Python loop over UAVs or terminals. One slot of the model lives here and
only here; ``reward`` and ``metrics`` read the ``SlotOutcome`` it returns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multiswipt import physics as ph
from multiswipt import streams
from multiswipt.config import PhysicsConfig


@dataclass(frozen=True)
class SlotOutcome:
    """Everything that happened in one slot; per-UAV arrays are (N,), per-terminal (N, M)."""

    slot: int
    position_m: np.ndarray          # (N, 2) position after the move
    speed_mps: np.ndarray           # (N,)
    heading_rad: np.ndarray         # (N,)
    out_of_bound: np.ndarray        # (N,) bool: the move left the region and was clipped
    served: np.ndarray              # (N,) bool: a terminal offloaded and was charged this slot
    served_index: np.ndarray        # (N,) int: padded index of the served terminal, -1 if none
    served_was_lowest: np.ndarray   # (N,) bool: it had the lowest battery of the cluster
    served_weight: np.ndarray       # (N,) w_i of the served terminal (0 if none)
    served_distance_m: np.ndarray   # (N,) horizontal distance to the served terminal (-1 if none)
    downlink_bps: np.ndarray        # (N,) rates of the served terminal (0 if none)
    uplink_bps: np.ndarray          # (N,)
    harvest_w: np.ndarray           # (N,) EH rate of the served terminal
    offload_s: np.ndarray           # (N,) tau_up
    harvest_s: np.ndarray           # (N,) t_eh
    info_s: np.ndarray              # (N,) t_id
    swipt_s: np.ndarray             # (N,) tau_S
    timing_violation: np.ndarray    # (N,) bool: tau_up + tau_S > tau
    charged_j: np.ndarray           # (N,) dE_charge of the served terminal
    move_j: np.ndarray              # (N,) E_u-move
    uav_transmit_j: np.ndarray      # (N,) E_u-tran
    uav_compute_j: np.ndarray       # (N,) E_u-com
    terminal_compute_j: np.ndarray  # (N,) sum of E_i-com over the cluster
    terminal_transmit_j: np.ndarray  # (N,) sum of E_i-tran over the cluster
    total_j: np.ndarray             # (N,) E_total of the slot
    battery_before_j: np.ndarray    # (N, M)
    battery_j: np.ndarray           # (N, M) after the update
    had_task: np.ndarray            # (N, M) bool
    offloaded: np.ndarray           # (N, M) bool
    local: np.ndarray               # (N, M) bool
    dropped: np.ndarray             # (N, M) bool
    mask: np.ndarray                # (N, M) bool: real terminals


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
    ) -> None:
        self.physics = physics
        labels = np.asarray(labels, dtype=np.int64)
        self.regions_m = np.asarray(regions_m, dtype=float).reshape(-1, 4)
        self.n_uavs = self.regions_m.shape[0]
        self.starts_m = np.asarray(starts_m, dtype=float).reshape(self.n_uavs, 2)
        self.cluster_ids = (np.arange(self.n_uavs) if cluster_ids is None
                            else np.asarray(cluster_ids, dtype=np.int64))
        sizes = np.bincount(labels, minlength=self.n_uavs)
        if sizes.shape[0] != self.n_uavs or np.any(sizes == 0):
            raise ValueError(f"labels: every cluster 0..{self.n_uavs - 1} needs at least one terminal")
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
        self.terminal_xy_m = np.where(self.mask[..., None], np.asarray(terminal_xy_m, float)[safe], 0.0)
        self.weights = np.where(self.mask, np.asarray(weights, float)[safe], 0.0)
        self.initial_battery_j = np.where(self.mask, np.asarray(initial_battery_j, float)[safe], 0.0)
        self.battery_resample = battery_resample
        self.battery_fractions = battery_fractions
        self._constants()
        self.episode_key = 0
        self.reset(0)

    def _constants(self) -> None:
        p = self.physics
        self.noise_w = ph.noise_power_w(p.bandwidth_hz, p.noise_density_dbm_per_hz)
        self.beam_radius_m = ph.beam_radius_m(p.altitude_m, p.beamwidth_rad)
        self.local_compute_j = ph.compute_energy_j(p.task_bits, p.cycles_per_bit, p.terminal_cpu_hz,
                                                   p.capacitance, p.cpu_exponent)
        self.uav_compute_j = ph.compute_energy_j(p.task_bits, p.cycles_per_bit, p.uav_cpu_hz,
                                                 p.capacitance, p.cpu_exponent)
        self.uav_compute_s = ph.compute_time_s(p.task_bits, p.cycles_per_bit, p.uav_cpu_hz)
        self.drain_j = p.daily_drain_w * p.slot_s

    # -- state -----------------------------------------------------------------------------
    def reset(self, episode_key: int) -> None:
        """Start an episode: UAVs at their starts, batteries at their initial levels, slot 0's tasks."""
        self.episode_key = int(episode_key)
        self.slot = 0
        self.position_m = self.starts_m.copy()
        if self.battery_resample:
            lo, hi = self.battery_fractions
            u = streams.stream_uniform(self.episode_key, self.cluster_ids, 0, streams.BATTERY, self.width)
            self.battery_j = np.where(self.mask, (lo + (hi - lo) * u) * self.physics.battery_max_j, 0.0)
        else:
            self.battery_j = self.initial_battery_j.copy()
        self.tasks = self._draw_tasks(0)

    def _draw_tasks(self, slot: int) -> np.ndarray:
        u = streams.stream_uniform(self.episode_key, self.cluster_ids, slot, streams.TASKS, self.width)
        return (u < self.physics.task_probability) & self.mask

    def action_to_motion(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Agent action in [-1, 1]^2 -> (speed v = (a0 + 1)/2 v_max, heading theta = (a1 + 1) pi)."""
        a = np.clip(np.asarray(action, dtype=float).reshape(self.n_uavs, 2), -1.0, 1.0)
        return (a[:, 0] + 1.0) * 0.5 * self.physics.max_speed_mps, (a[:, 1] + 1.0) * np.pi

    # -- one slot ---------------------------------------------------------------------------
    def step(self, speed_mps: np.ndarray, heading_rad: np.ndarray) -> SlotOutcome:
        """Advance every UAV by one slot; returns the slot's outcome."""
        p = self.physics
        speed = np.clip(np.asarray(speed_mps, dtype=float).reshape(self.n_uavs), 0.0, p.max_speed_mps)
        heading = np.asarray(heading_rad, dtype=float).reshape(self.n_uavs)
        step_m = speed[:, None] * p.slot_s * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        wanted = self.position_m + step_m
        lo, hi = self.regions_m[:, :2], self.regions_m[:, 2:]
        position = np.clip(wanted, lo, hi)
        out_of_bound = np.any(wanted < lo, axis=1) | np.any(wanted > hi, axis=1)

        # Links from each UAV to its own cluster's terminals, (N, M).
        diff = self.terminal_xy_m - position[:, None, :]
        dist = np.sqrt(np.sum(diff * diff, axis=-1))
        loss_db = ph.path_loss_db(dist, p.altitude_m, p.carrier_hz, p.los_a, p.los_b,
                                  p.eta_los_db, p.eta_nlos_db)
        gain = ph.channel_gain(loss_db)
        ant = ph.antenna_gain(dist, p.altitude_m, p.beamwidth_rad, p.antenna_gain_constant)
        down = ph.downlink_rate_bps(gain, ant, p.uav_transmit_power_w, p.power_split, self.noise_w,
                                    p.bandwidth_hz)
        up = ph.uplink_rate_bps(gain, ant, p.terminal_transmit_power_w, self.noise_w, p.bandwidth_hz)
        offload_s = ph.offload_time_s(p.task_bits, p.uplink_overhead_bits, up)
        offload_j = ph.offload_energy_j(p.terminal_transmit_power_w, np.where(np.isfinite(offload_s), offload_s, 0.0))

        battery = self.battery_j
        budget_j = battery - (p.battery_min_j + p.reserve_j)
        tasks = self.tasks
        # The greedy rule: serve the nearest terminal with a task that both links and its energy allow.
        servable = (tasks & (ant > 0.0) & (down >= p.min_rate_bps) & (up >= p.min_rate_bps)
                    & (offload_j < budget_j))
        key = np.where(servable, dist, np.inf)
        pick = np.argmin(key, axis=1)
        rows = np.arange(self.n_uavs)
        served = servable[rows, pick]
        offloaded = np.zeros_like(servable)
        offloaded[rows, pick] = served
        local = tasks & ~offloaded & (self.local_compute_j < budget_j)
        dropped = tasks & ~offloaded & ~local

        # Served terminal's SWIPT timing and harvest, (N,).
        g_s, a_s = gain[rows, pick], ant[rows, pick]
        down_s = np.where(served, down[rows, pick], 0.0)
        up_s = np.where(served, up[rows, pick], 0.0)
        harvest_w = np.where(served, ph.harvest_power_w(
            ph.harvested_input_power_w(g_s, a_s, p.uav_transmit_power_w, p.power_split),
            p.harvest_max_w, p.harvest_a, p.harvest_b_w), 0.0)
        tau_up = np.where(served, offload_s[rows, pick], 0.0)
        t_eh = np.where(served, ph.harvest_time_s(battery[rows, pick], p.battery_max_j, harvest_w,
                                                  p.slot_s, tau_up), 0.0)
        t_id = np.where(served, ph.info_decoding_time_s(p.downlink_bits, p.downlink_overhead_bits,
                                                        np.where(served, down_s, 1.0)), 0.0)
        t_c = np.where(served, self.uav_compute_s, 0.0)
        tau_s = ph.swipt_time_s(t_c, t_eh, t_id)
        violation = served & (tau_up + tau_s > p.slot_s * (1.0 + 1e-12))
        charged_j = harvest_w * t_eh
        lowest_j = np.min(np.where(self.mask, battery, np.inf), axis=1)
        served_was_lowest = served & (battery[rows, pick] <= lowest_j)

        # Energies of the slot.
        move_j = ph.propulsion_power_w(speed, p.blade_power_w, p.induced_power_w, p.tip_speed_mps,
                                       p.hover_induced_velocity_mps, p.fuselage_drag_ratio,
                                       p.air_density_kg_m3, p.rotor_solidity,
                                       p.rotor_disc_area_m2) * p.slot_s
        uav_tx_j = ph.uav_transmit_energy_j(p.uav_transmit_power_w, t_id, t_eh, served)
        uav_com_j = np.where(served, self.uav_compute_j, 0.0)
        term_com = np.where(local, self.local_compute_j, 0.0)
        term_tx = np.where(offloaded, offload_j, 0.0)
        gain_j = np.zeros_like(battery)
        gain_j[rows, pick] = np.where(served, charged_j, 0.0)
        new_battery = np.where(
            self.mask,
            ph.battery_update_j(battery, self.drain_j, term_com, term_tx, gain_j, p.battery_min_j,
                                p.battery_max_j),
            0.0)
        term_com_sum = term_com.sum(axis=1)
        term_tx_sum = term_tx.sum(axis=1)
        total_j = move_j + uav_tx_j + uav_com_j + term_com_sum + term_tx_sum

        outcome = SlotOutcome(
            slot=self.slot, position_m=position, speed_mps=speed, heading_rad=np.mod(heading, 2 * np.pi),
            out_of_bound=out_of_bound, served=served, served_index=np.where(served, pick, -1),
            served_was_lowest=served_was_lowest, served_weight=np.where(served, self.weights[rows, pick], 0.0),
            served_distance_m=np.where(served, dist[rows, pick], -1.0),
            downlink_bps=down_s, uplink_bps=up_s, harvest_w=harvest_w, offload_s=tau_up,
            harvest_s=t_eh, info_s=t_id, swipt_s=tau_s, timing_violation=violation,
            charged_j=charged_j, move_j=move_j, uav_transmit_j=uav_tx_j, uav_compute_j=uav_com_j,
            terminal_compute_j=term_com_sum, terminal_transmit_j=term_tx_sum, total_j=total_j,
            battery_before_j=battery, battery_j=new_battery, had_task=tasks, offloaded=offloaded,
            local=local, dropped=dropped, mask=self.mask,
        )
        self.position_m = position
        self.battery_j = new_battery
        self.slot += 1
        self.tasks = self._draw_tasks(self.slot)
        return outcome

    @property
    def done(self) -> bool:
        """Whether the horizon T has been reached."""
        return self.slot >= self.physics.horizon_slots
