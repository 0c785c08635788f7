"""One slot of the world for every UAV, compiled with numba.

``World.step_numpy`` is the readable reference; this kernel computes the same slot in one compiled
call (a loop over UAVs and their terminals in machine code), so a slot costs microseconds whatever
the fleet size. Every formula comes from ``multiswipt.physics`` (compiled here with
``numba.njit``) or from the world's ``LinkTable``; the kernel only sequences them. It writes the
per-UAV rows of ``multiswipt.outcome`` by name and reads its scalar parameters by name
(``PARAMS``). Equality with the numpy path over the same table is tested on random episodes.
"""

from __future__ import annotations

import hashlib
import math
import types
from pathlib import Path

import numpy as np

from multiswipt import physics as ph
from multiswipt.links import (
    L_DOWNLINK_BPS,
    L_HARVEST_W,
    L_INFO_S,
    L_OFFLOAD_J,
    L_OFFLOAD_S,
    L_UPLINK_BPS,
)
from multiswipt.outcome import (
    R_CHARGED_J,
    R_DOWNLINK_BPS,
    R_ENERGY_OBJECTIVE_UJ,
    R_HARVEST_S,
    R_HARVEST_W,
    R_HEADING_RAD,
    R_INFO_S,
    R_MOVE_J,
    R_OFFLOAD_S,
    R_OUT_OF_BOUND,
    R_SERVED,
    R_SERVED_DISTANCE_M,
    R_SERVED_INDEX,
    R_SERVED_WAS_LOWEST,
    R_SERVED_WEIGHT,
    R_SPEED_MPS,
    R_SWIPT_S,
    R_TASKS_DROPPED,
    R_TASKS_LOCAL,
    R_TASKS_OFFLOADED,
    R_TERMINAL_COMPUTE_J,
    R_TERMINAL_TRANSMIT_J,
    R_TIMING_VIOLATION,
    R_TOTAL_J,
    R_UAV_COMPUTE_J,
    R_UAV_TRANSMIT_J,
    R_UPLINK_BPS,
)

try:  # numba is a dependency; without it the world falls back to its numpy step.
    import numba
except ImportError:  # pragma: no cover - exercised only where numba has no wheel
    numba = None

#: Names of the scalar parameter vector the kernel reads, in order (see ``param_vector``).
PARAMS: tuple[str, ...] = (
    "max_speed_mps",
    "slot_s",
    "battery_floor_j",
    "local_compute_j",
    "uav_compute_j",
    "uav_compute_s",
    "drain_j",
    "battery_min_j",
    "battery_max_j",
    "uav_transmit_power_w",
    "serve_radius_m",
    "max_offload_j",
    "link_scale",
    "blade_power_w",
    "induced_power_w",
    "tip_speed_mps",
    "hover_induced_velocity_mps",
    "fuselage_drag_ratio",
    "air_density_kg_m3",
    "rotor_solidity",
    "rotor_disc_area_m2",
)
# Index constants, one per parameter: ``P_`` + the name in capitals (tests/test_world.py checks
# them). numba freezes module-level ints into the compiled code, so ``prm[P_SLOT_S]`` costs what
# ``prm[1]`` does.
P_MAX_SPEED_MPS = 0
P_SLOT_S = 1
P_BATTERY_FLOOR_J = 2  # E_min + reserve: below it a terminal neither offloads nor computes
P_LOCAL_COMPUTE_J = 3
P_UAV_COMPUTE_J = 4
P_UAV_COMPUTE_S = 5
P_DRAIN_J = 6  # daily drain per slot
P_BATTERY_MIN_J = 7
P_BATTERY_MAX_J = 8
P_UAV_TRANSMIT_POWER_W = 9
P_SERVE_RADIUS_M = 10
P_MAX_OFFLOAD_J = 11  # worst-case offloading energy inside the service radius
P_LINK_SCALE = 12  # LinkTable.scale: grid intervals per metre
P_BLADE_POWER_W = 13
P_INDUCED_POWER_W = 14
P_TIP_SPEED_MPS = 15
P_HOVER_INDUCED_VELOCITY_MPS = 16
P_FUSELAGE_DRAG_RATIO = 17
P_AIR_DENSITY_KG_M3 = 18
P_ROTOR_SOLIDITY = 19
P_ROTOR_DISC_AREA_M2 = 20


def param_vector(**values: float) -> np.ndarray:
    """The kernel's parameter vector from every ``PARAMS`` entry by name."""
    if set(values) != set(PARAMS):
        raise ValueError(
            f"param_vector: missing {sorted(set(PARAMS) - set(values))}, "
            f"unknown {sorted(set(values) - set(PARAMS))}"
        )
    return np.array([values[name] for name in PARAMS], dtype=float)


