"""Our SRU against the authors' implementation (the ``sru`` package, a dev dependency)."""

import pytest
import torch

from agents.nets.sru import SRU

sru = pytest.importorskip("sru")


def _pair(input_size: int, hidden: int, layers: int):
    torch.manual_seed(0)
    ours = SRU(input_size, hidden, layers).double()
    ref = sru.SRU(
        input_size,
        hidden,
        num_layers=layers,
        dropout=0.0,
        rescale=False,
        layer_norm=False,
        highway_bias=0.0,
        has_skip_term=True,
    ).double()
    with torch.no_grad():
        for mine, theirs in zip(ours.layers, ref.rnn_lst, strict=True):
            # make the recurrent weights and biases non-trivial so every term is exercised
            mine.bias.uniform_(-0.5, 0.5)
            theirs.weight.copy_(mine.weight[0])
            theirs.weight_c.copy_(mine.weight_c[0])
            theirs.bias.copy_(mine.bias[0])
    return ours, ref


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("length", [1, 8])
@pytest.mark.parametrize("sizes", [(16, 16), (5, 16)], ids=["equal", "unequal"])
@pytest.mark.parametrize("masked", [False, True], ids=["full", "left-padded"])
def test_sru_matches_reference(length, sizes, masked):
    input_size, hidden = sizes
    ours, ref = _pair(input_size, hidden, layers=2)
    x = torch.randn(length, 4, input_size, dtype=torch.float64)
    mask = None
    if masked:
        mask = torch.zeros(length, 4, dtype=torch.bool)
        mask[: length // 2, 1:] = True  # left padding on three of the four sequences
    x1 = x.clone().requires_grad_(True)
    x2 = x.clone().requires_grad_(True)
    h1, c1 = ours(x1, mask_pad=mask)
    h2, c2 = ref(x2, mask_pad=mask)
    torch.testing.assert_close(h1, h2, atol=1e-5, rtol=0)
    torch.testing.assert_close(c1, c2, atol=1e-5, rtol=0)
    g = torch.randn_like(h1)
    (h1 * g).sum().backward()
    (h2 * g).sum().backward()
    torch.testing.assert_close(x1.grad, x2.grad, atol=1e-5, rtol=0)


def test_left_padding_equals_the_unpadded_suffix():
    ours, _ = _pair(5, 8, layers=2)
    x = torch.randn(6, 3, 5, dtype=torch.float64)
    mask = torch.zeros(6, 3, dtype=torch.bool)
    mask[:2] = True
    h_pad, _ = ours(x, mask_pad=mask)
    h_suffix, _ = ours(x[2:])
    torch.testing.assert_close(h_pad[-1], h_suffix[-1])


def test_ensemble_axis_equals_separate_modules():
    torch.manual_seed(1)
    ens = SRU(5, 8, 2, ensemble_size=2).double()
    x = torch.randn(2, 4, 3, 5, dtype=torch.float64)
    h, _ = ens(x)
    for e in range(2):
        single = SRU(5, 8, 2).double()
        with torch.no_grad():
            for a, b in zip(single.layers, ens.layers, strict=True):
                a.weight.copy_(b.weight[e : e + 1])
                a.weight_c.copy_(b.weight_c[e : e + 1])
                a.bias.copy_(b.bias[e : e + 1])
        torch.testing.assert_close(single(x[e])[0], h[e])


def _cells_by_autograd(u0, u1, vf, c0, keep):
    """The cell recurrence written step by step, differentiated by autograd (the oracle)."""
    c, out = c0, []
    for t in range(u0.shape[1]):
        f = torch.sigmoid(u1[:, t] + vf * c)
        new = f * c + (1 - f) * u0[:, t]
        if keep is not None:
            new = (1 - keep[:, t]) * new + keep[:, t] * c
        c = new
        out.append(c)
    return torch.stack(out, dim=1)


@pytest.mark.parametrize("masked", [False, True], ids=["full", "left-padded"])
def test_cell_recurrence_backward_equals_autograd(masked):
    from agents.nets.sru import CellRecurrence

    torch.manual_seed(3)
    length, e, b, h = 7, 2, 5, 4
    args = [
        torch.randn(e, length, b, h, dtype=torch.float64, requires_grad=True),
        torch.randn(e, length, b, h, dtype=torch.float64, requires_grad=True),
        torch.randn(e, 1, h, dtype=torch.float64, requires_grad=True),
        torch.randn(e, b, h, dtype=torch.float64, requires_grad=True),
    ]
    keep = None
    if masked:
        keep = torch.zeros(e, length, b, 1, dtype=torch.float64)
        keep[0, :3, 1:] = 1.0  # one mask per ensemble member
        keep[1, :2, :2] = 1.0
    ours = CellRecurrence.apply(*args, keep, length)
    oracle = _cells_by_autograd(*args, keep)
    torch.testing.assert_close(ours, oracle, atol=1e-12, rtol=0)
    g = torch.randn_like(ours)
    grads = torch.autograd.grad((ours * g).sum(), args)
    expect = torch.autograd.grad((oracle * g).sum(), args)
    for got, want in zip(grads, expect, strict=True):
        torch.testing.assert_close(got, want, atol=1e-12, rtol=0)
    # the last two states only (c_{L-1}, c_L), and with L = 1 (c_0, c_1)
    tail = CellRecurrence.apply(*args, keep, 2)
    oracle = _cells_by_autograd(*args, keep)
    torch.testing.assert_close(tail, oracle[:, -2:], atol=1e-12, rtol=0)
    g2 = torch.randn_like(tail)
    got = torch.autograd.grad((tail * g2).sum(), args)
    want = torch.autograd.grad((oracle[:, -2:] * g2).sum(), args)
    for a, b in zip(got, want, strict=True):
        torch.testing.assert_close(a, b, atol=1e-12, rtol=0)
    one = [args[0][:, :1], args[1][:, :1], args[2], args[3]]
    short = CellRecurrence.apply(*one, None if keep is None else keep[:, :1], 2)
    torch.testing.assert_close(short[:, 0], args[3])
    g = torch.autograd.grad(short.sum(), one)
    w = torch.autograd.grad(
        torch.cat(
            [args[3].unsqueeze(1), _cells_by_autograd(*one, None if keep is None else keep[:, :1])],
            1,
        ).sum(),
        one,
    )
    for a, b in zip(g, w, strict=True):
        torch.testing.assert_close(a, b, atol=1e-12, rtol=0)


@pytest.mark.parametrize("layers", [1, 2])
def test_last_only_equals_the_last_step(layers):
    ours, _ = _pair(5, 8, layers=layers)
    x = torch.randn(6, 3, 5, dtype=torch.float64, requires_grad=True)
    mask = torch.zeros(6, 3, dtype=torch.bool)
    mask[:2, 1] = True
    full, c_full = ours(x, mask_pad=mask)
    last, c_last = ours(x, mask_pad=mask, last_only=True)
    torch.testing.assert_close(last, full[-1])
    torch.testing.assert_close(c_last, c_full)
    g_full = torch.autograd.grad(full[-1].sum(), x)[0]
    g_last = torch.autograd.grad(last.sum(), x)[0]
    torch.testing.assert_close(g_last, g_full)
