"""The ``Learner`` interface every algorithm implements, and checkpoint helpers.

A checkpoint is one ``torch.save`` file holding how the learner was built (algorithm, spaces,
config, seed) and its ``state_dict`` (networks, targets, optimizers, temperature, RNG states,
counters, act-time windows, rollout state). The replay buffer, when included, goes to a file of
its own beside it (``path + ".buffer.npz"``). Both are written to a temporary file first and moved
into place with ``os.replace``, so a crash never leaves a half-written checkpoint.

Loading never executes code: the checkpoint holds tensors and plain data only (numpy arrays are
stored as tensors and given back as arrays) and is read with ``torch.load(weights_only=True)``;
the buffer is read with ``np.load(allow_pickle=False)``. Anything else is a ``CheckpointError``.
"""

from __future__ import annotations

import abc
import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from agents.config import config_to_dict


class CheckpointError(ValueError):
    """A checkpoint file that cannot be used; the message is one line naming the file."""


#: Marks a numpy array (or numpy scalar) stored as a tensor, so loading gives back numpy.
_NDARRAY, _NPSCALAR = "__ndarray__", "__npscalar__"


def to_plain(obj: Any) -> Any:
    """``obj`` with numpy arrays and scalars replaced by marked tensors (``weights_only``-safe)."""
    if isinstance(obj, np.ndarray):
        if obj.dtype == object:
            raise TypeError("checkpoint: object arrays cannot be stored")
        return {_NDARRAY: torch.from_numpy(np.ascontiguousarray(obj).copy())}
    if isinstance(obj, np.generic):
        return {_NPSCALAR: torch.from_numpy(np.asarray(obj).reshape(1).copy())}
    if isinstance(obj, dict):
        return {k: to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(to_plain(v) for v in obj)
    return obj


def from_plain(obj: Any) -> Any:
    """The inverse of ``to_plain``."""
    if isinstance(obj, dict):
        if len(obj) == 1 and _NDARRAY in obj:
            return obj[_NDARRAY].numpy().copy()
        if len(obj) == 1 and _NPSCALAR in obj:
            return obj[_NPSCALAR].numpy()[0]
        return {k: from_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(from_plain(v) for v in obj)
    return obj


def load_plain(path: str | os.PathLike, map_location: str | None = None) -> Any:
    """A ``torch.save`` file of tensors and plain data; anything that would run code is refused."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # torch warns about foreign pickle protocols
            return from_plain(torch.load(path, map_location=map_location, weights_only=True))
    except FileNotFoundError:
        raise CheckpointError(f"{path}: missing") from None
    except Exception as err:  # the unpickler, zip and storage readers raise many types
        # The weights-only unpickler names the global it would have had to import.
        what = (
            "refused: it holds objects other than tensors and plain data (a file from an older "
            "version, or one whose loading could run code)"
            if "Unsupported global" in str(err)
            else "corrupt checkpoint (not a file of tensors and plain data)"
        )
        raise CheckpointError(f"{path}: {what}") from None


def load_arrays(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file; pickled objects inside are refused."""
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise ValueError("not an npz archive")
            return {k: data[k] for k in data.files}
    except Exception as err:  # zip, npy-header and pickle refusals raise many types
        what = (
            "refused: it holds pickled objects (loading them could run code)"
            if "pickle" in str(err)
            else "corrupt array file (not an npz archive of plain arrays)"
        )
        raise CheckpointError(f"{path}: {what}") from None


def buffer_path(path: str | os.PathLike) -> Path:
    """Where the replay buffer of checkpoint ``path`` lives."""
    return Path(str(path) + ".buffer.npz")


def atomic_torch_save(obj: Any, path: str | os.PathLike) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        torch.save(obj, tmp)
    except RuntimeError as err:  # torch's zip writer reports a full disk as a RuntimeError
        tmp.unlink(missing_ok=True)
        raise OSError(f"{path}: cannot write ({str(err).splitlines()[0][:120]})") from None
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)


def atomic_savez(arrays: dict[str, np.ndarray], path: str | os.PathLike) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp.npz")
    try:
        np.savez(tmp, **arrays)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)


