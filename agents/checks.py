"""Hyperparameters checked before a learner is built: each field of a config dataclass has the
type its annotation names and lies within bounds that keep training finite, so a bad value
fails at once with a line naming it (``agent.hyperparameters.gamma: ...``), not mid-training.

A field without an entry in ``BOUNDS`` is still checked by its type (an integer >= 0, a finite
number), so new fields are covered from the start.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from agents.config import NETWORKS, POLICY_HEADS, SEQUENCE_STEPS, TIME_LIMITS

#: name -> (low, high, low is open): the value must lie in [low, high] (or (low, high]).
BOUNDS: dict[str, tuple[float, float, bool]] = {
    "gamma": (0.0, 1.0, True),
    "tau": (0.0, 1.0, True),
    "gae_lambda": (0.0, 1.0, False),
    "batch_size": (1, 2**20, False),
    "buffer_size": (1, 2**34, False),
    "learning_starts": (0, 10**12, False),
    "gradient_steps": (1, 1000, False),
    "n_step": (1, 1000, False),
    "policy_frequency": (1, 10**6, False),
    "target_network_frequency": (1, 10**6, False),
    "n_critics": (1, 64, False),
    "window": (1, 10**4, False),
    "sequences": (0, 2**20, False),
    "kan_grid_size": (1, 1000, False),
    "set_features": (0, 4096, False),
    "set_prefix": (0, 2**20, False),
    "set_hidden": (1, 2**16, False),
    "set_heads": (1, 256, False),
    "set_attention": (0, 16, False),
    "actor_sru_hidden": (1, 2**16, False),
    "critic_sru_hidden": (1, 2**16, False),
    "actor_sru_layers": (1, 64, False),
    "critic_sru_layers": (1, 64, False),
    "n_steps": (1, 10**8, False),
    "n_epochs": (1, 10**4, False),
    "alpha": (0.0, 1e6, True),
    "max_grad_norm": (0.0, 1e9, False),
    "exploration_noise": (0.0, 1e3, False),
    "policy_noise": (0.0, 1e3, False),
    "noise_clip": (0.0, 1e3, False),
    "clip_coef": (0.0, 1e3, True),
    "ent_coef": (0.0, 1e6, False),
    "vf_coef": (0.0, 1e6, False),
    "reward_scale": (0.0, 1e9, True),
    "log_std_init": (-20.0, 20.0, False),
    "target_kl": (0.0, 1e6, True),
    "target_entropy": (-1e6, 1e6, False),
    "entropy_ratio": (0.0, 1.0, False),
    "critic_gate": (0.0, 1e6, False),
    "demo_fraction": (0.0, 1.0, False),
    "demo_bc": (0.0, 1e6, False),
    "demo_pretrain": (0, 10**7, False),
}
#: Learning rates (``*_lr``, ``learning_rate``).
LR_BOUNDS = (0.0, 10.0, True)
#: Layer widths (tuples of ints): each width, and how many layers.
WIDTH_MAX, LAYERS_MAX = 2**16, 64
#: Network kinds of ``NetArch.network``.
#: Last layers of an SRU -> KAN critic (``NetArch.critic_head``).
CRITIC_HEADS = ("linear", "kan")
#: Learners updated in one batched pass (``make_learner(members=...)``), and their seeds.
MEMBERS_MAX = 4096
SEED_MAX = 2**63 - 1

#: Fields whose value is one of a few names, and those names.
NAMED = {
    "network": NETWORKS,
    "critic_head": CRITIC_HEADS,
    "sequence_steps": SEQUENCE_STEPS,
    "time_limit": TIME_LIMITS,
}

_DEFAULT_INT = (0, 10**12, False)
_DEFAULT_FLOAT = (-1e12, 1e12, False)


def _bounds(name: str, default: tuple[float, float, bool]) -> tuple[float, float, bool]:
    if name.endswith("_lr") or name == "learning_rate":
        return LR_BOUNDS
    return BOUNDS.get(name, default)


def _in(name: str, value: float, bounds: tuple[float, float, bool]) -> None:
    low, high, open_low = bounds
    ok = (value > low if open_low else value >= low) and value <= high
    if not ok:
        interval = f"{'(' if open_low else '['}{_num(low)}, {_num(high)}]"
        raise ValueError(f"agent.hyperparameters.{name}: {value!r} is outside {interval}")


def _num(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def _integer(name: str, value: Any) -> int:
    # YAML 1.2 reads 1e6 as a float: a whole number is taken as the integer it is.
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        return int(value)
    if not isinstance(value, int) or isinstance(value, bool):
        raise ValueError(
            f"agent.hyperparameters.{name}: expected an integer, got {type(value).__name__}"
        )
    return value


def _number(name: str, value: Any) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise ValueError(
            f"agent.hyperparameters.{name}: expected a number, got {type(value).__name__}"
        )
    if not math.isfinite(value):
        raise ValueError(f"agent.hyperparameters.{name}: must be finite, got {value!r}")
    return float(value)


def _widths(name: str, value: Any) -> tuple[int, ...]:
    if not isinstance(value, (list, tuple)):
        raise ValueError(
            f"agent.hyperparameters.{name}: expected a list of layer widths, got "
            f"{type(value).__name__}"
        )
    if len(value) > LAYERS_MAX:
        raise ValueError(f"agent.hyperparameters.{name}: {len(value)} layers, at most {LAYERS_MAX}")
    out = tuple(_integer(name, w) for w in value)
    for w in out:
        _in(name, w, (1, WIDTH_MAX, False))
    return out


def checked(cfg: Any) -> Any:
    """``cfg`` with every field checked (whole floats given for integers become integers);
    a ``ValueError`` naming the field otherwise."""
    changes: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        name, kind, value = f.name, str(f.type).replace(" ", ""), getattr(cfg, f.name)
        optional = kind.endswith("|None")
        kind = kind.removesuffix("|None")
        if optional and value is None:
            continue
        if kind == "bool":
            if not isinstance(value, bool):
                raise ValueError(
                    f"agent.hyperparameters.{name}: expected true or false, got "
                    f"{type(value).__name__}"
                )
        elif kind == "int":
            value = _integer(name, value)
            _in(name, value, _bounds(name, _DEFAULT_INT))
        elif kind == "float":
            value = _number(name, value)
            _in(name, value, _bounds(name, _DEFAULT_FLOAT))
        elif kind == "tuple[int,...]":
            value = _widths(name, value)
        elif kind == "tuple[float,float]":
            if not isinstance(value, (list, tuple)) or len(value) != 2:
                raise ValueError(f"agent.hyperparameters.{name}: expected [low, high]")
            lo, hi = (_number(name, v) for v in value)
            if not lo < hi:
                raise ValueError(
                    f"agent.hyperparameters.{name}: needs low < high, got [{lo:g}, {hi:g}]"
                )
            value = (lo, hi)
        elif kind == "str" and not isinstance(value, str):
            raise ValueError(
                f"agent.hyperparameters.{name}: expected a name, got {type(value).__name__}"
            )
        if value is not getattr(cfg, name):
            changes[name] = value
    for name, names in NAMED.items():
        if hasattr(cfg, name) and getattr(cfg, name) not in names:
            raise ValueError(f"agent.hyperparameters.{name}: expected one of {', '.join(names)}")
    if getattr(cfg, "critic_gate", None) is not None and getattr(cfg, "window", 1) != 1:
        raise ValueError(
            "agent.hyperparameters.critic_gate: needs window 1 (acting keeps no past actions "
            f"for the critics), got window {cfg.window}"
        )
    if getattr(cfg, "demo_fraction", 0.0) >= 1.0:
        raise ValueError(
            "agent.hyperparameters.demo_fraction: must be below 1 (the rest of each minibatch "
            f"is the learner's own replay), got {cfg.demo_fraction}"
        )
    if getattr(cfg, "demo_bc", 0.0) > 0 and getattr(cfg, "demo_fraction", 0.0) <= 0:
        raise ValueError(
            "agent.hyperparameters.demo_bc: needs demonstrations (demo_fraction > 0) to clone"
        )
    if getattr(cfg, "demo_bc_normalise", False) and getattr(cfg, "demo_bc", 0.0) <= 0:
        raise ValueError(
            "agent.hyperparameters.demo_bc_normalise: needs demo_bc > 0 (a cloning term to "
            "weigh the Q term against)"
        )
    if getattr(cfg, "demo_pretrain", 0) > 0 and getattr(cfg, "demo_fraction", 0.0) <= 0:
        raise ValueError(
            "agent.hyperparameters.demo_pretrain: needs demonstrations (demo_fraction > 0) to clone"
        )
    if getattr(cfg, "demo_fraction", 0.0) > 0 and getattr(cfg, "window", 1) != 1:
        raise ValueError(
            "agent.hyperparameters.demo_fraction: needs window 1 (demonstrations are stored "
            f"as single transitions), got window {cfg.window}"
        )
    _check_head(cfg)
    return dataclasses.replace(cfg, **changes) if changes else cfg


def _check_head(cfg: Any) -> None:
    """The policy head and what it needs of the rest of the config."""
    head = getattr(cfg, "policy_head", "gaussian")
    if head not in POLICY_HEADS:
        raise ValueError(
            f"agent.hyperparameters.policy_head: expected one of {', '.join(POLICY_HEADS)}, "
            f"got {head!r}"
        )
    if head == "categorical" and cfg.window != 1:
        got = "the whole episode (null)" if cfg.window is None else cfg.window
        raise ValueError(
            "agent.hyperparameters.policy_head: 'categorical' needs window 1 (its critics "
            f"read the newest observation's items), got window {got}"
        )


def checked_members(members: Any, seeds: Any) -> tuple[int, list[int] | None]:
    """``members`` (an integer in [1, MEMBERS_MAX]) and ``seeds`` (None, or that many integers in
    [0, SEED_MAX]) checked; a ``ValueError`` naming the argument otherwise."""
    members = _integer("members", members)
    _in("members", members, (1, MEMBERS_MAX, False))
    if seeds is None:
        return members, None
    if not isinstance(seeds, (list, tuple)):
        raise ValueError(
            f"agent.hyperparameters.seeds: expected a list of seeds, got {type(seeds).__name__}"
        )
    out = [_integer("seeds", s) for s in seeds]
    for s in out:
        _in("seeds", s, (0, SEED_MAX, False))
    if len(out) != members:
        raise ValueError(
            f"agent.hyperparameters.seeds: {members} members need {members} seeds, got {len(out)}"
        )
    return members, out


def checked_horizon(horizon: Any) -> int:
    """The episode length behind a whole-episode window (``window=None``): an integer >= 1 whose
    window (``horizon + 1`` observations) stays within the bounds of ``window``."""
    horizon = _integer("horizon", horizon)
    _, high, _ = BOUNDS["window"]
    if horizon < 1:
        raise ValueError(f"agent.hyperparameters.horizon: {horizon!r} is outside [1, {high - 1}]")
    if horizon + 1 > high:
        raise ValueError(
            f"agent.hyperparameters.window: the whole episode ({horizon} slots) needs a "
            f"window of {horizon + 1} observations, at most {high}; set an explicit window"
        )
    return horizon
