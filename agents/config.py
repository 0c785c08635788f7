"""Hyperparameters: one dataclass per algorithm family (a docstring per field), presets, and
``REGISTRY``, the one table of the algorithms (what every list of algorithm names reads).

``preset(algo, profile)`` returns the config of ``algo`` (one of ``ALGORITHMS``: sac_sk, sac,
td3, ddpg, ppo) for ``profile`` in {"cpu", "paper"}; ``apply_overrides`` sets any field by name.
This module imports no torch, so multiswipt's schema and CLI read the registry at no cost.

* ``paper``: the paper's SAC-SK settings (gamma 0.92, actor lr 3e-4, critic lr 1e-3, batch 1024,
  tau 5e-3, replay 1e6, policy frequency 2, initial temperature 0.2 tuned to -|A|) and its
  widths (actor SRU 1x128 -> KAN 256, 256; critic SRU 2x128 -> KAN 128 -> KAN -> Q), the SRU
  reading the whole episode so far. The baselines use the same training settings with
  MLP(256, 256) networks.
* ``cpu`` (the default): the same algorithm settings with batch 256 and narrower SRU/KAN widths
  (actor SRU 1x64 -> KAN 64, 64; critic SRU 1x64 -> KAN 64 -> KAN -> Q), chosen by measurement
  (docs/AGENTS.md: cost per update and learning figures).
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

PROFILES: tuple[str, ...] = ("cpu", "paper")
#: Torso kinds (``NetArch.network``): ``mlp``, ``sru_kan`` (SAC-SK) and its ablations
#: ``sru_mlp`` (SRU then an MLP) and ``kan`` (KAN layers, no SRU); see ``nets/actor_critic.py``.
NETWORKS: tuple[str, ...] = ("mlp", "sru_kan", "sru_mlp", "kan")


@dataclass
class SetArch:
    """The set encoder in front of a learner's networks (the off-policy learners and PPO)."""

    set_features: int = 0
    """features per item when the observation holds a set (0: no set encoder): ``set_prefix``
    global values, then items of this many features, the last a presence flag; a network shared
    by every item reads it and attention heads pool the present ones (``nets/set_encoder.py``)"""
    set_prefix: int = 0
    """global values before the items of a set observation"""
    set_hidden: int = 64
    """width of the set encoder's per-item network"""
    set_heads: int = 4
    """attention heads of the set encoder's pooling (and of its self-attention blocks)"""
    set_attention: int = 0
    """self-attention blocks over the items before the pooling (0: each item is read alone),
    so an item's embedding can compare it with the other present items"""


@dataclass
class NetArch(SetArch):
    """Network shape shared by the off-policy learners."""

    network: str = "mlp"
    """torso kind: "mlp", "sru_kan" (SRU -> KAN layers, the SAC-SK networks), or the ablations
    "sru_mlp" (SRU -> ReLU layers of the ``*_kan`` widths) and "kan" (``*_kan`` layers on the
    newest observation, no SRU)"""
    actor_hidden: tuple[int, ...] = (256, 256)
    """MLP actor hidden widths"""
    critic_hidden: tuple[int, ...] = (256, 256)
    """MLP critic hidden widths"""
    actor_sru_hidden: int = 64
    """SRU hidden size of the actor"""
    actor_sru_layers: int = 1
    """number of SRU layers of the actor"""
    actor_kan: tuple[int, ...] = (64, 64)
    """KAN layer widths of the actor (after the SRU)"""
    critic_sru_hidden: int = 64
    """SRU hidden size of each critic"""
    critic_sru_layers: int = 1
    """number of SRU layers of each critic"""
    critic_kan: tuple[int, ...] = (64, 64)
    """KAN layer widths of each critic"""
    kan_grid_size: int = 5
    """number of grid intervals of the KAN splines"""
    kan_grid_range: tuple[float, float] = (-1.0, 1.0)
    """range of the KAN grid (extended by 3 knots each side; bases vanish outside)"""
    kan_fused: bool = False
    """evaluate the KAN bases through torch.compile (faster at large batch; compiles on first
    use)"""
    critic_head: str = "linear"
    """last layer of an SRU -> KAN critic: "linear" (a linear layer to Q) or "kan" (the last KAN
    layer outputs Q directly, the paper's text)"""
    window: int | None = 1
    """observations the SRU sees: the last W of the episode, left-padded (1 = no memory); None =
    the whole episode so far (resolved from the episode length given to ``make_learner``).
    MLPs read the newest observation only"""