class _HybridMethod:
    """``Cls.load(path)`` builds a new learner; ``obj.load(path)`` restores into ``obj``."""

    def __init__(self, fn):
        self.fn = fn
        self.__doc__ = fn.__doc__

    def __get__(self, obj, cls):
        target = obj if obj is not None else cls
        return lambda *args, **kwargs: self.fn(target, *args, **kwargs)


def _load(target: Any, path: str | os.PathLike, map_location: str | None = None) -> Learner:
    """Restore a checkpoint (and its replay buffer when its file exists)."""
    ckpt = load_plain(path, map_location=map_location)
    if not isinstance(ckpt, dict) or not {"meta", "state"} <= set(ckpt):
        raise CheckpointError(f"{path}: not a learner checkpoint (no meta and state)")
    if isinstance(target, type):
        from agents.factory import make_learner

        meta = ckpt["meta"]
        target = make_learner(
            meta["algo"],
            gym.spaces.Box(meta["obs_low"], meta["obs_high"], dtype=np.float32),
            gym.spaces.Box(meta["act_low"], meta["act_high"], dtype=np.float32),
            num_envs=meta["num_envs"],
            overrides=meta["config"],
            seed=meta["seed"],
            profile=meta.get("profile", "cpu"),
            device=map_location or meta.get("device", "cpu"),
            members=meta.get("members", 1),
            seeds=meta.get("seeds"),
        )
    target.load_state_dict(ckpt["state"])
    bpath = buffer_path(path)
    if bpath.exists() and target.has_buffer:
        target.buffer_load_state_dict(load_arrays(bpath))
    return target


def _never() -> bool:
    return False


def _ignore(done: int, total: int) -> None:
    return None