AVAILABLE = numba is not None


def _compile(jit, fn, **callees):
    """``fn`` compiled, with the physics functions it calls replaced by their compiled versions."""
    glb = {**fn.__globals__, **callees}
    clone = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    return jit(clone)


def _cache_dir() -> str:
    """A numba cache folder keyed by every source the compiled code reads.

    numba invalidates a cached function only when its own file changes, not when a function it
    calls or a constant it freezes (the outcome rows, the link columns) does; keying the folder by
    all of those files keeps an edited formula or layout from running stale code.
    """
    here = Path(__file__).resolve().parent
    sources = [here / name for name in ("physics.py", "outcome.py", "links.py")] + [Path(__file__)]
    digest = hashlib.sha1(b"".join(path.read_bytes() for path in sources)).hexdigest()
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
    energy_objective_from_sums_uj = _compile(
        jit, ph.energy_objective_from_sums_uj, jain_from_sums=jit(ph.jain_from_sums)
    )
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
def slot(
    speed_in,
    heading_in,
    position,
    lo_hi,
    txy,
    mask,
    battery,
    tasks,
    weights,
    link_rows,
    link_slopes,
    prm,
    out_pos,
    out_uav,
    out_battery,
    out_offloaded,
    out_local,
    out_dropped,
):
    """One slot of every UAV (motion, pick, link, energies, battery update; the phases
    ``world.step_numpy`` names one function each), writing the ``out_*`` arrays.

    The one function over the project's 80-line limit, on purpose: numba compiles it into one
    loop nest over UAVs and terminals whose temporaries stay in registers, and the slot is the
    hot path of every episode. ``tests/test_world.py`` holds it equal to ``step_numpy``."""
    n_uavs, width = battery.shape
    max_speed_mps, slot_s = prm[P_MAX_SPEED_MPS], prm[P_SLOT_S]
    floor_j, local_compute_j = prm[P_BATTERY_FLOOR_J], prm[P_LOCAL_COMPUTE_J]
    uav_compute_j, uav_compute_s = prm[P_UAV_COMPUTE_J], prm[P_UAV_COMPUTE_S]
    drain_j, battery_min_j, battery_max_j = (
        prm[P_DRAIN_J],
        prm[P_BATTERY_MIN_J],
        prm[P_BATTERY_MAX_J],
    )
    uav_transmit_power_w, serve_radius_m = prm[P_UAV_TRANSMIT_POWER_W], prm[P_SERVE_RADIUS_M]
    max_offload_j, link_scale = prm[P_MAX_OFFLOAD_J], prm[P_LINK_SCALE]
    intervals = link_rows.shape[0]
    link = np.empty(link_rows.shape[1])
    for n in range(n_uavs):
        speed_mps = min(max(speed_in[n], 0.0), max_speed_mps)
        heading_rad = heading_in[n]
        wanted_x = position[n, 0] + speed_mps * slot_s * math.cos(heading_rad)
        wanted_y = position[n, 1] + speed_mps * slot_s * math.sin(heading_rad)
        x = min(max(wanted_x, lo_hi[n, 0]), lo_hi[n, 2])
        y = min(max(wanted_y, lo_hi[n, 1]), lo_hi[n, 3])
        out_pos[n, 0] = x
        out_pos[n, 1] = y
        # The greedy rule: nearest terminal with a task that the link and its energy allow.
        best = -1
        best_dist_m = np.inf
        lowest_j = np.inf
        for m in range(width):
            if not mask[n, m]:
                continue
            battery_j = battery[n, m]
            lowest_j = min(lowest_j, battery_j)
            dist_m = math.hypot(txy[n, m, 0] - x, txy[n, m, 1] - y)
            if tasks[n, m] and dist_m <= serve_radius_m and dist_m < best_dist_m:
                budget_j = battery_j - floor_j
                affordable = budget_j > max_offload_j
                if not affordable:  # rare: near its reserve, check its own offloading energy
                    lerp_row(link_rows, link_slopes, link_scale, intervals, dist_m, link)
                    affordable = link[L_OFFLOAD_J] < budget_j
                if affordable:
                    best = m
                    best_dist_m = dist_m
        served = best >= 0
        down_bps = up_bps = offload_s = offload_j = info_s = harvest_w = 0.0
        harvest_s = swipt_s = charged_j = uav_transmit_j = served_battery_j = 0.0
        if served:
            served_battery_j = battery[n, best]
            lerp_row(link_rows, link_slopes, link_scale, intervals, best_dist_m, link)
            down_bps, up_bps = link[L_DOWNLINK_BPS], link[L_UPLINK_BPS]
            offload_s, offload_j = link[L_OFFLOAD_S], link[L_OFFLOAD_J]
            info_s, harvest_w = link[L_INFO_S], link[L_HARVEST_W]
            harvest_s = harvest_time_s(
                served_battery_j, battery_max_j, harvest_w, slot_s, offload_s
            )
            swipt_s = swipt_time_s(uav_compute_s, harvest_s, info_s)
            charged_j = harvest_w * harvest_s
            uav_transmit_j = transmit_energy_j(uav_transmit_power_w, info_s, harvest_s)
        n_offloaded = n_local = n_dropped = 0.0
        terminal_compute_j = sum_j = sum_sq_j2 = count = 0.0
        for m in range(width):
            if not mask[n, m]:
                out_battery[n, m] = 0.0
                out_offloaded[n, m] = False
                out_local[n, m] = False
                out_dropped[n, m] = False
                continue
            battery_j = battery[n, m]
            is_offloaded = served and m == best
            is_local = tasks[n, m] and not is_offloaded and (battery_j - floor_j) > local_compute_j
            is_dropped = tasks[n, m] and not is_offloaded and not is_local
            compute_j = local_compute_j if is_local else 0.0
            new_j = battery_update_j(
                battery_j,
                drain_j,
                compute_j,
                offload_j if is_offloaded else 0.0,
                charged_j if is_offloaded else 0.0,
                battery_min_j,
                battery_max_j,
            )
            out_battery[n, m] = new_j
            sum_j += new_j
            sum_sq_j2 += new_j * new_j
            count += 1.0
            out_offloaded[n, m] = is_offloaded
            out_local[n, m] = is_local
            out_dropped[n, m] = is_dropped
            terminal_compute_j += compute_j
            n_offloaded += is_offloaded
            n_local += is_local
            n_dropped += is_dropped
        move_j = (
            propulsion_power_w(
                speed_mps,
                prm[P_BLADE_POWER_W],
                prm[P_INDUCED_POWER_W],
                prm[P_TIP_SPEED_MPS],
                prm[P_HOVER_INDUCED_VELOCITY_MPS],
                prm[P_FUSELAGE_DRAG_RATIO],
                prm[P_AIR_DENSITY_KG_M3],
                prm[P_ROTOR_SOLIDITY],
                prm[P_ROTOR_DISC_AREA_M2],
            )
            * slot_s
        )
        served_compute_j = uav_compute_j if served else 0.0
        o = out_uav
        o[R_SPEED_MPS, n] = speed_mps
        o[R_HEADING_RAD, n] = heading_rad % (2.0 * math.pi)
        o[R_OUT_OF_BOUND, n] = (x != wanted_x) or (y != wanted_y)
        o[R_SERVED, n] = served
        o[R_SERVED_INDEX, n] = best
        o[R_SERVED_WAS_LOWEST, n] = served and served_battery_j <= lowest_j
        o[R_SERVED_WEIGHT, n] = weights[n, best] if served else 0.0
        o[R_SERVED_DISTANCE_M, n] = best_dist_m if served else -1.0
        o[R_DOWNLINK_BPS, n] = down_bps
        o[R_UPLINK_BPS, n] = up_bps
        o[R_HARVEST_W, n] = harvest_w
        o[R_OFFLOAD_S, n] = offload_s
        o[R_HARVEST_S, n] = harvest_s
        o[R_INFO_S, n] = info_s
        o[R_SWIPT_S, n] = swipt_s
        o[R_TIMING_VIOLATION, n] = served and (offload_s + swipt_s > slot_s * (1.0 + 1e-12))
        o[R_CHARGED_J, n] = charged_j
        o[R_MOVE_J, n] = move_j
        o[R_UAV_TRANSMIT_J, n] = uav_transmit_j
        o[R_UAV_COMPUTE_J, n] = served_compute_j
        o[R_TERMINAL_COMPUTE_J, n] = terminal_compute_j
        o[R_TERMINAL_TRANSMIT_J, n] = offload_j
        o[R_TOTAL_J, n] = (
            move_j + uav_transmit_j + served_compute_j + terminal_compute_j + offload_j
        )
        o[R_TASKS_OFFLOADED, n] = n_offloaded
        o[R_TASKS_LOCAL, n] = n_local
        o[R_TASKS_DROPPED, n] = n_dropped
        o[R_ENERGY_OBJECTIVE_UJ, n] = energy_objective_from_sums_uj(sum_j, sum_sq_j2, count)


if AVAILABLE:
    numba.config.CACHE_DIR = _previous_cache_dir
else:  # pragma: no cover
    slot = None
