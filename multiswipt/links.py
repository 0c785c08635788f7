"""The link chain of a terminal at a horizontal distance, the service radius, and their table.

distance -> path loss -> channel and antenna gains -> rates -> offloading time and energy, ID
time, harvest rate: chained here once from a ``PhysicsConfig``, for the world (and through its
``LinkTable``, the compiled kernel), ``multiswipt inspect`` and the tests. Every formula is a
``multiswipt.physics`` function; a change to the harvester, the channel or the rates touches
``physics.py`` and, if the chain itself changes, this module only.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from multiswipt import physics as ph
from multiswipt.config import PhysicsConfig

#: The link figures that depend on distance alone, in ``LinkTable`` column order.
LINK_FIELDS: tuple[str, ...] = (
    "downlink_bps",
    "uplink_bps",
    "offload_s",
    "offload_j",
    "info_s",
    "harvest_w",
)
# Column constants, one per field in order (plain ints, which the compiled kernel freezes as
# constants; tests/test_world.py checks them against LINK_FIELDS).
L_DOWNLINK_BPS, L_UPLINK_BPS, L_OFFLOAD_S, L_OFFLOAD_J, L_INFO_S, L_HARVEST_W = range(
    len(LINK_FIELDS)
)

#: Bisection steps of the service radius (a relative width of 1e-12 ends it sooner).
_BISECT_STEPS = 200


def noise_w(p: PhysicsConfig) -> float:
    """Noise power sigma^2 of the scenario's bandwidth (W)."""
    return ph.noise_power_w(p.bandwidth_hz, p.noise_density_dbm_per_hz)


