"""multiswipt: multi-UAV SWIPT-MEC simulator and cluster orchestrator.

The Python entry points (``multiswipt.api``, imported on first use so ``import multiswipt``
stays fast): ``run(scenario, overrides)`` -> ``RunResults``; ``results(run_dir)``;
``load(run_dir)`` -> ``Fleet`` with ``act`` / ``predict`` on fleet-env observations.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: Public names and the module that holds each (imported when first asked for).
_LAZY = {
    "run": "multiswipt.api",
    "results": "multiswipt.api",
    "load": "multiswipt.api",
    "RunResults": "multiswipt.api",
    "Fleet": "multiswipt.api",
}
__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'multiswipt' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