@dataclass
class OffPolicyConfig(NetArch):
    """Replay-based learners (SAC, SAC-SK, TD3, DDPG)."""

    gamma: float = 0.92
    """discount factor"""
    tau: float = 5e-3
    """target smoothing coefficient"""
    batch_size: int = 256
    """minibatch size sampled from the replay buffer"""
    buffer_size: int = 1_000_000
    """replay buffer capacity in transitions"""
    learning_starts: int = 5_000
    """transitions collected with uniform random actions before learning starts"""
    actor_lr: float = 3e-4
    """learning rate of the policy"""
    critic_lr: float = 1e-3
    """learning rate of the critics"""
    gradient_steps: int = 1
    """gradient steps per call of observe (one vectorised env step)"""
    policy_frequency: int = 2
    """policy updates are delayed to every this many critic updates; SAC then makes this many
    policy (and temperature) updates at once (CleanRL's schedule), TD3 makes one"""
    target_network_frequency: int = 1
    """target networks are updated every this many critic updates"""
    max_grad_norm: float = 0.0
    """gradient-norm clip for every network (0 = off)"""
    reward_scale: float = 1.0
    """rewards are stored times this factor, so Q-values (and the temperature's balance against
    them) live near unit scale; returns of tens of thousands otherwise leave the entropy term,
    the critic's initial outputs and Adam's step sizes orders of magnitude apart"""
    time_limit: str = "truncation"
    """what the end of an episode by the env's time limit (every agent truncated after T slots)
    is to the critics' targets: "truncation" bootstraps from the state after it (gymnasium's
    convention for a limit outside the task), "termination" bootstraps nothing: the task is
    finite, and an observation that shows the time left (``observation.mode: rich``) makes that
    end part of the state"""
    n_step: int = 1
    """steps of the critics' targets (n-step returns): the discounted sum of the next n scaled
    rewards of the episode, bootstrapped with gamma^n from the state n steps on; fewer where the
    episode (or what is stored of it) ends first, no bootstrap after a termination. Computed at
    sampling time from the stored transitions, uncorrected for the policy that took them (as
    Rainbow, D4PG and R2D2 do). 1 = the one-step target"""
    sequences: int | None = None
    """sequence replay (SRU torsos): sequences per minibatch, each a stored episode of up to
    window - 1 transitions that the SRU runs over once; 0 = per-transition windows; None = the
    default: batch_size / STEPS_PER_SEQUENCE (rounded up) when the window is the whole episode
    (where it is exact), 0 otherwise"""
    sequence_steps: str = "sample"
    """where sequence replay takes the losses: "sample" = batch_size steps drawn uniformly on the
    sequences, "all" = every step of every sequence (batch_size unused)"""
    critic_gate: float | None = None
    """acting deterministically (evaluation), the policy's action is flown only where the
    critics (their minimum) value it above the zero action by more than this margin (in Q units,
    after ``reward_scale``), else the zero action; None = off. Meant for actions anchored on a
    rule (``action.residual``), whose zero action is the rule's move: the policy leaves the rule
    only where its critics say so. Needs window 1 (acting keeps no past actions)"""
    demo_fraction: float = 0.0
    """share of every minibatch drawn from demonstrations (``set_demonstrations``: a rule's
    transitions, stored apart), the rest from the learner's own replay; RLPD's symmetric
    sampling is 0.5. 0 = off. Needs window 1"""


