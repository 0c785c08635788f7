"""Actors and critics built from a torso (MLP or SRU -> KAN) and small heads.

Every torso reads a window of observations ``obs (B, W, D)`` with its validity mask
``mask (B, W)`` (True = a real observation, False = padding before the episode start; windows are
left-padded, so the newest observation is ``obs[:, -1]``). The MLP torso reads only the newest
observation; the SRU torso runs over the whole window (padding handled as the reference's
``mask_pad``: state carried over, output 0) and keeps the output of the last step.

Critics carry an ensemble axis E (twin critics = E 2): one batched matrix product per layer
evaluates all of them, and ``forward`` returns ``(E, B)``. A critic's SRU reads
``[obs_k, a_k]`` at every step k of the window: at past steps the action actually taken then
(``past_actions (B, W - 1, A)``), at the newest step the action being evaluated.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from agents.config import NetArch
from agents.nets.kan import KANLayer
from agents.nets.mlp import MLP, EnsembleLinear
from agents.nets.sru import SRU

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class MLPTorso(nn.Module):
    """Newest observation (and the action, for critics) -> MLP features."""

    def __init__(self, in_features: int, hidden: tuple[int, ...], ensemble_size: int | None):
        super().__init__()
        self.ensemble_size = ensemble_size
        self.mlp = MLP(in_features, hidden, None, "relu", ensemble_size)
        self.out_features = self.mlp.out_features

    def forward(self, obs: Tensor, mask: Tensor, action: Tensor | None = None,
                past_actions: Tensor | None = None, frozen_prefix: bool = False) -> Tensor:
        x = obs[:, -1]
        if action is not None:
            x = torch.cat([x, action], dim=-1)
        if self.ensemble_size is not None:
            x = x.unsqueeze(0).expand(self.ensemble_size, *x.shape)
        return self.mlp(x)


class SRUKANTorso(nn.Module):
    """Observation window (and the action) -> SRU layers -> last step -> KAN layers."""

    def __init__(
        self,
        in_features: int,
        sru_hidden: int,
        sru_layers: int,
        kan_widths: tuple[int, ...],
        arch: NetArch,
        ensemble_size: int | None,
    ):
        super().__init__()
        self.ensemble_size = ensemble_size
        self.sru = SRU(in_features, sru_hidden, sru_layers, ensemble_size)
        layers = []
        width = sru_hidden
        for w in kan_widths:
            layers.append(
                KANLayer(width, w, arch.kan_grid_size, arch.kan_grid_range, ensemble_size,
                         fused=arch.kan_fused)
            )
            width = w
        self.kan = nn.Sequential(*layers)
        self.out_features = width

    def forward(self, obs: Tensor, mask: Tensor, action: Tensor | None = None,
                past_actions: Tensor | None = None, frozen_prefix: bool = False) -> Tensor:
        """``frozen_prefix``: the steps before the newest are run without a graph and only the
        newest step is differentiated (exact when nothing before the newest step needs a
        gradient, as in the policy loss through a frozen critic)."""
        if action is not None:
            if past_actions is None or past_actions.shape[1] != obs.shape[1] - 1:
                raise ValueError("a critic's SRU needs past_actions (B, W - 1, A)")
            acts = torch.cat([past_actions, action.unsqueeze(1)], dim=1)
            obs = torch.cat([obs, acts], dim=-1)
        x = obs.transpose(0, 1)  # (W, B, D)
        if self.ensemble_size is not None:
            x = x.unsqueeze(0).expand(self.ensemble_size, *x.shape)
        pad = None if bool(mask.all()) else ~mask.transpose(0, 1)
        c0 = None
        if frozen_prefix and x.shape[-3] > 1:
            with torch.no_grad():
                _, c0 = self.sru(x[..., :-1, :, :], None, None if pad is None else pad[:-1])
            x, pad = x[..., -1:, :, :], None
        h, _ = self.sru(x, c0, pad, last_only=True)
        return self.kan(h)


def build_torso(
    arch: NetArch, in_features: int, role: str, ensemble_size: int | None = None
) -> nn.Module:
    """The torso ``arch`` describes for ``role`` in {"actor", "critic"}."""
    if arch.network == "mlp":
        hidden = arch.actor_hidden if role == "actor" else arch.critic_hidden
        return MLPTorso(in_features, tuple(hidden), ensemble_size)
    if arch.network == "sru_kan":
        if role == "actor":
            sizes = (arch.actor_sru_hidden, arch.actor_sru_layers, tuple(arch.actor_kan))
        else:
            sizes = (arch.critic_sru_hidden, arch.critic_sru_layers, tuple(arch.critic_kan))
        return SRUKANTorso(in_features, *sizes, arch, ensemble_size)
    raise ValueError(f"unknown network {arch.network!r} (expected 'mlp' or 'sru_kan')")


def _log1m_tanh_sq(x: Tensor) -> Tensor:
    """``log(1 - tanh(x)^2)``, computed stably."""
    return 2.0 * (math.log(2.0) - x - F.softplus(-2.0 * x))


class GaussianActor(nn.Module):
    """Squashed Gaussian policy (SAC): torso -> mean head and log-std head -> tanh."""

    def __init__(self, arch: NetArch, obs_dim: int, act_dim: int):
        super().__init__()
        self.torso = build_torso(arch, obs_dim, "actor")
        self.mean = nn.Linear(self.torso.out_features, act_dim)
        self.log_std = nn.Linear(self.torso.out_features, act_dim)

    def forward(self, obs: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
        z = self.torso(obs, mask)
        log_std = torch.tanh(self.log_std(z))
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (log_std + 1.0)
        return self.mean(z), log_std

    def sample(
        self, obs: Tensor, mask: Tensor, generator: torch.Generator | None
    ) -> tuple[Tensor, Tensor]:
        """A reparameterised action in [-1, 1] and its log-probability ``(B,)``."""
        mean, log_std = self(obs, mask)
        std = log_std.exp()
        eps = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
        x = mean + std * eps
        logp = (-0.5 * eps.square() - log_std - 0.5 * math.log(2 * math.pi)) - _log1m_tanh_sq(x)
        return torch.tanh(x), logp.sum(-1)

    def deterministic(self, obs: Tensor, mask: Tensor) -> Tensor:
        return torch.tanh(self(obs, mask)[0])

    def explore(self, obs: Tensor, mask: Tensor, generator: torch.Generator | None) -> Tensor:
        """A sampled action without its log-probability (acting)."""
        mean, log_std = self(obs, mask)
        eps = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
        return torch.tanh(mean + log_std.exp() * eps)


class DeterministicActor(nn.Module):
    """Deterministic policy (TD3, DDPG): torso -> linear -> tanh."""

    def __init__(self, arch: NetArch, obs_dim: int, act_dim: int):
        super().__init__()
        self.torso = build_torso(arch, obs_dim, "actor")
        self.head = nn.Linear(self.torso.out_features, act_dim)

    def forward(self, obs: Tensor, mask: Tensor) -> Tensor:
        return torch.tanh(self.head(self.torso(obs, mask)))


class EnsembleCritic(nn.Module):
    """E Q-functions in one module: ``forward(obs, mask, action, past_actions) -> (E, B)``.

    The head is a linear layer, or with ``critic_head="kan"`` (SRU -> KAN critics) a KAN layer
    that outputs Q directly."""

    def __init__(self, arch: NetArch, obs_dim: int, act_dim: int, n_critics: int = 2):
        super().__init__()
        self.n_critics = n_critics
        self.torso = build_torso(arch, obs_dim + act_dim, "critic", n_critics)
        width = self.torso.out_features
        if arch.critic_head == "kan":
            if arch.network != "sru_kan":
                raise ValueError("agent.critic_head: 'kan' needs network 'sru_kan'")
            self.head: nn.Module = KANLayer(width, 1, arch.kan_grid_size, arch.kan_grid_range,
                                            n_critics, fused=arch.kan_fused)
        elif arch.critic_head == "linear":
            self.head = EnsembleLinear(width, 1, n_critics)
        else:
            raise ValueError(f"agent.critic_head: expected 'linear' or 'kan', got {arch.critic_head!r}")

    def forward(self, obs: Tensor, mask: Tensor, action: Tensor,
                past_actions: Tensor | None = None, frozen_prefix: bool = False) -> Tensor:
        return self.head(self.torso(obs, mask, action, past_actions, frozen_prefix)).squeeze(-1)
