"""The paper's system model as pure, vectorised numpy functions (SI units).

Every function takes floats or numpy arrays of any broadcastable shape and returns arrays; none
holds state or reads a config object. The functions the compiled slot kernel uses
(``multiswipt.slot_kernel``) are also valid numba code on floats, so the kernel calls these very
formulas. Equation numbers are the paper's (Sec. II, system model);
``docs/MODEL.md`` maps each one to its function. The whole domain is safe: the UAV straight above
a terminal, speed 0, a terminal at the beam edge, a full battery and a harvest rate of 0 all give
finite numbers.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

SPEED_OF_LIGHT_MPS = 3e8
# Thermal noise density used by the paper (-174 dBm/Hz).
NOISE_DENSITY_DBM_PER_HZ = -174.0
# Below this rate a link carries nothing; keeps 1/R finite.
_RATE_FLOOR_BPS = 1e-9
# Relative slack on the beam edge, so H tan(beta) at the edge is not lost to rounding.
BEAM_EDGE_RTOL = 1e-12


def horizontal_distance_m(uav_xy_m: ArrayLike, terminal_xy_m: ArrayLike) -> np.ndarray:
    """Horizontal distance d_i = ||(x_u - x_i, y_u - y_i)||; the last axis holds (x, y)."""
    diff = np.asarray(uav_xy_m, dtype=float) - np.asarray(terminal_xy_m, dtype=float)
    return np.sqrt(np.sum(diff * diff, axis=-1))


def slant_distance_m(horizontal_m: ArrayLike, altitude_m: ArrayLike) -> np.ndarray:
    """3-D distance r_i = sqrt(d_i^2 + H^2) (the slant range in eq. (2))."""
    d = np.asarray(horizontal_m, dtype=float)
    return np.sqrt(d * d + np.asarray(altitude_m, dtype=float) ** 2)


def elevation_deg(horizontal_m: ArrayLike, altitude_m: ArrayLike) -> np.ndarray:
    """Elevation angle theta = (180/pi) atan(H / d_i), 90 degrees straight above (Sec. II-B1).

    ``arctan2`` keeps d_i = 0 finite.
    """
    return np.degrees(
        np.arctan2(np.asarray(altitude_m, dtype=float), np.asarray(horizontal_m, dtype=float))
    )


def los_probability(elevation_deg_: ArrayLike, a1: float, b1: float) -> np.ndarray:
    """LoS probability P_LoS = 1 / (1 + a1 exp(-b1 (theta - a1))) (Sec. II-B1, after Al-Hourani)."""
    theta = np.asarray(elevation_deg_, dtype=float)
    return 1.0 / (1.0 + a1 * np.exp(-b1 * (theta - a1)))


def path_loss_db(
    horizontal_m: ArrayLike,
    altitude_m: float,
    carrier_hz: float,
    los_a: float,
    los_b: float,
    eta_los_db: float,
    eta_nlos_db: float,
) -> np.ndarray:
    """Mean path loss L_i = 20 log10(4 pi f_c r_i / c) + P_LoS eta_LoS + (1 - P_LoS) eta_NLoS
    (eq. (2))."""
    r = slant_distance_m(horizontal_m, altitude_m)
    p_los = los_probability(elevation_deg(horizontal_m, altitude_m), los_a, los_b)
    free_space = 20.0 * np.log10(4.0 * np.pi * carrier_hz * r / SPEED_OF_LIGHT_MPS)
    return free_space + p_los * eta_los_db + (1.0 - p_los) * eta_nlos_db


def channel_gain(path_loss_db_: ArrayLike) -> np.ndarray:
    """Linear channel power gain h_i = 10^(-L_i / 10) (Sec. II-B1, after eq. (2))."""
    return np.power(10.0, -np.asarray(path_loss_db_, dtype=float) / 10.0)


def beam_radius_m(altitude_m: float, beamwidth_rad: float) -> float:
    """Ground radius of the directional beam, H tan(beta)."""
    return float(altitude_m * np.tan(beamwidth_rad))


def antenna_gain(
    horizontal_m: ArrayLike, altitude_m: float, beamwidth_rad: float, gain_constant: float = 2.28
) -> np.ndarray:
    """Directional antenna gain G_i = 2.28 / beta^2 inside the beam (d_i <= H tan beta), else 0
    (eq. (3)).

    The edge test allows a 1e-12 relative slack so a terminal exactly on the computed edge counts
    as inside despite rounding in tan().
    """
    d = np.asarray(horizontal_m, dtype=float)
    edge = beam_radius_m(altitude_m, beamwidth_rad) * (1.0 + BEAM_EDGE_RTOL)
    return np.where(d <= edge, gain_constant / beamwidth_rad**2, 0.0)


def noise_power_w(
    bandwidth_hz: float, density_dbm_per_hz: float = NOISE_DENSITY_DBM_PER_HZ
) -> float:
    """Noise power sigma^2 = 10^((N0_dBm - 30) / 10) B (W)."""
    return float(10.0 ** ((density_dbm_per_hz - 30.0) / 10.0) * bandwidth_hz)


def downlink_snr(
    gain: ArrayLike,
    antenna_gain_: ArrayLike,
    transmit_power_w: float,
    power_split: float,
    noise_w: float,
) -> np.ndarray:
    """Information-decoding SNR gamma_i = (1 - eta) h_i P_tran G_i / sigma^2 (eq. (4))."""
    return (
        (1.0 - power_split)
        * np.asarray(gain)
        * transmit_power_w
        * np.asarray(antenna_gain_)
        / noise_w
    )


def shannon_rate_bps(snr: ArrayLike, bandwidth_hz: float) -> np.ndarray:
    """Rate B log2(1 + SNR) (eqs. (5) and (6))."""
    return bandwidth_hz * np.log2(1.0 + np.asarray(snr, dtype=float))


def downlink_rate_bps(
    gain: ArrayLike,
    antenna_gain_: ArrayLike,
    transmit_power_w: float,
    power_split: float,
    noise_w: float,
    bandwidth_hz: float,
) -> np.ndarray:
    """Downlink rate R_down = B log2(1 + gamma_i) (eq. (5)); 0 outside the beam."""
    return shannon_rate_bps(
        downlink_snr(gain, antenna_gain_, transmit_power_w, power_split, noise_w), bandwidth_hz
    )


def uplink_rate_bps(
    gain: ArrayLike,
    antenna_gain_: ArrayLike,
    terminal_power_w: float,
    noise_w: float,
    bandwidth_hz: float,
) -> np.ndarray:
    """Uplink (offloading) rate R_up = B log2(1 + P_i h_i G_i / sigma^2) (eq. (6)); 0 outside
    the beam."""
    snr = terminal_power_w * np.asarray(gain) * np.asarray(antenna_gain_) / noise_w
    return shannon_rate_bps(snr, bandwidth_hz)


def harvested_input_power_w(
    gain: ArrayLike, antenna_gain_: ArrayLike, transmit_power_w: float, power_split: float
) -> np.ndarray:
    """RF power reaching the harvester, P_in = eta P_tran h_i G_i (the argument of F in eq. (8))."""
    return power_split * transmit_power_w * np.asarray(gain) * np.asarray(antenna_gain_)


def harvest_power_w(
    input_power_w: ArrayLike, saturation_w: float, a2: float, b2: float
) -> np.ndarray:
    """Logistic non-linear harvester F(P_in) (eq. (7)); the EH rate E_u->i of eq. (8).

    F(P) = (P_max / (1 + exp(-a2 (P - b2))) - P_max Omega) / (1 - Omega),
    Omega = 1 / (1 + exp(a2 b2)),
    so F(0) = 0 exactly and F saturates at P_max.
    """
    p = np.asarray(input_power_w, dtype=float)
    omega = 1.0 / (1.0 + np.exp(a2 * b2))
    logistic = saturation_w / (1.0 + np.exp(-a2 * (p - b2)))
    return np.maximum((logistic - saturation_w * omega) / (1.0 - omega), 0.0)


def transfer_time_s(bits: ArrayLike, rate_bps: ArrayLike) -> np.ndarray:
    """Time to move ``bits`` at ``rate_bps``; infinite when the rate is 0 (no link)."""
    rate = np.asarray(rate_bps, dtype=float)
    safe = np.maximum(rate, _RATE_FLOOR_BPS)
    return np.where(rate > _RATE_FLOOR_BPS, np.asarray(bits, dtype=float) / safe, np.inf)


def offload_time_s(task_bits: float, overhead_bits: float, uplink_bps: ArrayLike) -> np.ndarray:
    """Offloading time tau_up = (D + delta_up) / R_up (Sec. II-A, after eq. (1))."""
    return transfer_time_s(task_bits + overhead_bits, uplink_bps)


def info_decoding_time_s(
    downlink_bits: float, overhead_bits: float, downlink_bps: ArrayLike
) -> np.ndarray:
    """Information-decoding time t_id = (D_r + delta_down) / R_down (the third term of tau_S,
    after eq. (1))."""
    return transfer_time_s(downlink_bits + overhead_bits, downlink_bps)


def compute_time_s(task_bits: float, cycles_per_bit: float, cpu_hz: float) -> float:
    """Computation time C D / f (the compute times in eqs. (9) and (11))."""
    return float(cycles_per_bit * task_bits / cpu_hz)


def harvest_time_s(
    battery_j: ArrayLike,
    battery_max_j: float,
    harvest_w: ArrayLike,
    slot_s: float,
    offload_s: ArrayLike,
) -> np.ndarray:
    """Energy-harvesting time t_eh = min((E_max - E_i) / E_rate, tau - tau_up) (the second term
    of tau_S, after eq. (1)).

    A full battery gives 0; a harvest rate of 0 gives the formula's limit, the remaining slot time;
    neither divides by zero, and the remaining time is never negative.
    """
    room_j = np.maximum(battery_max_j - battery_j, 0.0)
    remaining_s = np.maximum(slot_s - offload_s, 0.0)
    # room / max(rate, tiny) is huge for rate 0 unless room is 0 too; both cases end at the min.
    fill_s = room_j / np.maximum(harvest_w, 1e-300)
    return np.minimum(fill_s, remaining_s)


def swipt_time_s(compute_s: ArrayLike, harvest_s: ArrayLike, info_s: ArrayLike) -> np.ndarray:
    """SWIPT phase tau_S = max(t_c, t_eh, t_id) (after eq. (1)); eq. (1) requires
    tau_up + tau_S <= tau."""
    return np.maximum(np.maximum(compute_s, harvest_s), info_s)


def cpu_power_w(cpu_hz: ArrayLike, capacitance: float, exponent: float) -> np.ndarray:
    """Dynamic CPU power P = k f^nu (Sec. II-C, after eq. (9))."""
    return capacitance * np.power(np.asarray(cpu_hz, dtype=float), exponent)


def compute_energy_j(
    task_bits: float, cycles_per_bit: float, cpu_hz: float, capacitance: float, exponent: float
) -> float:
    """Energy to compute one task, k f^nu * C D / f (eqs. (9) and (11)): local (E_i_com) or on
    the UAV (E_u_com)."""
    return float(
        cpu_power_w(cpu_hz, capacitance, exponent)
        * compute_time_s(task_bits, cycles_per_bit, cpu_hz)
    )


def offload_energy_j(terminal_power_w: float, offload_s: ArrayLike) -> np.ndarray:
    """Terminal transmit energy for offloading, E_i_tran = P_i tau_up (Sec. II-D2; its reserve
    constraint is eq. (14))."""
    return terminal_power_w * np.asarray(offload_s, dtype=float)


def serving_transmit_energy_j(
    transmit_power_w: float, info_s: ArrayLike, harvest_s: ArrayLike
) -> np.ndarray:
    """UAV transmit energy of a serving slot, P_tran max(t_id, t_eh) (Sec. II-D1, E_u-tran in
    eq. (12))."""
    return transmit_power_w * np.maximum(info_s, harvest_s)


def uav_transmit_energy_j(
    transmit_power_w: float, info_s: ArrayLike, harvest_s: ArrayLike, serving: ArrayLike
) -> np.ndarray:
    """UAV transmit energy E_u_tran: ``serving_transmit_energy_j`` where it serves a terminal,
    else 0."""
    return np.where(serving, serving_transmit_energy_j(transmit_power_w, info_s, harvest_s), 0.0)


def propulsion_power_w(
    speed_mps: ArrayLike,
    blade_power_w: float,
    induced_power_w: float,
    tip_speed_mps: float,
    hover_induced_velocity_mps: float,
    fuselage_drag_ratio: float,
    air_density_kg_m3: float,
    rotor_solidity: float,
    rotor_disc_area_m2: float,
) -> np.ndarray:
    """Rotary-wing propulsion power P(v) (E_u-move of eq. (12), after Zeng, Xu & Zhang 2019).

    P(v) = P0 (1 + 3 v^2 / U_tip^2) + P_ind (sqrt(1 + v^4 / (4 v0^4)) - v^2 / (2 v0^2))^(1/2)
           + 0.5 d0 rho s A v^3.
    The induced term is written in a cancellation-free form, so it stays positive at high speed.
    """
    v = np.abs(speed_mps)
    v2 = v * v
    blade = blade_power_w * (1.0 + 3.0 * v2 / tip_speed_mps**2)
    # sqrt(1 + x^2) - x == 1 / (sqrt(1 + x^2) + x) with x = v^2 / (2 v0^2): no cancellation.
    x = v2 / (2.0 * hover_induced_velocity_mps**2)
    induced = induced_power_w * np.sqrt(1.0 / (np.sqrt(1.0 + x * x) + x))
    parasite = (
        0.5 * fuselage_drag_ratio * air_density_kg_m3 * rotor_solidity * rotor_disc_area_m2 * v2 * v
    )
    return blade + induced + parasite


def battery_update_j(
    battery_j: ArrayLike,
    drain_j: ArrayLike,
    compute_j: ArrayLike,
    transmit_j: ArrayLike,
    harvested_j: ArrayLike,
    battery_min_j: float,
    battery_max_j: float,
) -> np.ndarray:
    """Terminal battery E_i(t+1) = clip(E_i - dE1 - E_i_com - E_i_tran + dE_charge, E_min, E_max)
    (eq. (15), with dE2 the harvested energy)."""
    nxt = battery_j - drain_j - compute_j - transmit_j + harvested_j
    return np.minimum(np.maximum(nxt, battery_min_j), battery_max_j)


def jain_from_sums(total: ArrayLike, squares: ArrayLike, count: ArrayLike) -> np.ndarray:
    """Jain fairness from sum E_i, sum E_i^2 and I: (sum E_i)^2 / (I sum E_i^2) (eq. (18)); 1
    when all are 0."""
    # All-zero energies: 0/0 -> 1 (perfectly fair), by adding 1 to both sides exactly then.
    zero = squares == 0.0
    return (total * total + zero) / (count * squares + zero)


def energy_objective_from_sums_uj(
    total: ArrayLike, squares: ArrayLike, count: ArrayLike
) -> np.ndarray:
    """F_energy = J * mean_i E_i in uJ (eq. (17)), from sum E_i, sum E_i^2 and I (I >= 1)."""
    return jain_from_sums(total, squares, count) * (total / np.maximum(count, 1)) * 1e6


def _masked_sums(values: ArrayLike, mask: ArrayLike | None, axis: int):
    e = np.asarray(values, dtype=float)
    if mask is None:
        n = e.shape[axis]
    else:
        e = e * mask
        n = np.add.reduce(mask, axis=axis)
    return np.add.reduce(e, axis=axis), np.add.reduce(e * e, axis=axis), n


def jain_index(values: ArrayLike, mask: ArrayLike | None = None, axis: int = -1) -> np.ndarray:
    """Jain fairness J = (sum E_i)^2 / (I sum E_i^2) along ``axis`` (eq. (18)); 1 when all are 0.

    ``mask`` (same shape, bool) restricts the index to the terminals it marks, so clusters of
    different sizes padded into one array each get their own index.
    """
    return jain_from_sums(*_masked_sums(values, mask, axis))


def jain_above_floor(
    values: ArrayLike, floor: float, mask: ArrayLike | None = None, axis: int = -1
) -> np.ndarray:
    """Jain's index (eq. (18)) of the energy above ``floor`` (E_min): 0 when every battery is at
    the floor, so a drained network does not score as fair (eq. (18)'s 0/0 = 1 does)."""
    above = np.maximum(np.asarray(values, dtype=float) - floor, 0.0)
    total, squares, n = _masked_sums(above, mask, axis)
    return np.where(squares > 0.0, total * total / np.maximum(n * squares, 1e-300), 0.0)


def mean_energy(values: ArrayLike, mask: ArrayLike | None = None, axis: int = -1) -> np.ndarray:
    """Mean of ``values`` along ``axis`` over the entries ``mask`` marks (0 for an empty mask)."""
    total, _, n = _masked_sums(values, mask, axis)
    return total / np.maximum(n, 1)


def energy_objective_uj(
    batteries_j: ArrayLike, mask: ArrayLike | None = None, axis: int = -1
) -> np.ndarray:
    """Fairness-weighted mean energy F_energy = J * mean_i E_i, in uJ (eq. (17))."""
    return energy_objective_from_sums_uj(*_masked_sums(batteries_j, mask, axis))
