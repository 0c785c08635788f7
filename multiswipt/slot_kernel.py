"""One slot of the world for every UAV, compiled with numba.

``World.step`` in numpy is the readable reference; this kernel computes the same slot in one
compiled call (a loop over UAVs and their terminals in machine code), so a slot costs
microseconds whatever the fleet size. Every formula comes from ``multiswipt.physics`` (compiled
here with ``numba.njit``) or from the world's ``LinkTable``; the kernel only sequences them.
Equality with the numpy path is tested on random episodes.
"""

from __future__ import annotations

import hashlib
import math
import types
from pathlib import Path

import numpy as np

from multiswipt import physics as ph

try:  # numba is a dependency; without it the world falls back to its numpy step.
    import numba
except ImportError:  # pragma: no cover - exercised only where numba has no wheel
    numba = None

#: Rows of the per-UAV output table, in order (the world's SlotOutcome fields of shape (N,)).
UAV_FIELDS = (
    "speed_mps", "heading_rad", "out_of_bound", "served", "served_index", "served_was_lowest",
    "served_weight", "served_distance_m", "downlink_bps", "uplink_bps", "harvest_w", "offload_s",
    "harvest_s", "info_s", "swipt_s", "timing_violation", "charged_j", "move_j", "uav_transmit_j",
    "uav_compute_j", "terminal_compute_j", "terminal_transmit_j", "total_j",
    "tasks_offloaded", "tasks_local", "tasks_dropped", "energy_objective_uj",
)
ROW = {name: i for i, name in enumerate(UAV_FIELDS)}

#: Layout of the scalar parameter vector.
PARAMS = (
    "max_speed_mps", "slot_s", "battery_floor_j", "local_compute_j", "uav_compute_j", "uav_compute_s",
    "drain_j", "battery_min_j", "battery_max_j", "uav_transmit_power_w", "serve_radius_m",
    "max_offload_j", "link_scale", "blade_power_w", "induced_power_w", "tip_speed_mps",
    "hover_induced_velocity_mps", "fuselage_drag_ratio", "air_density_kg_m3", "rotor_solidity",
    "rotor_disc_area_m2",
)

AVAILABLE = numba is not None


def _compile(jit, fn, **callees):
    """``fn`` compiled, with the physics functions it calls replaced by their compiled versions."""
    glb = {**fn.__globals__, **callees}
    clone = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    return jit(clone)


def _cache_dir() -> str:
    """A numba cache folder keyed by the physics and kernel sources.

    numba invalidates a cached function only when its own file changes, not when a function it
    calls does; keying the folder by both files keeps an edited formula from running stale code.
    """
    here = Path(__file__).resolve().parent
    digest = hashlib.sha1((here / "physics.py").read_bytes() + Path(__file__).read_bytes()).hexdigest()
    return str(here / "__pycache__" / f"numba_{digest[:12]}")


_previous_cache_dir = numba.config.CACHE_DIR if AVAILABLE else None
if AVAILABLE:
    numba.config.CACHE_DIR = _cache_dir()
    jit = numba.njit(cache=True, fastmath=False)
    harvest_time_s = jit(ph.harvest_time_s)
    swipt_time_s = jit(ph.swipt_time_s)
    transmit_energy_j = jit(ph.serving_transmit_energy_j)
    propulsion_power_w = jit(ph.propulsion_power_w)
    battery_update_j = jit(ph.battery_update_j)
    energy_objective_from_sums_uj = _compile(jit, ph.energy_objective_from_sums_uj,
                                             jain_from_sums=jit(ph.jain_from_sums))
else:  # pragma: no cover
    def jit(fn):
        return fn


@jit
def lerp_row(rows, slopes, scale, intervals, d, out):
    # LinkTable.__call__ for one distance.
    x = d * scale
    i = min(int(x), intervals - 1)
    f = x - i
    for k in range(rows.shape[1]):
        out[k] = rows[i, k] + slopes[i, k] * f


