"""Simple Recurrent Unit (SRU, Lei et al. 2018) in plain PyTorch.

The equations are those of the reference implementation (asappresearch/sru 2.x, ``ops.py``)::

    U = x W                      split per hidden unit into (U0, U1, U2[, U3])
    f_t = sigmoid(U1 + b_f + v_f * c_{t-1})
    r_t = sigmoid(U2 + b_r + v_r * c_{t-1})
    c_t = f_t * c_{t-1} + (1 - f_t) * U0
    h_t = r_t * c_t + (1 - r_t) * x'       x' = x if sizes match, else U3 (learned skip projection)

The parameter layout equals the reference's ``SRUCell`` (``weight`` is ``(input, hidden * k)`` with
the k sub-matrices interleaved per hidden unit, ``weight_c = [v_f, v_r]``, ``bias = [b_f, b_r]``),
so weights copy across one to one (the reference must be built with ``rescale=False``,
``layer_norm=False``, ``highway_bias=0``, ``dropout=0``).

Every layer optionally carries a leading *ensemble* axis E (``ensemble_size``): E independent
copies evaluated in one batched matrix product (used to fuse twin critics). Padding follows the
reference's ``mask_pad``: at a padded step the cell state is carried over and the output is 0, so
with left padding and ``c0 = 0`` the last output equals the SRU run over the valid suffix only.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


class SRULayer(nn.Module):
    """One SRU layer; input ``(E, L, B, in)`` (or ``(L, B, in)`` without ensemble axis)."""

    def __init__(self, input_size: int, hidden_size: int, ensemble_size: int | None = None):
        super().__init__()
        self.input_size = input_size
        self.hidden_size = hidden_size
        self.ensemble_size = ensemble_size
        self.k = 3 if input_size == hidden_size else 4
        e = ensemble_size or 1
        self.weight = nn.Parameter(torch.empty(e, input_size, hidden_size * self.k))
        self.weight_c = nn.Parameter(torch.empty(e, 2 * hidden_size))
        self.bias = nn.Parameter(torch.zeros(e, 2 * hidden_size))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """The reference's initialisation (Var[w] = 1/d; gate columns and v scaled by sqrt(1/2))."""
        bound = math.sqrt(3.0 / self.input_size)
        with torch.no_grad():
            self.weight.uniform_(-bound, bound)
            w = self.weight.view(self.weight.shape[0], self.input_size, self.hidden_size, self.k)
            w[..., 1:3].mul_(math.sqrt(0.5))
            self.weight_c.uniform_(-math.sqrt(3.0), math.sqrt(3.0)).mul_(math.sqrt(0.5))
            self.bias.zero_()

    def forward(
        self, x: Tensor, c0: Tensor | None = None, mask_pad: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """Run the layer over a sequence.

        Args:
            x: ``(E, L, B, in)`` (``(L, B, in)`` when ``ensemble_size`` is None).
            c0: initial cell state ``(E, B, H)`` / ``(B, H)``; zeros when None.
            mask_pad: ``(L, B)`` bool, True where the step is padding.
        Returns:
            ``h`` with the shape of ``x`` but ``H`` features, and the last cell state ``c``.
        """
        squeeze = self.ensemble_size is None
        if squeeze:
            x = x.unsqueeze(0)
            c0 = None if c0 is None else c0.unsqueeze(0)
        e, length, batch, _ = x.shape
        hsz, k = self.hidden_size, self.k
        u = torch.bmm(x.reshape(e, length * batch, self.input_size), self.weight)
        u = u.view(e, length, batch, hsz, k)
        vf, vr = self.weight_c.view(e, 1, 2, hsz).unbind(2)
        bf, br = self.bias.view(e, 1, 1, 2, hsz).unbind(3)
        u0 = u[..., 0]
        u1 = u[..., 1] + bf
        u2 = u[..., 2] + br
        xp = x if k == 3 else u[..., 3]
        c = x.new_zeros(e, batch, hsz) if c0 is None else c0
        keep = None if mask_pad is None else mask_pad.to(x.dtype).view(length, 1, batch, 1)
        hs = []
        for t in range(length):
            f = torch.sigmoid(u1[:, t] + vf * c)
            r = torch.sigmoid(u2[:, t] + vr * c)
            c_new = u0[:, t] + (c - u0[:, t]) * f
            if keep is not None:
                c_new = c_new + (c - c_new) * keep[t]
            c = c_new
            h = xp[:, t] + (c - xp[:, t]) * r
            if keep is not None:
                h = h * (1.0 - keep[t])
            hs.append(h)
        h = torch.stack(hs, dim=1)
        if squeeze:
            return h.squeeze(0), c.squeeze(0)
        return h, c


class SRU(nn.Module):
    """A stack of ``num_layers`` SRU layers (no dropout, no layer norm, no rescaling)."""

    def __init__(
        self,
        input_size: int,
        hidden_size: int,
        num_layers: int = 1,
        ensemble_size: int | None = None,
    ):
        super().__init__()
        self.input_size = input_size
        self.hidden_size = hidden_size
        self.layers = nn.ModuleList(
            SRULayer(input_size if i == 0 else hidden_size, hidden_size, ensemble_size)
            for i in range(num_layers)
        )

    def forward(
        self, x: Tensor, c0: Tensor | None = None, mask_pad: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """``x``: ``([E,] L, B, in)``; ``c0``: ``(num_layers, [E,] B, H)``. Returns ``h`` of the
        last layer and the stacked last cell states ``(num_layers, [E,] B, H)``."""
        cs = []
        for i, layer in enumerate(self.layers):
            x, c = layer(x, None if c0 is None else c0[i], mask_pad)
            cs.append(c)
        return x, torch.stack(cs)