#: Policy heads of SAC, SAC-SK and PPO (``SACConfig.policy_head``, ``PPOConfig.policy_head``).
POLICY_HEADS: tuple[str, ...] = ("gaussian", "categorical")
#: The categorical head's default entropy target, as a share of log(valid choices): about 0.8
#: nats of 13 choices, a policy that leaves its best choice about one step in six.
CHOICE_ENTROPY_RATIO = 0.3
#: Evaluated steps per sampled sequence by default: sequence replay's default ``sequences`` is
#: ``batch_size / STEPS_PER_SEQUENCE`` (16 episodes for a batch of 256; docs/AGENTS.md: measured).
STEPS_PER_SEQUENCE = 16
#: Where sequence replay takes its losses (``OffPolicyConfig.sequence_steps``).
SEQUENCE_STEPS: tuple[str, ...] = ("sample", "all")
#: What the env's time limit is to a replay learner's targets (``OffPolicyConfig.time_limit``).
TIME_LIMITS: tuple[str, ...] = ("truncation", "termination")


@dataclass
class SACConfig(OffPolicyConfig):
    """SAC (MLP networks) and SAC-SK (``network="sru_kan"``)."""

    alpha: float = 0.2
    """initial entropy temperature"""
    autotune: bool = True
    """tune the temperature towards ``target_entropy``"""
    alpha_lr: float = 3e-4
    """learning rate of log(alpha)"""
    target_entropy: float | None = None
    """entropy target; None = -|A| (gaussian), or ``entropy_ratio`` times the log of each
    state's number of valid choices (categorical)"""
    entropy_ratio: float = CHOICE_ENTROPY_RATIO
    """the categorical head's entropy target as a share of log(valid choices) of each state
    (0: a deterministic policy, 1: uniform over the choices); ``target_entropy`` replaces it"""
    policy_head: str = "gaussian"
    """"gaussian": a squashed Gaussian over the action (SAC); "categorical": discrete SAC
    (Christodoulou 2019) over the env's pointer coding (``action.snap: slot``), a categorical
    policy and per-choice Q-values, each choice scored by one network on the set encoder's
    item values (``agents.nets.choice``). Needs the set encoder and window 1"""
    n_critics: int = 2
    """number of Q-functions (the minimum is used for targets)"""
    demo_bc: float = 0.0
    """weight of a behaviour-cloning term in the actor's loss on each minibatch's
    demonstrations (TD3+BC-style): the squared distance of the policy's deterministic action to
    the demonstrated one, beside the Q term (in Q units, after ``reward_scale``). 0 = off.
    Needs ``demo_fraction`` > 0"""
    demo_bc_normalise: bool = False
    """divide the actor's RL loss by the minibatch's mean |Q| (detached) before ``demo_bc``'s
    term is added: TD3+BC's lambda = 1 / mean|Q|, so ``demo_bc`` weighs the cloning against a Q
    of unit size whatever the reward scale (TD3+BC's alpha = 2.5 is ``demo_bc`` 0.4). The RL
    loss's own optimum is unchanged. Needs ``demo_bc`` > 0"""
    demo_pretrain: int = 0
    """steps of behaviour cloning alone on the demonstrations before the first gradient update
    (the cloning term of ``demo_bc`` on minibatches of ``batch_size`` demonstrations, Adam at
    ``demo_pretrain_lr``, no critic involved), so the actor starts RL from the cloned rule; done
    once, a resume does not repeat it. 0 = off. Needs demonstrations (``demo_fraction`` > 0)"""
    demo_pretrain_lr: float = 1e-3
    """learning rate of ``demo_pretrain``'s steps (an optimiser of their own)"""


@dataclass
class TD3Config(OffPolicyConfig):
    """TD3; DDPG is the preset with one critic, no target smoothing and no policy delay."""

    exploration_noise: float = 0.1
    """std of the Gaussian exploration noise (in units of half the action range)"""
    policy_noise: float = 0.2
    """std of the target policy smoothing noise (0 = none, DDPG)"""
    noise_clip: float = 0.5
    """clip of the target policy smoothing noise"""
    n_critics: int = 2
    """number of Q-functions (1 = DDPG)"""


