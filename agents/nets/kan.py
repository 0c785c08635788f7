"""Kolmogorov-Arnold network layer (Liu et al. 2024, as efficient-kan computes it).

``y = silu(x) W_base^T + B(x) W_spline^T`` where ``B(x)`` holds, per input feature, the
``G + 3`` cubic B-spline bases on a uniform grid of ``G`` intervals over ``grid_range``, extended
by 3 knots on each side; outside the extended grid every basis is 0.

On a uniform grid the bases need no Cox-de Boor recursion: with ``s = (x - t_0) / h`` (``t_0`` the
first knot, ``h`` the knot spacing), cell ``c = floor(s)`` and local coordinate ``u = s - c``, the
only non-zero bases are ``B_{c-m}`` for m = 0..3, with the closed forms ``u^3/6``,
``(-3u^3 + 3u^2 + 3u + 1)/6``, ``(3u^3 - 6u^2 + 4)/6`` and ``(1 - u)^3/6``. ``spline_bases``
evaluates the same polynomials densely, written around the centre of the cardinal cubic B-spline
(see ``_bases_dense``), as a custom autograd function: the backward pass recomputes the
derivative from the saved knot coordinate instead of keeping a graph per basis.

Every layer optionally carries a leading ensemble axis E (``ensemble_size``), as in ``sru.py``.
"""

from __future__ import annotations

import math
import warnings

import torch
from torch import Tensor, nn
from torch.nn import functional as F

SPLINE_ORDER = 3


def _offsets(s: Tensor, n: int, first: float) -> Tensor:
    """``first, first + 1, ...`` (n values) shaped to broadcast against ``s.unsqueeze(-2)``."""
    return torch.arange(first, first + n, device=s.device, dtype=s.dtype).unsqueeze(-1)


def _bases_dense(s: Tensor, nb: int) -> Tensor:
    """Dense cubic bases ``(..., nb, in)`` from the knot coordinate ``s (..., in)``:
    ``B_j = N3(s - j)``, the cardinal cubic B-spline written around its centre,
    ``N3 = (relu(2 - z)^3 - 4 relu(1 - z)^3) / 6`` with ``z = |s - j - 2|`` (exactly 0 outside
    its support, so outside the extended grid too). The basis axis sits before the feature axis
    so that every pass runs over long contiguous rows."""
    z = s.unsqueeze(-2) - _offsets(s, nb, 2.0)
    z.abs_()
    a = torch.rsub(z, 2.0).clamp_(min=0.0)
    b = z.neg_().add_(1.0).clamp_(min=0.0)
    a.pow_(3)
    b.pow_(3)
    return a.sub_(b, alpha=4.0).mul_(1.0 / 6.0)


def _bases_grad(grad: Tensor, s: Tensor, nb: int, inv_h: float) -> Tensor:
    """``sum_j grad_j * dB_j/dx`` for ``grad (..., nb, in)``.

    ``dB_j/ds = Q_j - Q_{j+1}`` with ``Q_j = N2(s - j)`` the cardinal quadratic B-spline,
    ``N2 = relu(1.5 - y)^2 / 2 - 3 relu(0.5 - y)^2 / 2``, ``y = |s - j - 1.5|``: no sign function,
    no per-basis branches."""
    y = s.unsqueeze(-2) - _offsets(s, nb + 1, 1.5)
    y.abs_()
    a = torch.rsub(y, 1.5).clamp_(min=0.0).square_()
    b = y.neg_().add_(0.5).clamp_(min=0.0).square_()
    q = a.sub_(b, alpha=3.0)
    d = q[..., :-1, :] - q[..., 1:, :]
    return d.mul_(grad).sum(-2).mul_(0.5 * inv_h)


_COMPILED: dict[str, object] = {}


def _compiled(name: str):
    """``torch.compile`` of the two kernels (one fused loop each, one compile per input shape)."""
    if name not in _COMPILED:
        fn = _bases_dense if name == "bases" else _bases_grad
        with warnings.catch_warnings():
            # torch.compile's first call imports torch.utils.mkldnn, which still uses torch's own
            # deprecated torch.jit.script_method (14 DeprecationWarnings, none about our code).
            warnings.filterwarnings(
                "ignore", r"`torch\.jit\.script_method` is deprecated", DeprecationWarning
            )
            _COMPILED[name] = torch.compile(fn, dynamic=False)
    return _COMPILED[name]


