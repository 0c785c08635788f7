"""The textbook Cox-de Boor recursion: the reference the KAN layer's closed-form bases are tested
against (``test_kan.py``) and timed against (``benchmarks/bench_update.py``). Test code, not part
of the package."""

from __future__ import annotations

import torch


def cox_de_boor(x: torch.Tensor, grid_size: int, grid_range, order: int = 3) -> torch.Tensor:
    """Textbook recursion on the uniform grid extended by ``order`` knots each side
    (as efficient-kan's ``b_splines``): ``(*x.shape, grid_size + order)``."""
    lo, hi = grid_range
    h = (hi - lo) / grid_size
    knots = torch.arange(-order, grid_size + order + 1, dtype=x.dtype) * h + lo
    x = x.unsqueeze(-1)
    b = ((x >= knots[:-1]) & (x < knots[1:])).to(x.dtype)
    for k in range(1, order + 1):
        left = (x - knots[: -(k + 1)]) / (knots[k:-1] - knots[: -(k + 1)]) * b[..., :-1]
        right = (knots[k + 1 :] - x) / (knots[k + 1 :] - knots[1:(-k)]) * b[..., 1:]
        b = left + right
    return b