@dataclass
class PPOConfig(SetArch):
    """PPO with a clipped objective, GAE, value loss and entropy bonus."""

    hidden: tuple[int, ...] = (64, 64)
    """hidden widths of the policy and the value MLPs (tanh activations; after the set encoder
    when it is on)"""
    policy_head: str = "gaussian"
    """"gaussian": a state-independent Gaussian over the action; "categorical": a masked
    categorical over the env's pointer coding (``action.snap: slot``), one logit per choice from
    one scorer on the set encoder's item values (``agents.nets.choice``), the value on the
    pooled encoding. Needs the set encoder"""
    gamma: float = 0.92
    """discount factor"""
    gae_lambda: float = 0.95
    """lambda of generalised advantage estimation"""
    learning_rate: float = 3e-4
    """Adam learning rate"""
    n_steps: int = 2048
    """env steps per rollout (per stream; a rollout holds n_steps * num_envs transitions)"""
    batch_size: int = 64
    """minibatch size"""
    n_epochs: int = 10
    """epochs over each rollout"""
    clip_coef: float = 0.2
    """policy ratio clip"""
    clip_vloss: bool = False
    """clip the value loss as the policy ratio"""
    ent_coef: float = 0.0
    """entropy bonus coefficient"""
    vf_coef: float = 0.5
    """value loss coefficient"""
    max_grad_norm: float = 0.5
    """gradient-norm clip"""
    norm_adv: bool = True
    """normalise advantages per minibatch"""
    target_kl: float | None = None
    """stop the epochs of a rollout early above this approximate KL (None = never)"""
    log_std_init: float = 0.0
    """initial log-std of the state-independent Gaussian policy"""
    reward_scale: float = 1.0
    """rewards are multiplied by this before the value targets are computed"""
    window: int = 1
    """observation window (PPO's MLPs read the newest observation only; kept for symmetry)"""


_PAPER_TRAINING: dict[str, Any] = dict(
    gamma=0.92,
    actor_lr=3e-4,
    critic_lr=1e-3,
    batch_size=1024,
    tau=5e-3,
    buffer_size=1_000_000,
    policy_frequency=2,
    target_network_frequency=1,
)
# SAC-SK: the SRU reads the whole episode so far (window None), and the critic's second KAN
# layer outputs Q (the text: "modified KAN (2 layers, 128) ... directly outputs").
_PAPER_SRU_KAN: dict[str, Any] = dict(
    network="sru_kan",
    actor_sru_hidden=128,
    actor_sru_layers=1,
    actor_kan=(256, 256),
    critic_sru_hidden=128,
    critic_sru_layers=2,
    critic_kan=(128,),
    critic_head="kan",
    window=None,
)
_CPU_SRU_KAN: dict[str, Any] = dict(
    network="sru_kan",
    actor_sru_hidden=64,
    actor_sru_layers=1,
    actor_kan=(64, 64),
    critic_sru_hidden=64,
    critic_sru_layers=1,
    critic_kan=(64,),
    critic_head="kan",
    window=None,
)
_DDPG: dict[str, Any] = dict(n_critics=1, policy_noise=0.0, policy_frequency=1)


@dataclass(frozen=True)
class Algorithm:
    """One learning algorithm, as the registry knows it."""

    config: type
    """its hyperparameter dataclass"""
    learner: str
    """its ``Learner`` class as ``"module:Class"``, imported on first use (so that reading the
    registry imports no torch); the class says what it has (``has_buffer``,
    ``supports_members``)"""
    presets: Mapping[str, Mapping[str, Any]]
    """per profile of ``PROFILES``, the values set over the config's defaults"""
    network: str | None = None
    """the torso the algorithm is defined by (SAC-SK: "sru_kan"); None: any of ``NETWORKS``"""
    heads: Mapping[str, str] = dataclasses.field(default_factory=dict)
    """other ``Learner`` classes by ``policy_head`` (SAC's discrete form), as ``learner``"""

    def learner_class(self, head: str = "gaussian") -> type:
        module, _, name = self.heads.get(head, self.learner).partition(":")
        return getattr(importlib.import_module(module), name)


