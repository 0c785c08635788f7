"""The scenario schema's building blocks: the strict base of every section, the way a check names
its field, and the bounds the sections check against (``multiswipt.config`` holds the sections)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=False, allow_inf_nan=False)


#: Most terminals (and UAVs) a scenario may place: layouts and k-means are sized for thousands.
MAX_TERMINALS = 100_000
#: Largest seed: numpy's legacy generator and scikit-learn take seeds below 2**32.
MAX_SEED = 2**32 - 1
#: Largest coordinate magnitude (m): distances stay far from overflow in every formula.
MAX_COORD_M = 1e7
#: Most cells of the Poisson-disk background grid (area / spacing^2 * 2).
MAX_GRID_CELLS = 4_000_000
#: Set-up work bounds: terminals x clusters x k-means inits, the balanced flow's edges, and the
#: terminals of blobs with a minimum spacing (a quadratic sampler).
MAX_KMEANS_WORK = 1e10
MAX_BALANCED_EDGES = 1e7
MAX_SPACED_BLOBS = 20_000


def _field_error(field: str, message: str) -> ValueError:
    # The '@field:' prefix lets the formatter append the field to the section's key path.
    return ValueError(f"@{field}: {message}")
