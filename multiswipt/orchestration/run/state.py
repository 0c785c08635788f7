"""A training job's own state in its checkpoint folder, as data only: JSON plus one ``.npz``.

``trainer_state.json`` holds the counters and the curves so far, ``trainer_rng.npz`` the arrays of
the global random states (numpy's MT19937 key, torch's generator bytes). Nothing here is ever
unpickled: a folder holding the old ``trainer.pkl`` is refused with a line saying so.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from multiswipt.orchestration.errors import UserError, cause
from multiswipt.orchestration.run.folder import atomic_write_bytes, atomic_write_text

STATE_FILE = "trainer_state.json"
RNG_FILE = "trainer_rng.npz"
OLD_FILE = "trainer.pkl"


def _rng_to_data(rng: dict[str, Any]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    version, internal, gauss = rng["python"]
    kind, keys, pos, has_gauss, cached = rng["numpy"]
    plain = {
        "python": [version, list(internal), gauss],
        "numpy": [kind, int(pos), int(has_gauss), float(cached)],
    }
    arrays = {
        "numpy_keys": np.asarray(keys, dtype=np.uint32),
        "torch": rng["torch"].numpy().astype(np.uint8),
    }
    return plain, arrays


def _rng_from_data(plain: dict[str, Any], arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    import torch

    version, internal, gauss = plain["python"]
    kind, pos, has_gauss, cached = plain["numpy"]
    return {
        "python": (int(version), tuple(int(v) for v in internal), gauss),
        "numpy": (
            str(kind),
            np.asarray(arrays["numpy_keys"], dtype=np.uint32),
            int(pos),
            int(has_gauss),
            float(cached),
        ),
        "torch": torch.from_numpy(np.asarray(arrays["torch"], dtype=np.uint8).copy()),
    }


def write_trainer_state(where: Path, state: dict[str, Any]) -> None:
    """Write ``state`` (counters, curves, losses, evals, ``rng``) into the folder ``where``."""
    plain, arrays = _rng_to_data(state["rng"])
    data = {k: v for k, v in state.items() if k != "rng"}
    data["rng"] = plain
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    atomic_write_bytes(where / RNG_FILE, buf.getvalue())
    # NaN is kept as NaN (a PPO explained variance may be one) so a resume continues exactly.
    atomic_write_text(where / STATE_FILE, json.dumps(data, indent=1))


def _check_keys(where: Path, data: Any) -> dict[str, Any]:
    need = {
        "episodes": int,
        "steps": int,
        "wall_s": (int, float),
        "curves": list,
        "losses": list,
        "evals": list,
        "rng": dict,
    }
    if not isinstance(data, dict):
        raise UserError(f"{where / STATE_FILE}: corrupt trainer state (not a mapping)")
    for key, kind in need.items():
        if not isinstance(data.get(key), kind) or isinstance(data.get(key), bool):
            raise UserError(f"{where / STATE_FILE}: corrupt trainer state ({key})")
    if data["episodes"] < 0 or data["steps"] < 0 or not math.isfinite(data["wall_s"]):
        raise UserError(f"{where / STATE_FILE}: corrupt trainer state (negative counters)")
    return data


def read_trainer_state(where: Path) -> dict[str, Any]:
    """The state written by ``write_trainer_state``, with one-line errors naming the file."""
    from agents.base import CheckpointError, load_arrays

    path = where / STATE_FILE
    if not path.is_file():
        if (where / OLD_FILE).exists():
            raise UserError(
                f"{where / OLD_FILE}: old checkpoint format (a pickle, which this version "
                "never loads); start the run again"
            )
        raise UserError(f"{where}: corrupt checkpoint (no {STATE_FILE})")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        raise UserError(f"{path}: corrupt trainer state (not valid JSON)") from None
    data = _check_keys(where, data)
    try:
        arrays = load_arrays(where / RNG_FILE)
        data["rng"] = _rng_from_data(data["rng"], arrays)
    except CheckpointError as err:
        raise UserError(str(err)) from None
    except (KeyError, TypeError, ValueError) as err:
        raise UserError(f"{path}: corrupt trainer state (rng): {cause(err)}") from err
    return data
