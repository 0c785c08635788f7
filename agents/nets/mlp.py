"""Linear layers and MLPs with an optional leading ensemble axis (fused twin critics)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import Tensor, nn

ACTIVATIONS: dict[str, type[nn.Module]] = {"relu": nn.ReLU, "tanh": nn.Tanh, "silu": nn.SiLU}


class EnsembleLinear(nn.Module):
    """``y = x W + b`` for E stacked copies: input ``([E,] N, in)``, output ``([E,] N, out)``.

    With ``ensemble_size=None`` there is no ensemble axis and the forward is one ``addmm``;
    otherwise one ``baddbmm`` evaluates every member. Initialised as ``nn.Linear``."""

    def __init__(self, in_features: int, out_features: int, ensemble_size: int | None = None):
        super().__init__()
        self.in_features = in_features
        self.out_features = out_features
        self.ensemble_size = ensemble_size
        e = ensemble_size or 1
        self.weight = nn.Parameter(torch.empty(e, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(e, 1, out_features))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        bound = 1.0 / math.sqrt(self.in_features)
        with torch.no_grad():
            self.weight.uniform_(-bound, bound)
            self.bias.uniform_(-bound, bound)

    def forward(self, x: Tensor) -> Tensor:
        if self.ensemble_size is None:
            return torch.addmm(self.bias[0], x, self.weight[0])
        return torch.baddbmm(self.bias, x, self.weight)

    def extra_repr(self) -> str:
        return f"{self.in_features}, {self.out_features}, ensemble_size={self.ensemble_size}"


class MLP(nn.Module):
    """``Linear -> act -> ... -> Linear`` (no activation after the last layer unless given)."""

    def __init__(
        self,
        in_features: int,
        hidden: Sequence[int],
        out_features: int | None = None,
        activation: str = "relu",
        ensemble_size: int | None = None,
    ):
        super().__init__()
        layers: list[nn.Module] = []
        width = in_features
        for h in hidden:
            layers += [EnsembleLinear(width, h, ensemble_size), ACTIVATIONS[activation]()]
            width = h
        if out_features is not None:
            layers.append(EnsembleLinear(width, out_features, ensemble_size))
            width = out_features
        self.net = nn.Sequential(*layers)
        self.out_features = width

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)
