"""Counter-based random numbers: one independent stream per cluster, drawn without a loop.

Each draw is a pure function of (episode key, cluster id, slot, purpose, terminal slot), mixed by
SplitMix64. A cluster therefore sees the same task arrivals whether it is simulated alone or
inside a fleet, and all clusters are drawn in one vectorised call.
"""

from __future__ import annotations

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)

# Purposes keep the streams of different quantities apart.
TASKS = 1
BATTERY = 2
EPISODE = 3


def _mix(z: np.ndarray) -> np.ndarray:
    """SplitMix64 finaliser (uint64 in, uint64 out, wrap-around arithmetic)."""
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def _combine(h: np.ndarray, value: np.ndarray | int) -> np.ndarray:
    return _mix(h + _GOLDEN + np.asarray(value, dtype=np.uint64))


def stream_uniform(
    key: int, cluster_ids: np.ndarray, slot: int | np.ndarray, purpose: int, width: int
) -> np.ndarray:
    """Uniforms in [0, 1): shape (N, width) for one slot, (S, N, width) for an array of S slots.

    Row n is cluster ``cluster_ids[n]``'s stream, column m its m-th terminal.
    """
    slots = np.asarray(slot, dtype=np.uint64)
    with np.errstate(over="ignore"):
        h = _mix(np.asarray(key, dtype=np.uint64) + _GOLDEN)
        h = _combine(h, np.asarray(cluster_ids, dtype=np.uint64)[:, None])
        h = _combine(h, slots[..., None, None] if slots.ndim else slots)
        h = _combine(h, np.uint64(purpose))
        h = _combine(h, np.arange(width, dtype=np.uint64))
    # The top 53 bits give a double in [0, 1).
    return (h >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def episode_key(seed: int, index: int = 0) -> int:
    """A 63-bit episode key derived from a seed (and an episode index)."""
    with np.errstate(over="ignore"):
        h = _combine(_mix(np.asarray(seed, dtype=np.uint64) + _GOLDEN), np.uint64(EPISODE))
        h = _combine(h, np.uint64(index))
    return int(h >> np.uint64(1))
