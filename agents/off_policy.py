"""What the replay-based learners share: acting with exploration and windows, storing
transitions, scheduling gradient steps, the critic regression step, and checkpoint state. SAC and
TD3 add their networks, ``_policy`` and ``_train_step``.

Members. A learner holds M members (``members``; 1 = a lone learner): M parameter sets on the
leading axis of every network parameter, M replay buffers in one ring (member m owns its streams),
M numpy and torch random streams. One update samples every member's minibatch with its own
generator, runs one forward and backward pass over all of them and sums their losses, so each
member's gradient is its own; Adam is element-wise, so its state stays each member's own. A
member's numbers are those of a lone learner built with its seed (tested).

Replay. A minibatch is either transitions with their windows (``ReplayBuffer.sample``) or, with
sequence replay (``sequences`` > 0 and an SRU torso), sequences with the steps evaluated on them
(``ReplayBuffer.sample_sequence_members``, ``agents.nets.sequences``). The algorithms read both
through ``_views``: the evaluated states and the states that follow them, and ``_discount``: the
bootstrap's factor (``n_step`` > 1: the states that follow are m steps on, discounted gamma^m).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn

from agents.base import Learner, clip_member_grads
from agents.buffers import ObsWindow, ReplayBuffer, to_tensors
from agents.config import OffPolicyConfig, config_to_dict
from agents.nets.sequences import Sequences


class States(NamedTuple):
    """What a network reads of a minibatch's states: windows ``(M, B, W, ·)`` with their masks
    and past actions, or ``Sequences`` (``mask`` and ``past_actions`` None)."""

    obs: torch.Tensor | Sequences
    mask: torch.Tensor | None
    past_actions: torch.Tensor | None


class OffPolicyLearner(Learner):
    """Replay-based learner: ``update`` runs ``gradient_steps`` per observed env step once
    ``learning_starts`` transitions (per member) are in the buffer."""

    has_buffer = True
    supports_members = True
    config: OffPolicyConfig

    def __init__(
        self,
        observation_space,
        action_space,
        num_envs,
        config,
        seed,
        device,
        profile="cpu",
        members=1,
        seeds=None,
    ):
        super().__init__(
            observation_space, action_space, num_envs, config, seed, device, profile, members, seeds
        )
        cfg = config
        # capacity per member: the ring's rows are those of a lone learner's buffer
        self.buffer = ReplayBuffer(
            cfg.buffer_size * self.members,
            self.streams,
            self.obs_dim,
            self.act_dim,
            cfg.window,
            cfg.n_step,
            cfg.gamma,
        )
        self.obs_window = ObsWindow(cfg.window)
        self.sequence_replay = (
            bool(cfg.sequences) and cfg.window > 1 and cfg.network in ("sru_kan", "sru_mlp")
        )
        #: a rule's transitions (``set_demonstrations``), ``demo_fraction`` of each minibatch
        self.demos: ReplayBuffer | None = None
        self.demo_rows = 0
        self.pending_steps = 0
        self.n_policy_updates = 0
        nets = self._stacked_networks()
        for name, module in nets.items():
            setattr(self, name, module.to(self.device))
        self._build_optimizers()
        self._last_losses: dict[str, torch.Tensor] = {}

    # -- to be provided by the algorithm ---------------------------------------------------
    def _networks(self, members: int) -> dict[str, nn.Module]:
        """The algorithm's networks (targets included) for ``members`` members."""
        raise NotImplementedError

    def _build_optimizers(self) -> None:
        raise NotImplementedError

    def _policy(self, obs: torch.Tensor, mask: torch.Tensor, deterministic: bool) -> torch.Tensor:
        raise NotImplementedError

    def _train_step(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        raise NotImplementedError

    def _nets_state(self) -> dict[str, Any]:
        raise NotImplementedError

    def _load_nets_state(self, d: dict[str, Any]) -> None:
        raise NotImplementedError

    # -- construction ------------------------------------------------------------------------
    def _stacked_networks(self) -> dict[str, nn.Module]:
        """Member m's slice initialised exactly as a lone learner seeded ``seeds[m]`` (networks
        are built without touching the global torch RNG)."""
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seeds[0])
            nets = self._networks(self.members)
        if self.members == 1:
            return nets
        for m, s in enumerate(self.seeds):
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(s)
                lone = self._networks(1)
            with torch.no_grad():
                for name, module in nets.items():
                    for p, q in zip(module.parameters(), lone[name].parameters(), strict=True):
                        p.view(self.members, *q.shape)[m].copy_(q)
        return nets

    # -- Learner ---------------------------------------------------------------------------
    def _member_view(self, x: np.ndarray) -> np.ndarray:
        """``(M * n, ...)`` rows -> ``(M, n, ...)`` (any n: acting may use other batch sizes)."""
        if x.shape[0] % self.members:
            raise ValueError(f"{x.shape[0]} rows do not split into {self.members} members")
        return x.reshape(self.members, -1, *x.shape[1:])

    def act(self, obs, deterministic=False, episode_start=None):
        obs = np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)
        win, mask = self.obs_window.push(obs, episode_start)
        if not deterministic and self.num_timesteps < self.config.learning_starts:
            per = obs.shape[0] // self.members
            a = np.concatenate([r.uniform(-1.0, 1.0, size=(per, self.act_dim)) for r in self.rngs])
            a = a.astype(np.float32)
        else:
            with torch.no_grad():
                win_t = torch.from_numpy(self._member_view(win)).to(self.device)
                mask_t = torch.from_numpy(self._member_view(mask)).to(self.device)
                a_t = self._policy(win_t, mask_t, deterministic)
                if deterministic and self.config.critic_gate is not None:
                    a_t = self._gated(win_t, mask_t, a_t)
                a = a_t.reshape(obs.shape[0], self.act_dim).cpu().numpy()
        return self.to_env_action(a)

    def _gated(self, win: torch.Tensor, mask: torch.Tensor, pi: torch.Tensor) -> torch.Tensor:
        """``critic_gate``: per row, the policy's action ``pi`` (M, n, A) where the critics'
        minimum values it above the zero action by more than the margin, else the zero action
        (the anchored rule's move)."""
        zero_env = np.zeros((1, self.act_dim), dtype=np.float32)
        rule = torch.from_numpy(self.from_env_action(zero_env)).to(pi).expand_as(pi)
        past = pi.new_zeros(*pi.shape[:2], 0, self.act_dim)  # window 1: no past actions
        q_pi = self.critic(win, mask, pi, past).min(1).values  # (M, n)
        q_rule = self.critic(win, mask, rule, past).min(1).values
        leave = (q_pi - q_rule > self.config.critic_gate).unsqueeze(-1)
        return torch.where(leave, pi, rule)

    def observe(self, obs, action, reward, next_obs, terminated, truncated):
        n = self.streams
        terminated = np.asarray(terminated, dtype=bool).reshape(n)
        truncated = np.asarray(truncated, dtype=bool).reshape(n)
        terminated = self._ends(terminated, truncated)
        self.buffer.add(
            np.asarray(obs, np.float32).reshape(n, self.obs_dim),
            self.from_env_action(np.asarray(action).reshape(n, self.act_dim)),
            np.asarray(reward, np.float32).reshape(n) * np.float32(self.config.reward_scale),
            np.asarray(next_obs, np.float32).reshape(n, self.obs_dim),
            terminated,
            truncated,
        )
        self.num_timesteps += self.num_envs
        self.obs_window.mark_done(terminated | truncated)
        if self.num_timesteps >= self.config.learning_starts:
            self.pending_steps += self.config.gradient_steps

    def _ends(self, terminated: np.ndarray, truncated: np.ndarray) -> np.ndarray:
        """The terminations the targets see: with ``time_limit: termination`` the env's time
        limit ends the task too, so nothing is bootstrapped after it."""
        if self.config.time_limit == "termination":
            return terminated | truncated
        return terminated

    def set_demonstrations(self, obs, action, reward, next_obs, terminated, truncated) -> None:
        """Store demonstrations apart from the replay: arrays ``(T, streams, ...)`` of T
        vectorised steps over every member's streams, as ``observe`` takes one (env actions,
        unscaled rewards). ``demo_fraction`` of each later minibatch is drawn from them, each
        member from its own streams. Not part of ``state_dict``: they are data the caller
        makes again (``multiswipt.demonstrations`` plays them from the scenario's seeds)."""
        if self.config.demo_fraction <= 0:
            raise ValueError("set_demonstrations: demo_fraction is 0, so none would be drawn")
        obs = np.asarray(obs, np.float32)
        steps, n = obs.shape[0], self.streams
        if steps < 1 or obs.shape[1:] != (n, self.obs_dim):
            raise ValueError(
                f"set_demonstrations: obs of shape {obs.shape}, expected (T >= 1, {n}, "
                f"{self.obs_dim})"
            )
        # consecutive steps per stream, so n-step returns run on within demonstrated episodes
        demos = ReplayBuffer(
            steps * n, n, self.obs_dim, self.act_dim, 1, self.config.n_step, self.config.gamma
        )
        action = np.asarray(action, np.float32).reshape(steps, n, self.act_dim)
        reward = np.asarray(reward, np.float32).reshape(steps, n)
        next_obs = np.asarray(next_obs, np.float32).reshape(steps, n, self.obs_dim)
        terminated = np.asarray(terminated, bool).reshape(steps, n)
        truncated = np.asarray(truncated, bool).reshape(steps, n)
        scale = np.float32(self.config.reward_scale)
        for t in range(steps):
            demos.add(
                obs[t],
                self.from_env_action(action[t]),
                reward[t] * scale,
                next_obs[t],
                self._ends(terminated[t], truncated[t]),
                truncated[t],
            )
        self.demos = demos

    def update(self) -> dict[str, float]:
        """The losses of the last gradient step; with several members, keys are prefixed with
        the member index (``"2/losses/qf1_loss"``)."""
        if self.pending_steps <= 0:
            return {}
        losses: dict[str, torch.Tensor] = {}
        while self.pending_steps > 0:
            losses = self._train_step(to_tensors(self._sample(), self.device))
            self.pending_steps -= 1
            self.n_updates += 1
        keys = list(losses)
        values = torch.stack(
            [losses[k].detach().float().reshape(self.members) for k in keys]
        ).tolist()
        if self.members == 1:
            return {k: v[0] for k, v in zip(keys, values, strict=True)}
        return {
            f"{m}/{k}": v[m] for k, v in zip(keys, values, strict=True) for m in range(self.members)
        }

    def _sample(self) -> dict[str, np.ndarray]:
        """Every member's minibatch, drawn with its own generator."""
        cfg = self.config
        if self.sequence_replay:
            steps = None if cfg.sequence_steps == "all" else cfg.batch_size
            return self.buffer.sample_sequence_members(
                cfg.sequences, steps, self.rngs, self.num_envs
            )
        n_demo = 0 if self.demos is None else round(cfg.batch_size * cfg.demo_fraction)
        n_demo = min(n_demo, cfg.batch_size - 1)  # at least one own transition
        self.demo_rows = n_demo  # the minibatch's last rows are demonstrations
        if n_demo == 0:
            return self.buffer.sample_members(cfg.batch_size, self.rngs, self.num_envs)
        own = self.buffer.sample_members(cfg.batch_size - n_demo, self.rngs, self.num_envs)
        demo = self.demos.sample_members(n_demo, self.rngs, self.num_envs)
        return {k: np.concatenate([own[k], demo[k]], axis=1) for k in own}

    @staticmethod
    def _views(b: dict[str, torch.Tensor]) -> tuple[States, States]:
        """The evaluated states of a minibatch and the states that follow them."""
        if "seq_obs" in b:
            cur = Sequences(b["seq_obs"], b["seq_actions"], b["index"], b["obs"])
            nxt = cur.following(b["next_obs"], b.get("next_index"))
            return States(cur, None, None), States(nxt, None, None)
        return (
            States(b["obs"], b["mask"], b["past_actions"]),
            States(b["next_obs"], b["next_mask"], b["next_past_actions"]),
        )

    @staticmethod
    def _mean(x: torch.Tensor, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """Mean over a minibatch's evaluated steps (the last axis of ``(M, ..., B)``), weighted
        where the minibatch gives weights ``(M, B)`` (every step of padded sequences)."""
        if "weight" not in b:
            return x.mean(-1)
        w = b["weight"]
        return (x * w.view(w.shape[0], *([1] * (x.dim() - 2)), w.shape[1])).sum(-1)

    def _discount(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """``(M, B)`` the factor of the bootstrap value in the critics' targets: gamma, or
        gamma^m after an m-step return (``n_step``), and 0 after a termination."""
        return (1.0 - b["terminated"]) * (b["discount"] if "discount" in b else self.config.gamma)

    def _critic_step(
        self, b: dict[str, torch.Tensor], cur: States, target: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        """One gradient step of every critic towards ``target`` (M, B) at the states ``cur``;
        the critic losses (M,)."""
        cfg = self.config
        q = self.critic(cur.obs, cur.mask, b["actions"], cur.past_actions)  # (M, E, B)
        per_critic = self._mean((q - target.unsqueeze(1)).square(), b)  # (M, E)
        qf_loss = per_critic.sum()
        self.critic_opt.zero_grad(set_to_none=True)
        qf_loss.backward()
        self._clip(list(self.critic.parameters()))
        self.critic_opt.step()
        losses = {f"losses/qf{i + 1}_loss": per_critic[:, i] for i in range(cfg.n_critics)}
        losses["losses/qf_loss"] = per_critic.sum(1) / cfg.n_critics
        losses["losses/qf1_values"] = self._mean(q[:, 0], b)
        return losses

    def _clip(self, params: list[torch.Tensor]) -> None:
        if self.config.max_grad_norm > 0:
            clip_member_grads(params, self.members, self.config.max_grad_norm)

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

    # -- members ---------------------------------------------------------------------------
    def member_streams(self, members: list[int]) -> np.ndarray:
        """The stream (row) indices of ``members``, in order."""
        return np.concatenate(
            [np.arange(m * self.num_envs, (m + 1) * self.num_envs) for m in members]
        )

    def _like(self, seeds: list[int]) -> OffPolicyLearner:
        """A fresh learner of this one's algorithm, spaces and configuration with a member per
        seed of ``seeds`` (whose state ``select`` and ``join`` then load)."""
        from agents.factory import make_learner

        return make_learner(
            self.algo,
            self.observation_space,
            self.action_space,
            num_envs=self.num_envs,
            profile=self.profile,
            seed=seeds[0],
            overrides=config_to_dict(self.config),
            device=str(self.device),
            members=len(seeds),
            seeds=list(seeds),
        )

    def select(self, members: list[int], include_buffer: bool = True) -> OffPolicyLearner:
        """A learner holding only ``members`` (in that order), with their exact state:
        parameters, targets, optimizer moments, temperatures, random streams, windows, counters
        and (``include_buffer``) replay buffers. It continues as those members would here."""
        out = self._like([self.seeds[m] for m in members])
        d = self.state_dict()
        streams = self.member_streams(members)
        d["nets"] = _slice_members(d["nets"], self.members, members)
        d["last_losses"] = _slice_members(d["last_losses"], self.members, members)
        d["np_rng"] = [d["np_rng"][m] for m in members]
        d["torch_rng"] = [d["torch_rng"][m] for m in members]
        d["obs_window"] = {
            k: None if v is None else np.asarray(v)[streams] for k, v in d["obs_window"].items()
        }
        out.load_state_dict(d)
        if include_buffer:
            b = self.buffer.state_dict()
            out.buffer_load_state_dict(
                {
                    k: (
                        v[:, streams]
                        if k in ReplayBuffer._ARRAYS
                        else v[streams]
                        if k == "last_done"
                        else v
                    )
                    for k, v in b.items()
                }
            )
        return out

    @classmethod
    def join(cls, parts: list[OffPolicyLearner]) -> OffPolicyLearner:
        """One learner holding the members of ``parts`` in order, each with its exact state
        (the inverse of ``select``): a stopped seed batch whose seeds were saved apart resumes
        as a batch. The parts must agree on everything but their members' state, and stand at
        the same step and update counts (ordinary for the seeds of one batch)."""
        first = parts[0]
        counts = {
            (p.num_timesteps, p.n_updates, p.pending_steps, p.n_policy_updates) for p in parts
        }
        if len(counts) > 1:
            raise ValueError(f"join: the parts stand at different steps and updates ({counts})")
        if any(config_to_dict(p.config) != config_to_dict(first.config) for p in parts):
            raise ValueError("join: the parts have different configurations")
        out = first._like([s for p in parts for s in p.seeds])
        states = [p.state_dict() for p in parts]
        d = dict(states[0])
        d["nets"] = _join_members([s["nets"] for s in states])
        d["last_losses"] = _join_members([s["last_losses"] for s in states])
        d["np_rng"] = [r for s in states for r in s["np_rng"]]
        d["torch_rng"] = [g for s in states for g in s["torch_rng"]]
        windows = [s["obs_window"] for s in states]
        d["obs_window"] = {
            k: None
            if any(w[k] is None for w in windows)
            else np.concatenate([np.asarray(w[k]) for w in windows])
            for k in windows[0]
        }
        out.load_state_dict(d)
        buffers = [p.buffer.state_dict() for p in parts]
        if len({(int(b["pos"]), bool(b["full"])) for b in buffers}) > 1:
            raise ValueError("join: the parts' replay buffers hold different step counts")
        joined = dict(buffers[0])
        for k in ReplayBuffer._ARRAYS:
            joined[k] = np.concatenate([b[k] for b in buffers], axis=1)
        joined["last_done"] = np.concatenate([b["last_done"] for b in buffers])
        out.buffer_load_state_dict(joined)
        return out

    def buffer_state_dict(self):
        return self.buffer.state_dict()

    def buffer_load_state_dict(self, d):
        self.buffer.load_state_dict(d)


def _join_members(parts: list[Any]) -> Any:
    """``parts`` (nested dicts and lists of one structure) joined member-wise: every tensor of
    a member-stacked state has the members on its leading axis (``_slice_members``; tested for
    every network and optimizer tensor), so tensors of one or more axes are concatenated there;
    scalars (an optimizer's step count) and other values are the first part's."""
    first = parts[0]
    if isinstance(first, dict):
        return {k: _join_members([p[k] for p in parts]) for k in first}
    if isinstance(first, list):
        return [_join_members([p[i] for p in parts]) for i in range(len(first))]
    if isinstance(first, torch.Tensor):
        # a copy: fused Adam counts its steps in place
        return torch.cat(parts) if first.dim() >= 1 else first.clone()
    return first


def _slice_members(obj: Any, members: int, keep: list[int]) -> Any:
    """Every tensor of ``obj`` (nested dicts and lists) whose leading axis stacks ``members``
    slices, cut down to the ``keep`` slices; anything else is kept as it is."""
    if isinstance(obj, dict):
        return {k: _slice_members(v, members, keep) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_slice_members(v, members, keep) for v in obj]
    if isinstance(obj, torch.Tensor) and obj.dim() >= 1 and obj.shape[0] % members == 0:
        per = obj.shape[0] // members
        idx = torch.tensor(keep, device=obj.device)
        return (
            obj.reshape(members, per, *obj.shape[1:])[idx]
            .reshape(len(keep) * per, *obj.shape[1:])
            .clone()
        )
    if isinstance(obj, torch.Tensor):
        return obj.clone()  # not shared with the batch: fused Adam counts its steps in place
    return obj