class Learner(abc.ABC):
    """``members`` learning agents of one algorithm and config (1 = one learner), each over
    ``num_envs`` parallel streams with its own parameters, optimizer state, replay buffer and
    random streams. Arrays passed to ``act``/``observe`` hold ``members * num_envs`` rows,
    member-major (member m owns rows ``m * num_envs .. (m + 1) * num_envs - 1``)."""

    #: asked during long work inside one ``update`` (``SAC``'s cloning before its first
    #: update): True stops that work there, to go on at a later call. A trainer sets it to its
    #: stop flag, so that a signal is honoured within a step, not minutes later.
    interrupt: Callable[[], bool] = staticmethod(_never)
    #: told ``(steps done, steps in all)`` after each step of that work, so that a trainer's
    #: progress line does not fall silent for the minutes of one ``update``.
    long_work_progress: Callable[[int, int], None] = staticmethod(_ignore)

    algo: str = ""
    has_buffer: bool = False
    supports_members: bool = False

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        action_space: gym.spaces.Box,
        num_envs: int,
        config: Any,
        seed: int,
        device: str,
        profile: str = "cpu",
        members: int = 1,
        seeds: list[int] | None = None,
    ):
        if members > 1 and not self.supports_members:
            raise ValueError(
                f"{self.algo or type(self).__name__}: no batched members "
                "(build one learner per member)"
            )
        self.members = int(members)
        self.seeds = (
            [int(seed)] if seeds is None and members == 1 else [int(x) for x in seeds or []]
        )
        if len(self.seeds) != self.members:
            raise ValueError(f"learner: {self.members} members need {self.members} seeds")
        self.observation_space = observation_space
        self.action_space = action_space
        self.num_envs = num_envs
        self.streams = self.members * num_envs
        self.config = config
        self.seed = self.seeds[0]
        self.profile = profile
        self.device = torch.device(device)
        self.obs_dim = int(np.prod(observation_space.shape))
        self.act_dim = int(np.prod(action_space.shape))
        self.act_low = np.asarray(action_space.low, dtype=np.float32).reshape(-1)
        self.act_high = np.asarray(action_space.high, dtype=np.float32).reshape(-1)
        # one numpy and one torch stream per member, seeded as a lone learner would be
        self.rngs = [np.random.default_rng(s) for s in self.seeds]
        self.generators = []
        for s in self.seeds:
            g = torch.Generator(device=self.device)
            g.manual_seed(s)
            self.generators.append(g)
        self.rng, self.generator = self.rngs[0], self.generators[0]
        self.num_timesteps = 0  # per member
        self.n_updates = 0

    # -- action scaling: networks act in [-1, 1]^A -------------------------------------------
    def to_env_action(self, a: np.ndarray) -> np.ndarray:
        return (self.act_low + 0.5 * (a + 1.0) * (self.act_high - self.act_low)).astype(np.float32)

    def from_env_action(self, a: np.ndarray) -> np.ndarray:
        span = np.where(self.act_high > self.act_low, self.act_high - self.act_low, 1.0)
        return np.clip(2.0 * (np.asarray(a, np.float32) - self.act_low) / span - 1.0, -1.0, 1.0)

    # -- the interface --------------------------------------------------------------------
    @abc.abstractmethod
    def act(
        self, obs: np.ndarray, deterministic: bool = False, episode_start: np.ndarray | None = None
    ) -> np.ndarray:
        """Actions ``(B, act_dim)`` within the action space for observations ``(B, obs_dim)``."""

    @abc.abstractmethod
    def observe(self, obs, action, reward, next_obs, terminated, truncated) -> None:
        """Record a batch of B transitions (one vectorised env step)."""

    @abc.abstractmethod
    def update(self) -> dict[str, float]:
        """Do the gradient work due; its losses ({} when nothing was due)."""

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly, except the replay buffer."""
        return {
            "num_timesteps": self.num_timesteps,
            "n_updates": self.n_updates,
            "np_rng": [r.bit_generator.state for r in self.rngs],
            "torch_rng": [g.get_state() for g in self.generators],
        }

    def load_state_dict(self, d: dict[str, Any]) -> None:
        self.num_timesteps = int(d["num_timesteps"])
        self.n_updates = int(d["n_updates"])
        if len(d["np_rng"]) != self.members:
            raise ValueError(f"checkpoint of {len(d['np_rng'])} members for {self.members}")
        for r, st in zip(self.rngs, d["np_rng"], strict=True):
            r.bit_generator.state = st
        for g, st in zip(self.generators, d["torch_rng"], strict=True):
            g.set_state(st)

    def buffer_state_dict(self) -> dict[str, np.ndarray]:
        raise NotImplementedError(f"{self.algo} has no replay buffer")

    def buffer_load_state_dict(self, d: dict[str, np.ndarray]) -> None:
        raise NotImplementedError(f"{self.algo} has no replay buffer")

    def save(self, path: str | os.PathLike, include_buffer: bool = False) -> None:
        """Write a checkpoint (and the replay buffer beside it when ``include_buffer``)."""
        meta = {
            "algo": self.algo,
            "num_envs": self.num_envs,
            "seed": self.seed,
            "members": self.members,
            "seeds": list(self.seeds),
            "profile": self.profile,
            "device": str(self.device),
            "config": config_to_dict(self.config),
            "obs_low": np.asarray(self.observation_space.low, np.float32),
            "obs_high": np.asarray(self.observation_space.high, np.float32),
            "act_low": self.act_low,
            "act_high": self.act_high,
        }
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        atomic_torch_save(to_plain({"meta": meta, "state": self.state_dict()}), path)
        if include_buffer and self.has_buffer:
            atomic_savez(self.buffer_state_dict(), buffer_path(path))

    load = _HybridMethod(_load)


def optimizer(params, lr: float) -> torch.optim.Adam:
    """Adam over few tensors, fused kernel."""
    return torch.optim.Adam(list(params), lr=lr, fused=True)


def clip_member_grads(params: list[torch.Tensor], members: int, max_norm: float) -> None:
    """Clip each member's gradient norm (over all of ``params``, whose leading axis holds the
    members' slices in order) to ``max_norm``, as ``clip_grad_norm_`` would per lone learner."""
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return
    sq = torch.stack([g.reshape(members, -1).square().sum(1) for g in grads]).sum(0)
    scale = (max_norm / (sq.sqrt() + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(
            scale.view(members, *([1] * (g.dim() - 1))).repeat_interleave(
                g.shape[0] // members, dim=0
            )
        )


def soft_update(target: torch.nn.Module, source: torch.nn.Module, tau: float) -> None:
    """Polyak averaging in one foreach call."""
    with torch.no_grad():
        t = [p for p in target.parameters()]
        s = [p for p in source.parameters()]
        torch._foreach_lerp_(t, s, tau)