class _SplineBases(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: Tensor, lo: float, h: float, grid_size: int, fused: bool) -> Tensor:  # type: ignore[override]
        nb = grid_size + SPLINE_ORDER
        s = (x - lo) * (1.0 / h) + SPLINE_ORDER  # knot coordinate: t_0 = lo - 3 h
        ctx.save_for_backward(s)
        ctx.nb, ctx.inv_h, ctx.fused = nb, 1.0 / h, fused
        return _compiled("bases")(s, nb) if fused else _bases_dense(s, nb)

    @staticmethod
    def backward(ctx, grad_out: Tensor):  # type: ignore[override]
        (s,) = ctx.saved_tensors
        fn = _compiled("grad") if ctx.fused else _bases_grad
        return fn(grad_out.contiguous(), s, ctx.nb, ctx.inv_h), None, None, None, None


def spline_bases(
    x: Tensor,
    grid_size: int = 5,
    grid_range: tuple[float, float] = (-1.0, 1.0),
    fused: bool = False,
) -> Tensor:
    """The ``grid_size + 3`` cubic B-spline bases of every element of ``x``: ``(*x.shape, G+3)``
    (the layer itself uses the layout ``(..., G+3, in)``, see ``_bases_dense``).

    ``fused=True`` runs the same closed form through ``torch.compile`` (one loop instead of a
    dozen passes over memory; the first call compiles for tens of seconds)."""
    lo, hi = grid_range
    return _SplineBases.apply(x, float(lo), (hi - lo) / grid_size, grid_size, fused).transpose(
        -1, -2
    )


class KANLayer(nn.Module):
    """``y = silu(x) W_base^T + B(x) W_spline^T``; input ``([E,] N, in)``, output
    ``([E,] N, out)``."""

    def __init__(
        self,
        in_features: int,
        out_features: int,
        grid_size: int = 5,
        grid_range: tuple[float, float] = (-1.0, 1.0),
        ensemble_size: int | None = None,
        spline_init_scale: float = 0.1,
        fused: bool = False,
    ):
        super().__init__()
        self.in_features = in_features
        self.out_features = out_features
        self.grid_size = grid_size
        self.grid_range = (float(grid_range[0]), float(grid_range[1]))
        self.ensemble_size = ensemble_size
        self.spline_init_scale = spline_init_scale
        self.fused = fused
        e = ensemble_size or 1
        nb = grid_size + SPLINE_ORDER
        # stored transposed, (in, out) and (nb * in, out) (basis-major), so the forward is a bmm
        self.base_weight = nn.Parameter(torch.empty(e, in_features, out_features))
        self.spline_weight = nn.Parameter(torch.empty(e, in_features * nb, out_features))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Base branch as ``nn.Linear``'s default; spline branch small uniform noise."""
        bound = 1.0 / math.sqrt(self.in_features)
        with torch.no_grad():
            self.base_weight.uniform_(-bound, bound)
            self.spline_weight.uniform_(-bound, bound).mul_(self.spline_init_scale)

    def forward(self, x: Tensor) -> Tensor:
        squeeze = self.ensemble_size is None
        if squeeze:
            x = x.unsqueeze(0)
        e, n, _ = x.shape
        lo, hi = self.grid_range
        h = (hi - lo) / self.grid_size
        bases = _SplineBases.apply(x, lo, h, self.grid_size, self.fused).reshape(e, n, -1)
        y = torch.baddbmm(torch.bmm(F.silu(x), self.base_weight), bases, self.spline_weight)
        return y.squeeze(0) if squeeze else y

    def extra_repr(self) -> str:
        return (
            f"{self.in_features}, {self.out_features}, grid_size={self.grid_size}, "
            f"grid_range={self.grid_range}, ensemble_size={self.ensemble_size}"
        )
