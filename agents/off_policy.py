"""What the replay-based learners share: acting with exploration and windows, storing
transitions, scheduling gradient steps, and checkpoint state. SAC and TD3 add their networks,
``_policy`` and ``_train_step``."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from agents.base import Learner
from agents.buffers import ObsWindow, ReplayBuffer, to_tensors
from agents.config import OffPolicyConfig


class OffPolicyLearner(Learner):
    """Replay-based learner: ``update`` runs ``gradient_steps`` per observed env step once
    ``learning_starts`` transitions are in the buffer."""

    has_buffer = True
    config: OffPolicyConfig

    def __init__(self, observation_space, action_space, num_envs, config, seed, device,
                 profile="cpu"):
        super().__init__(observation_space, action_space, num_envs, config, seed, device, profile)
        cfg = config
        self.buffer = ReplayBuffer(cfg.buffer_size, num_envs, self.obs_dim, self.act_dim, cfg.window)
        self.obs_window = ObsWindow(cfg.window)
        self.pending_steps = 0
        self.n_policy_updates = 0
        # networks are built with the learner's seed without touching the global torch RNG
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self._build()
        self._last_losses: dict[str, torch.Tensor] = {}

    # -- to be provided by the algorithm ---------------------------------------------------
    def _build(self) -> None:
        raise NotImplementedError

    def _policy(self, obs: torch.Tensor, mask: torch.Tensor, deterministic: bool) -> torch.Tensor:
        raise NotImplementedError

    def _train_step(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        raise NotImplementedError

    def _nets_state(self) -> dict[str, Any]:
        raise NotImplementedError

    def _load_nets_state(self, d: dict[str, Any]) -> None:
        raise NotImplementedError

    # -- Learner ---------------------------------------------------------------------------
    def act(self, obs, deterministic=False, episode_start=None):
        obs = np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)
        win, mask = self.obs_window.push(obs, episode_start)
        if not deterministic and self.num_timesteps < self.config.learning_starts:
            a = self.rng.uniform(-1.0, 1.0, size=(obs.shape[0], self.act_dim)).astype(np.float32)
        else:
            with torch.no_grad():
                a = self._policy(
                    torch.from_numpy(win).to(self.device),
                    torch.from_numpy(mask).to(self.device),
                    deterministic,
                ).cpu().numpy()
        return self.to_env_action(a)

    def observe(self, obs, action, reward, next_obs, terminated, truncated):
        n = self.num_envs
        terminated = np.asarray(terminated, dtype=bool).reshape(n)
        truncated = np.asarray(truncated, dtype=bool).reshape(n)
        self.buffer.add(
            np.asarray(obs, np.float32).reshape(n, self.obs_dim),
            self.from_env_action(np.asarray(action).reshape(n, self.act_dim)),
            np.asarray(reward, np.float32).reshape(n),
            np.asarray(next_obs, np.float32).reshape(n, self.obs_dim),
            terminated, truncated,
        )
        self.num_timesteps += n
        self.obs_window.mark_done(terminated | truncated)
        if self.num_timesteps >= self.config.learning_starts:
            self.pending_steps += self.config.gradient_steps

    def update(self) -> dict[str, float]:
        if self.pending_steps <= 0:
            return {}
        losses: dict[str, torch.Tensor] = {}
        while self.pending_steps > 0:
            batch = to_tensors(self.buffer.sample(self.config.batch_size, self.rng), self.device)
            losses = self._train_step(batch)
            self.pending_steps -= 1
            self.n_updates += 1
        keys = list(losses)
        values = torch.stack([losses[k].detach().float().reshape(()) for k in keys]).tolist()
        return dict(zip(keys, values, strict=True))

    def _critic_step(self, b: dict[str, torch.Tensor], target: torch.Tensor) -> dict[str, torch.Tensor]:
        """One gradient step of every critic towards ``target`` (B,); returns the critic losses."""
        cfg = self.config
        q = self.critic(b["obs"], b["mask"], b["actions"], b["past_actions"])  # (E, B)
        per_critic = (q - target).square().mean(1)
        qf_loss = per_critic.sum()
        self.critic_opt.zero_grad(set_to_none=True)
        qf_loss.backward()
        self._clip(list(self.critic.parameters()))
        self.critic_opt.step()
        losses = {f"losses/qf{i + 1}_loss": per_critic[i] for i in range(cfg.n_critics)}
        losses["losses/qf_loss"] = qf_loss / cfg.n_critics
        losses["losses/qf1_values"] = q[0].mean()
        return losses

    def _clip(self, params: list[torch.Tensor]) -> None:
        if self.config.max_grad_norm > 0:
            torch.nn.utils.clip_grad_norm_(params, self.config.max_grad_norm, foreach=True)

    def state_dict(self) -> dict[str, Any]:
        d = super().state_dict()
        d.update(
            nets=self._nets_state(),
            obs_window=self.obs_window.state_dict(),
            pending_steps=self.pending_steps,
            n_policy_updates=self.n_policy_updates,
            last_losses={k: v.detach().clone() for k, v in self._last_losses.items()},
        )
        return d

    def load_state_dict(self, d):
        super().load_state_dict(d)
        self._load_nets_state(d["nets"])
        self.obs_window.load_state_dict(d["obs_window"])
        self.pending_steps = int(d["pending_steps"])
        self.n_policy_updates = int(d["n_policy_updates"])
        self._last_losses = {k: v.clone() for k, v in d["last_losses"].items()}

    def buffer_state_dict(self):
        return self.buffer.state_dict()

    def buffer_load_state_dict(self, d):
        self.buffer.load_state_dict(d)