@jit
def slot(speed_in, heading_in, position, lo_hi, txy, mask, battery, tasks, weights,
         link_rows, link_slopes, prm,
         out_pos, out_uav, out_battery, out_offloaded, out_local, out_dropped):
    n_uavs, width = battery.shape
    vmax, tau, floor_j, local_j, uav_com_j, uav_com_s = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5]
    drain_j, e_min, e_max, p_tran, radius, max_off_j, scale = (prm[6], prm[7], prm[8], prm[9],
                                                              prm[10], prm[11], prm[12])
    intervals = link_rows.shape[0]
    link = np.empty(link_rows.shape[1])
    dist = np.empty(width)
    for n in range(n_uavs):
        v = min(max(speed_in[n], 0.0), vmax)
        th = heading_in[n]
        wx = position[n, 0] + v * tau * math.cos(th)
        wy = position[n, 1] + v * tau * math.sin(th)
        x = min(max(wx, lo_hi[n, 0]), lo_hi[n, 2])
        y = min(max(wy, lo_hi[n, 1]), lo_hi[n, 3])
        out_pos[n, 0] = x
        out_pos[n, 1] = y
        # The greedy rule: nearest terminal with a task that the link and its energy allow.
        best = -1
        best_d = np.inf
        lowest = np.inf
        for m in range(width):
            if not mask[n, m]:
                continue
            b = battery[n, m]
            lowest = min(lowest, b)
            d = math.hypot(txy[n, m, 0] - x, txy[n, m, 1] - y)
            dist[m] = d
            if tasks[n, m] and d <= radius and d < best_d:
                budget = b - floor_j
                ok = budget > max_off_j
                if not ok:
                    lerp_row(link_rows, link_slopes, scale, intervals, d, link)
                    ok = link[3] < budget
                if ok:
                    best = m
                    best_d = d
        served = best >= 0
        down = up = tau_up = off_j = t_id = harvest_w = t_eh = tau_s = charged = tx_j = 0.0
        b_s = 0.0
        if served:
            b_s = battery[n, best]
            lerp_row(link_rows, link_slopes, scale, intervals, best_d, link)
            down, up, tau_up, off_j, t_id, harvest_w = link[0], link[1], link[2], link[3], link[4], link[5]
            t_eh = harvest_time_s(b_s, e_max, harvest_w, tau, tau_up)
            tau_s = swipt_time_s(uav_com_s, t_eh, t_id)
            charged = harvest_w * t_eh
            tx_j = transmit_energy_j(p_tran, t_id, t_eh)
        n_off = n_loc = n_drop = 0.0
        com_sum = e_sum = e_sq = count = 0.0
        for m in range(width):
            if not mask[n, m]:
                out_battery[n, m] = 0.0
                out_offloaded[n, m] = False
                out_local[n, m] = False
                out_dropped[n, m] = False
                continue
            b = battery[n, m]
            is_off = served and m == best
            is_loc = tasks[n, m] and not is_off and (b - floor_j) > local_j
            is_drop = tasks[n, m] and not is_off and not is_loc
            com = local_j if is_loc else 0.0
            e_new = battery_update_j(b, drain_j, com, off_j if is_off else 0.0,
                                     charged if is_off else 0.0, e_min, e_max)
            out_battery[n, m] = e_new
            e_sum += e_new
            e_sq += e_new * e_new
            count += 1.0
            out_offloaded[n, m] = is_off
            out_local[n, m] = is_loc
            out_dropped[n, m] = is_drop
            com_sum += com
            n_off += is_off
            n_loc += is_loc
            n_drop += is_drop
        move_j = propulsion_power_w(v, prm[13], prm[14], prm[15], prm[16], prm[17], prm[18],
                                    prm[19], prm[20]) * tau
        u_com = uav_com_j if served else 0.0
        o = out_uav
        o[0, n] = v
        o[1, n] = th % (2.0 * math.pi)
        o[2, n] = (x != wx) or (y != wy)
        o[3, n] = served
        o[4, n] = best
        o[5, n] = served and b_s <= lowest
        o[6, n] = weights[n, best] if served else 0.0
        o[7, n] = best_d if served else -1.0
        o[8, n] = down
        o[9, n] = up
        o[10, n] = harvest_w
        o[11, n] = tau_up
        o[12, n] = t_eh
        o[13, n] = t_id
        o[14, n] = tau_s
        o[15, n] = served and (tau_up + tau_s > tau * (1.0 + 1e-12))
        o[16, n] = charged
        o[17, n] = move_j
        o[18, n] = tx_j
        o[19, n] = u_com
        o[20, n] = com_sum
        o[21, n] = off_j
        o[22, n] = move_j + tx_j + u_com + com_sum + off_j
        o[23, n] = n_off
        o[24, n] = n_loc
        o[25, n] = n_drop
        o[26, n] = energy_objective_from_sums_uj(e_sum, e_sq, count)


if AVAILABLE:
    numba.config.CACHE_DIR = _previous_cache_dir
else:  # pragma: no cover
    slot = None