_CHOICE_HEAD = {"categorical": "agents.choice_sac:ChoiceSAC"}
#: Every learning algorithm, by the name a scenario's ``agent.algorithm`` gives.
REGISTRY: dict[str, Algorithm] = {
    "sac_sk": Algorithm(
        SACConfig,
        "agents.sac:SAC",
        network="sru_kan",
        heads=_CHOICE_HEAD,
        presets={
            "paper": {**_PAPER_TRAINING, **_PAPER_SRU_KAN, "alpha": 0.2, "autotune": True},
            "cpu": {**_PAPER_TRAINING, **_CPU_SRU_KAN, "batch_size": 256},
        },
    ),
    "sac": Algorithm(
        SACConfig,
        "agents.sac:SAC",
        heads=_CHOICE_HEAD,
        presets={"paper": {**_PAPER_TRAINING}, "cpu": {**_PAPER_TRAINING, "batch_size": 256}},
    ),
    "td3": Algorithm(
        TD3Config,
        "agents.td3:TD3",
        presets={"paper": {**_PAPER_TRAINING}, "cpu": {**_PAPER_TRAINING, "batch_size": 256}},
    ),
    "ddpg": Algorithm(
        TD3Config,
        "agents.td3:TD3",
        presets={
            "paper": {**_PAPER_TRAINING, **_DDPG},
            "cpu": {**_PAPER_TRAINING, "batch_size": 256, **_DDPG},
        },
    ),
    "ppo": Algorithm(
        PPOConfig, "agents.ppo:PPO", presets={"paper": {"gamma": 0.92}, "cpu": {"gamma": 0.92}}
    ),
}
ALGORITHMS: tuple[str, ...] = tuple(REGISTRY)


def _coerce(value: Any, current: Any) -> Any:
    """YAML gives lists where the dataclass holds tuples."""
    if isinstance(current, tuple) and isinstance(value, list):
        return tuple(value)
    return value


def apply_overrides(cfg: Any, overrides: dict[str, Any] | None, algo: str) -> Any:
    """A copy of ``cfg`` with ``overrides`` set; an unknown key raises a one-line ValueError."""
    names = {f.name for f in dataclasses.fields(cfg)}
    changes = {}
    for key, value in (overrides or {}).items():
        if key not in names:
            raise ValueError(f"agent.{key}: unknown hyperparameter for {algo}")
        changes[key] = _coerce(value, getattr(cfg, key))
    return dataclasses.replace(cfg, **changes)


def preset(algo: str, profile: str = "cpu", overrides: dict[str, Any] | None = None) -> Any:
    """The config of ``algo`` under ``profile``, with ``overrides`` applied."""
    if algo not in ALGORITHMS:
        raise ValueError(f"agent.algo: unknown algorithm {algo!r} (expected one of {ALGORITHMS})")
    if profile not in PROFILES:
        raise ValueError(f"agent.profile: unknown profile {profile!r} (expected one of {PROFILES})")
    spec = REGISTRY[algo]
    cfg = spec.config(**spec.presets[profile])
    return apply_overrides(cfg, overrides, algo)


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """Plain dict of a config (tuples kept)."""
    return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)}


__all__ = [
    "ALGORITHMS",
    "PROFILES",
    "SEQUENCE_STEPS",
    "STEPS_PER_SEQUENCE",
    "SetArch",
    "NetArch",
    "OffPolicyConfig",
    "SACConfig",
    "TD3Config",
    "PPOConfig",
    "REGISTRY",
    "Algorithm",
    "preset",
    "apply_overrides",
    "config_to_dict",
]