def _gains(p: PhysicsConfig, dist_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Path loss (dB), channel gain h_i and antenna gain G_i at horizontal distances."""
    loss_db = ph.path_loss_db(
        dist_m, p.altitude_m, p.carrier_hz, p.los_a, p.los_b, p.eta_los_db, p.eta_nlos_db
    )
    gain = ph.channel_gain(loss_db)
    antenna = ph.antenna_gain(dist_m, p.altitude_m, p.beamwidth_rad, p.antenna_gain_constant)
    return loss_db, gain, antenna


def _rates_bps(
    p: PhysicsConfig, gain: np.ndarray, antenna: np.ndarray, noise: float
) -> tuple[np.ndarray, np.ndarray]:
    down = ph.downlink_rate_bps(
        gain, antenna, p.uav_transmit_power_w, p.power_split, noise, p.bandwidth_hz
    )
    up = ph.uplink_rate_bps(gain, antenna, p.terminal_transmit_power_w, noise, p.bandwidth_hz)
    return down, up


def link_chain(p: PhysicsConfig, dist_m: np.ndarray | float) -> dict[str, np.ndarray]:
    """Every figure of the chain at horizontal distance(s) ``dist_m``, by name: ``path_loss_db``,
    ``channel_gain``, ``antenna_gain``, then ``LINK_FIELDS``. Outside the beam the rates and the
    harvest are 0 and the times infinite."""
    d = np.asarray(dist_m, dtype=float)
    loss_db, gain, antenna = _gains(p, d)
    down, up = _rates_bps(p, gain, antenna, noise_w(p))
    offload_s = ph.offload_time_s(p.task_bits, p.uplink_overhead_bits, up)
    harvest_w = ph.harvest_power_w(
        ph.harvested_input_power_w(gain, antenna, p.uav_transmit_power_w, p.power_split),
        p.harvest_max_w,
        p.harvest_a,
        p.harvest_b_w,
    )
    return {
        "path_loss_db": loss_db,
        "channel_gain": gain,
        "antenna_gain": antenna,
        "downlink_bps": down,
        "uplink_bps": up,
        "offload_s": offload_s,
        "offload_j": ph.offload_energy_j(p.terminal_transmit_power_w, offload_s),
        "info_s": ph.info_decoding_time_s(p.downlink_bits, p.downlink_overhead_bits, down),
        "harvest_w": harvest_w,
    }


def link_figures(p: PhysicsConfig, dist_m: np.ndarray) -> np.ndarray:
    """``LINK_FIELDS`` at horizontal distances (...), stacked: (len(LINK_FIELDS), ...)."""
    chain = link_chain(p, dist_m)
    return np.stack([chain[name] for name in LINK_FIELDS])


def service_radius_m(p: PhysicsConfig) -> float:
    """Largest horizontal distance at which a terminal can be served: inside the beam and with
    R_min met on both links; -1 if nowhere (not even straight below the UAV).

    Rates fall monotonically with distance (longer range, lower LoS probability), so the radius is
    the beam edge (with ``physics.BEAM_EDGE_RTOL``'s slack, as ``antenna_gain`` counts it) or the
    first R_min crossing, found by bisection on the physics functions.
    """
    noise = noise_w(p)

    def worst_rate_bps(d: float) -> float:
        _, gain, antenna = _gains(p, np.array([d]))
        down, up = _rates_bps(p, gain, antenna, noise)
        return float(min(down[0], up[0]))

    edge = ph.beam_radius_m(p.altitude_m, p.beamwidth_rad) * (1.0 + ph.BEAM_EDGE_RTOL)
    at_centre = worst_rate_bps(0.0)
    if at_centre < p.min_rate_bps or at_centre <= 0.0:
        return -1.0
    if worst_rate_bps(edge) >= p.min_rate_bps:
        return edge
    lo, hi = 0.0, edge
    for _ in range(_BISECT_STEPS):
        mid = 0.5 * (lo + hi)
        if worst_rate_bps(mid) >= p.min_rate_bps:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * max(edge, 1.0):
            break
    return lo


class LinkTable:
    """The link figures of a terminal as a function of its horizontal distance, tabulated.

    Within the service radius every link figure (``LINK_FIELDS``) depends on the horizontal
    distance alone, so the world evaluates the chain once on a uniform grid and interpolates
    linearly: a handful of numpy calls per slot instead of dozens. With 2^13 intervals the
    relative error stays below 1e-7 (tested against the physics functions);
    ``World(exact_links=True)`` skips the table.

    Args:
        exact: the figures at distances, ``(len(LINK_FIELDS), ...)`` (e.g. ``link_figures``
            bound to a ``PhysicsConfig``).
        radius_m: the table covers [0, radius_m].
        intervals: grid intervals.
    """

    def __init__(
        self, exact: Callable[[np.ndarray], np.ndarray], radius_m: float, intervals: int = 8192
    ) -> None:
        self.radius_m = radius_m
        self.intervals = intervals
        self.grid_m = np.linspace(0.0, radius_m, intervals + 1)
        values = exact(self.grid_m) if radius_m > 0 else exact(np.zeros(intervals + 1))
        self.values = np.where(np.isfinite(values), values, 0.0)
        # Row-major by grid point, so one gather fetches every field of a distance.
        self.rows = np.ascontiguousarray(self.values[:, :-1].T)
        self.slopes = np.ascontiguousarray(np.diff(self.values, axis=1).T)
        self.scale = intervals / radius_m if radius_m > 0 else 0.0

    @classmethod
    def of(cls, p: PhysicsConfig, radius_m: float, intervals: int = 8192) -> LinkTable:
        """The table of a physics configuration's link chain over [0, radius_m]."""
        return cls(lambda d: link_figures(p, d), radius_m, intervals)

    def __call__(self, dist_m: np.ndarray) -> np.ndarray:
        """Fields (K, ...) at distances (...) in [0, radius]."""
        x = dist_m * self.scale
        i = np.minimum(x.astype(np.intp), self.intervals - 1)
        out = self.rows[i] + self.slopes[i] * (x - i)[..., None]
        return np.moveaxis(out, -1, 0)
