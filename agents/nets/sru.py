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

Cost. The parallel form does every matrix product of all L steps at once; only the element-wise
cell recurrence ``c_t = f_t c_{t-1} + (1 - f_t) U0_t`` is sequential. That recurrence is one
autograd function (``CellRecurrence``) with a hand-written backward loop, so a window of L steps
adds about 3 small tensor operations per step forward and 2 backward, and no autograd graph per
step; the reset gate and the output ``h`` are then computed for all steps at once.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn
from torch.autograd.function import once_differentiable


class CellRecurrence(torch.autograd.Function):
    """``c_t = m_t (f_t c_{t-1} + (1 - f_t) u0_t) + k_t c_{t-1}``,
    ``f_t = sigmoid(u1_t + v_f c_{t-1})``.

    ``k_t`` is 1 at padded steps (state carried over) and ``m_t = 1 - k_t``. Inputs ``u0, u1``
    ``(E, L, B, H)``, ``vf`` ``(E, 1, H)``, ``c0`` ``(E, B, H)``, ``keep`` ``(E or 1, L, B, 1)``
    or None. Returns the last ``tail`` states of ``c_0 .. c_L`` ``(E, tail, B, H)`` (``tail = L``:
    ``c_1 .. c_L``), so a caller that needs only the last states never holds the others'
    gradients.
    """

    @staticmethod
    def forward(
        ctx, u0: Tensor, u1: Tensor, vf: Tensor, c0: Tensor, keep: Tensor | None, tail: int
    ) -> Tensor:
        e, length, b, h = u0.shape
        cs = u0.new_empty((e, length + 1, b, h))
        fs = torch.empty_like(u0)
        cs[:, 0] = c0
        # per-step views made once (slicing in the loop costs as much as a step's arithmetic)
        c_t, f_t, u0_t, u1_t = cs.unbind(1), fs.unbind(1), u0.unbind(1), u1.unbind(1)
        k_t = None if keep is None else keep.unbind(1)
        for t in range(length):
            c = c_t[t]
            f = torch.sigmoid(torch.addcmul(u1_t[t], vf, c), out=f_t[t])
            if k_t is None:
                torch.lerp(u0_t[t], c, f, out=c_t[t + 1])
            else:
                torch.lerp(torch.lerp(u0_t[t], c, f), c, k_t[t], out=c_t[t + 1])
        ctx.save_for_backward(u0, cs, fs, vf, keep)
        ctx.start = length + 1 - tail
        return cs[:, ctx.start :]

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_out: Tensor):
        u0, cs, fs, vf, keep = ctx.saved_tensors
        start = ctx.start
        length = u0.shape[1]
        prev = cs[:, :-1]
        d = (prev - u0) * fs * (1.0 - fs)  # d c~_t / d u1_t (c~: the update before the mask)
        # d c_{t+1} / d c_t for all steps at once, so a step of the loop is two operations:
        # f_t + d_t v_f (through the gate and the carried state), blended with the mask
        carry = torch.addcmul(fs, d, vf.unsqueeze(1))
        if keep is not None:
            carry = torch.lerp(carry, torch.ones_like(carry), keep)
        g_all = torch.empty_like(u0)  # gradient at c_{t+1}
        gc = torch.zeros_like(cs[:, 0])
        g_t, a_t, o_t = g_all.unbind(1), carry.unbind(1), grad_out.unbind(1)
        for t in range(length - 1, -1, -1):
            j = t + 1 - start  # position of c_{t+1} among the outputs
            if j >= 0:
                torch.add(gc, o_t[j], out=g_t[t])
            else:
                g_t[t].copy_(gc)
            gc = g_t[t] * a_t[t]
        if start == 0:
            gc = gc + grad_out[:, 0]
        g_ct = g_all if keep is None else g_all * (1.0 - keep)  # gradient at c~_t
        g_u1 = g_ct * d
        g_u0 = g_ct * (1.0 - fs)
        g_vf = (g_u1 * prev).sum(dim=(1, 2)).unsqueeze(1)
        return g_u0, g_u1, g_vf, gc, None, None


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
        self,
        x: Tensor,
        c0: Tensor | None = None,
        mask_pad: Tensor | None = None,
        last_only: bool = False,
    ) -> tuple[Tensor, Tensor]:
        """Run the layer over a sequence.

        Args:
            x: ``(E, L, B, in)`` (``(L, B, in)`` when ``ensemble_size`` is None).
            c0: initial cell state ``(E, B, H)`` / ``(B, H)``; zeros when None.
            mask_pad: ``(L, B)`` bool, True where the step is padding (``(E, L, B)``: one mask per
                ensemble member).
            last_only: return the output of the last step only, ``(E, B, H)`` (that step must
                not be padding); the other steps' outputs are then never computed.
        Returns:
            ``h`` with the shape of ``x`` but ``H`` features (or its last step), and the last
            cell state ``c``.
        """
        squeeze = self.ensemble_size is None
        if squeeze:
            x = x.unsqueeze(0)
            c0 = None if c0 is None else c0.unsqueeze(0)
        e, length, batch, _ = x.shape
        hsz, k = self.hidden_size, self.k
        flat, w, u0, u1, vf, vr, bf, br = self._recurrence_inputs(x)
        c0 = x.new_zeros(e, batch, hsz) if c0 is None else c0
        keep = None
        if mask_pad is not None:
            keep = mask_pad.to(x.dtype).reshape(-1, length, batch, 1)  # (E or 1, L, B, 1)
        if last_only:
            # only c_{L-1}, c_L and the last step's reset gate and skip input are needed
            prev, c = CellRecurrence.apply(u0, u1 + bf, vf, c0, keep, 2).unbind(1)
            last = x[:, -1]
            r = torch.sigmoid(torch.addcmul(torch.bmm(last, w[..., 2]) + br[:, 0], vr, prev))
            h = torch.lerp(last if k == 3 else torch.bmm(last, w[..., 3]), c, r)
        else:
            u = [
                u0,
                u1,
                *(torch.bmm(flat, w[..., j]).view(e, length, batch, hsz) for j in range(2, k)),
            ]
            xp = x if k == 3 else u[3]
            cs = CellRecurrence.apply(u0, u1 + bf, vf, c0, keep, length)
            c = cs[:, -1]
            prev = torch.cat([c0.unsqueeze(1), cs[:, :-1]], dim=1)
            r = torch.sigmoid(torch.addcmul(u[2] + br, vr.unsqueeze(1), prev))
            h = torch.lerp(xp, cs, r)
            if keep is not None:
                h = h * (1.0 - keep)
        if squeeze:
            return h.squeeze(0), c.squeeze(0)
        return h, c

    def _recurrence_inputs(self, x: Tensor) -> tuple[Tensor, ...]:
        """What every run over ``x`` ``(E, L, B, in)`` needs: the flattened input, the weights by
        component, the candidate and forget products ``U0``, ``U1``, and ``v_f``, ``v_r``,
        ``b_f``, ``b_r``."""
        e, length, batch, _ = x.shape
        hsz = self.hidden_size
        flat = x.reshape(e, length * batch, self.input_size)
        w = self.weight.view(e, self.input_size, hsz, self.k)
        # one product per component: each lands contiguous, nothing of size (L, B, H k) is permuted
        u0, u1 = (torch.bmm(flat, w[..., j]).view(e, length, batch, hsz) for j in (0, 1))
        vf, vr = self.weight_c.view(e, 1, 2, hsz).unbind(2)
        bf, br = self.bias.view(e, 1, 1, 2, hsz).unbind(3)
        return flat, w, u0, u1, vf, vr, bf, br

    def states(self, x: Tensor, need_h: bool) -> tuple[Tensor | None, Tensor]:
        """The cell states ``c_0 = 0, c_1 .. c_L`` ``(E, L + 1, B, H)`` of a run over ``x``
        ``(E, L, B, in)`` from a zero state without padding (sequence replay: padding comes
        after a sequence's end, where no state is read), and with ``need_h`` the outputs ``h``
        ``(E, L, B, H)``; without it only the two gate products of the recurrence are made."""
        e, length, batch, _ = x.shape
        hsz, k = self.hidden_size, self.k
        flat, w, u0, u1, vf, vr, bf, br = self._recurrence_inputs(x)
        cs = CellRecurrence.apply(u0, u1 + bf, vf, x.new_zeros(e, batch, hsz), None, length + 1)
        if not need_h:
            return None, cs
        u2, *u3 = (torch.bmm(flat, w[..., j]).view(e, length, batch, hsz) for j in range(2, k))
        r = torch.sigmoid(torch.addcmul(u2 + br, vr.unsqueeze(1), cs[:, :-1]))
        return torch.lerp(x if k == 3 else u3[0], cs[:, 1:], r), cs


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
        self,
        x: Tensor,
        c0: Tensor | None = None,
        mask_pad: Tensor | None = None,
        last_only: bool = False,
    ) -> tuple[Tensor, Tensor]:
        """``x``: ``([E,] L, B, in)``; ``c0``: ``(num_layers, [E,] B, H)``. Returns ``h`` of the
        last layer (its last step only with ``last_only``) and the stacked last cell states
        ``(num_layers, [E,] B, H)``."""
        cs = []
        top = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            x, c = layer(x, None if c0 is None else c0[i], mask_pad, last_only and i == top)
            cs.append(c)
        return x, torch.stack(cs)

    def states(self, x: Tensor) -> list[Tensor]:
        """Every layer's cell states ``(E, L + 1, B, H)`` (``c_0 = 0`` first) over ``x``
        ``(E, L, B, in)`` from a zero state; the top layer's outputs are never computed. One
        more step from any of these states (``forward`` with ``c0``) is the SRU over the prefix
        and that step: what sequence replay evaluates at every sampled step at once."""
        out = []
        top = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            h, cs = layer.states(x, need_h=i < top)
            out.append(cs)
            x = h
        return out
