"""Speed of the agents: KAN layer, SAC against stable-baselines3, milliseconds per update.

    python benchmarks/bench_update.py            # everything (a few minutes on one core)
    python benchmarks/bench_update.py \
        --only memory,kan,sb3,updates,shared,window,profiles,members,encoder,choice,fleet,seeds
    python benchmarks/bench_update.py --only paper_budget   # SAC-SK's paper profile at 150000 steps
    python benchmarks/bench_update.py --only ppo_choice   # PPO over the pointer, against SAC-SK
    python benchmarks/bench_update.py --only n_step       # n-step returns (3) against one-step
    python benchmarks/bench_update.py --only memory --device cuda   # the memory cost on a GPU

Everything runs on one thread (``--threads``) so the figures compare like with like; times are
process CPU time (medians), which other work on a shared machine disturbs less than wall time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from agents import PolicyMap, make_learner
from agents.nets.kan import KANLayer

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "agents"))
from spline_reference import cox_de_boor  # the KAN test's reference

# -- KAN layer ----------------------------------------------------------------------------


def timeit(fn, repeat: int = 20, warmup: int = 3) -> float:
    """Median milliseconds of process CPU time of ``fn()`` (less sensitive than wall time to
    other work on a shared machine; the process runs one thread)."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return 1e3 * float(np.median(times))


def bench_kan(batch: int = 1024, width: int = 256, grid: int = 5) -> None:
    nb = grid + 3
    torch.manual_seed(0)
    x = torch.randn(batch, width, requires_grad=True)
    eager = KANLayer(width, width, grid)
    fused = KANLayer(width, width, grid, fused=True)
    fused.load_state_dict(eager.state_dict())
    w_base, w_spline = eager.base_weight[0], eager.spline_weight[0]

    def reference():  # same layer, bases by Cox-de Boor (efficient-kan's layout)
        bases = cox_de_boor(x, grid, (-1.0, 1.0)).transpose(1, 2).reshape(batch, -1)
        y = torch.nn.functional.silu(x) @ w_base + bases @ w_spline
        y.sum().backward()

    bare_in = torch.randn(batch, width * nb, requires_grad=True)
    bare_w = torch.randn(width * nb, width, requires_grad=True)

    def bare():  # the spline matrix product alone, same shape, gradients for both operands
        (bare_in @ bare_w).sum().backward()

    def ours(layer):
        return lambda: layer(x).sum().backward()

    fused(x)  # compile outside the timing
    t_ref, t_bare = timeit(reference), timeit(bare)
    t_eager, t_fused = timeit(ours(eager)), timeit(ours(fused))
    print(f"\n## KAN layer forward+backward, batch {batch}, {width} -> {width}, grid {grid}")
    print("| variant | ms | vs Cox-de Boor | vs bare spline matmul |")
    print("|---|---|---|---|")
    for name, t in [
        ("Cox-de Boor reference", t_ref),
        ("bare spline matmul", t_bare),
        ("KANLayer (eager)", t_eager),
        ("KANLayer (fused=True)", t_fused),
    ]:
        print(f"| {name} | {t:.2f} | {t_ref / t:.2f}x faster | {t / t_bare:.2f}x |")


# -- SAC against stable-baselines3 ----------------------------------------------------------


class _OurLoop:
    """Our SAC on Pendulum-v1 with SB3's defaults where they matter (MLP 256-256, batch 256, one
    gradient step and one policy step per env step, lr 3e-4, initial temperature 1.0)."""

    def __init__(self, starts: int):
        self.env = gym.make("Pendulum-v1")
        self.learner = make_learner(
            "sac",
            self.env.observation_space,
            self.env.action_space,
            overrides={
                "actor_hidden": (256, 256),
                "critic_hidden": (256, 256),
                "batch_size": 256,
                "learning_starts": starts,
                "policy_frequency": 1,
                "gradient_steps": 1,
                "gamma": 0.99,
                "actor_lr": 3e-4,
                "critic_lr": 3e-4,
                "alpha": 1.0,
            },
            seed=0,
        )
        self.obs, _ = self.env.reset(seed=0)
        self.start = True

    def learn(self, steps: int) -> None:
        learner, env, obs = self.learner, self.env, self.obs
        for _ in range(steps):
            a = learner.act(obs[None], episode_start=np.array([self.start]))
            nxt, r, te, tr, _ = env.step(a[0])
            learner.observe(obs[None], a, np.array([r]), nxt[None], np.array([te]), np.array([tr]))
            learner.update()
            self.start = te or tr
            obs = env.reset()[0] if self.start else nxt
        self.obs = obs


def bench_sb3(chunk: int = 250, rounds: int = 6, starts: int = 500) -> None:
    """Alternate chunks of env steps between the two implementations (so both see the same
    machine load) and compare per-chunk rates, by process CPU time and by wall time."""
    from stable_baselines3 import SAC

    ours = _OurLoop(starts)
    sb3 = SAC(
        "MlpPolicy",
        gym.make("Pendulum-v1"),
        batch_size=256,
        learning_starts=starts,
        train_freq=1,
        gradient_steps=1,
        policy_kwargs={"net_arch": [256, 256]},
        device="cpu",
        seed=0,
        verbose=0,
    )
    ours.learn(starts + 100)
    sb3.learn(total_timesteps=starts + 100)
    rates: dict[str, list[tuple[float, float]]] = {"ours": [], "sb3": []}
    for _ in range(rounds):
        for name, fn in (
            ("ours", lambda: ours.learn(chunk)),
            ("sb3", lambda: sb3.learn(chunk, reset_num_timesteps=False)),
        ):
            c0, w0 = time.process_time(), time.perf_counter()
            fn()
            rates[name].append(
                (chunk / (time.process_time() - c0), chunk / (time.perf_counter() - w0))
            )
    cpu = {k: float(np.median([r[0] for r in v])) for k, v in rates.items()}
    wall = {k: float(np.median([r[1] for r in v])) for k, v in rates.items()}
    pair = [o[0] / s[0] for o, s in zip(rates["ours"], rates["sb3"], strict=True)]
    print(
        f"\n## SAC on Pendulum-v1, MLP (256, 256), batch 256, 1 gradient step per env step "
        f"({rounds} alternating chunks of {chunk} steps after {starts + 100} warm-up steps)"
    )
    print("| implementation | env steps / CPU s (median) | env steps / wall s (median) |")
    print("|---|---|---|")
    for k in ("ours", "sb3"):
        print(
            f"| {'ours' if k == 'ours' else 'stable-baselines3'} | {cpu[k]:.0f} | {wall[k]:.0f} |"
        )
    print(
        f"ratio ours / sb3: {cpu['ours'] / cpu['sb3']:.2f}x by CPU time, "
        f"{wall['ours'] / wall['sb3']:.2f}x by wall time; per chunk pair (CPU): "
        + ", ".join(f"{p:.2f}" for p in pair)
    )


# -- milliseconds per update ------------------------------------------------------------------

OBS = gym.spaces.Box(-1.0, 1.0, (8,), np.float32)
ACT = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)


ROOT = Path(__file__).resolve().parents[1]
HORIZON = 30  # the paper's T: SAC-SK's default window is the whole episode (T + 1 steps)


def _filled(
    algo: str,
    profile: str,
    overrides: dict,
    num_envs: int = 1,
    fill: int = 2048,
    obs_dim: int = 8,
    device: str = "cpu",
    act_dim: int = 2,
):
    space = OBS if obs_dim == 8 else gym.spaces.Box(-1.0, 1.0, (obs_dim,), np.float32)
    learner = make_learner(
        algo,
        space,
        ACT if act_dim == 2 else gym.spaces.Box(-1.0, 1.0, (act_dim,), np.float32),
        num_envs=num_envs,
        profile=profile,
        overrides={"learning_starts": 0, **overrides},
        horizon=HORIZON,
        device=device,
    )
    rng = np.random.default_rng(0)
    for i in range(fill // num_envs):
        o = rng.uniform(-1, 1, (num_envs, obs_dim)).astype(np.float32)
        learner.observe(
            o,
            rng.uniform(-1, 1, (num_envs, act_dim)),
            rng.normal(size=num_envs),
            o,
            np.zeros(num_envs, bool),
            np.full(num_envs, i % HORIZON == HORIZON - 1),
        )
    learner.pending_steps = 0
    return learner


def ms_per_update(learner, n: int = 20) -> float:
    def step():
        learner.pending_steps = 1
        learner.update()

    return timeit(step, repeat=n, warmup=3)


def bench_updates() -> None:
    print("\n## Milliseconds per update (one critic + one policy step on average, obs 8, act 2)")
    print("| learner | batch 256 | batch 1024 |")
    print("|---|---|---|")
    for name, algo, profile in [
        ("SAC (MLP 256, 256)", "sac", "cpu"),
        ("SAC-SK cpu profile", "sac_sk", "cpu"),
        ("SAC-SK paper profile", "sac_sk", "paper"),
        ("TD3 (MLP 256, 256)", "td3", "cpu"),
    ]:
        row = [ms_per_update(_filled(algo, profile, {"batch_size": b})) for b in (256, 1024)]
        print(f"| {name} | {row[0]:.2f} | {row[1]:.2f} |")


def bench_paper_budget() -> None:
    """What SAC-SK at the paper's own network sizes would cost at the paper's budget: ms per
    update of each profile at its own batch and window (measured side by side), and the hours
    of updates alone for 150,000 env steps (one update a step)."""
    steps = 150_000
    print(f"\n## SAC-SK at the paper's budget ({steps} steps, one update a step), by profile")
    print("| profile | batch | window | ms per update | hours of updates | vs cpu |")
    print("|---|---|---|---|---|---|")
    base = None
    for profile in ("cpu", "paper"):
        learner = _filled("sac_sk", profile, {})
        ms = ms_per_update(learner, n=10)
        base = base or ms
        cfg = learner.config
        hours = ms * steps / 3.6e6
        print(
            f"| {profile} | {cfg.batch_size} | {cfg.window} | {ms:.1f} | {hours:.1f} | "
            f"{ms / base:.1f}x |"
        )


def cycle_ms(learners: dict, rounds: int = 4, cycles: int = 2) -> dict[str, float]:
    """Mean ms of process CPU time per update of each learner over whole cycles of its update
    schedule (``policy_frequency`` critic steps and the policy steps that come with them),
    blocks of ``cycles`` cycles taken in turn, ``rounds`` times, after one cycle of warm-up."""
    total = dict.fromkeys(learners, 0.0)
    count = dict.fromkeys(learners, 0)
    for r in range(rounds + 1):
        for name, learner in learners.items():
            n = learner.config.policy_frequency * (1 if r == 0 else cycles)
            t0 = time.process_time()
            for _ in range(n):
                learner.pending_steps = 1
                learner.update()
            if r:
                total[name] += time.process_time() - t0
                count[name] += n
    return {k: 1e3 * total[k] / count[k] for k in learners}


#: The two sizes of the memory cost: the main job's learner and the paper's.
MEMORY_SIZES = (
    ("main job: obs 83, batch 256, `cpu` profile", 83, 256, "cpu"),
    ("paper: obs 2, batch 1024, `paper` profile", 2, 1024, "paper"),
)


def bench_memory(device: str = "cpu") -> None:
    """SAC-SK's whole-episode window (sequence replay, the default; and per-transition windows)
    against window 1, side by side in one process, ms per update over whole update cycles."""
    print(
        f"\n## SAC-SK memory cost: ms per update over whole update cycles (episodes of T = "
        f"{HORIZON}, act 2, device {device})"
    )
    print(
        "| sizes | default (whole episode, sequences) | per-transition windows | window 1 | "
        "default / window 1 | windows / window 1 |"
    )
    print("|---|---|---|---|---|---|")
    for label, obs_dim, batch, profile in MEMORY_SIZES:
        fill = max(4096, 4 * batch)
        learners = {
            name: _filled(
                "sac_sk",
                profile,
                {"batch_size": batch, **ov},
                fill=fill,
                obs_dim=obs_dim,
                device=device,
            )
            for name, ov in (("default", {}), ("windows", {"sequences": 0}), ("w1", {"window": 1}))
        }
        ms = cycle_ms(learners)
        print(
            f"| {label} | {ms['default']:.1f} | {ms['windows']:.1f} | {ms['w1']:.1f} | "
            f"{ms['default'] / ms['w1']:.2f}x | {ms['windows'] / ms['w1']:.2f}x |",
            flush=True,
        )


def bench_encoder() -> None:
    """The main job's learner (SAC-SK, window 1, obs 83 = 3 globals + 16 terminal slots of 5,
    batch 256, cpu profile) with and without the set encoder, side by side, ms per update over
    whole update cycles."""
    print("\n## The set encoder's cost: the main job's learner, ms per update")
    print("| learner | without the encoder | with it (4 heads, 64 wide) | ratio |")
    print("|---|---|---|---|")
    base = {"batch_size": 256, "window": 1}
    learners = {
        name: _filled("sac_sk", "cpu", {**base, **ov}, fill=4096, obs_dim=83)
        for name, ov in (("flat", {}), ("encoder", {"set_features": 5, "set_prefix": 3}))
    }
    ms = cycle_ms(learners)
    print(
        f"| SAC-SK, window 1 | {ms['flat']:.1f} | {ms['encoder']:.1f} | "
        f"{ms['encoder'] / ms['flat']:.2f}x |"
    )


def bench_choice() -> None:
    """The main job's learner with the set encoder (obs 83 = 3 globals + 16 slots of 5): the
    Gaussian head over a 2-value action against the categorical head over the pointer coding's
    17 choices (discrete SAC), side by side, ms per update over whole update cycles."""
    print("\n## The categorical head's cost: the main job's learner, ms per update")
    print("| learner | Gaussian, act 2 | categorical, 17 choices | ratio |")
    print("|---|---|---|---|")
    base = {"batch_size": 256, "window": 1, "set_features": 5, "set_prefix": 3}
    learners = {
        "gaussian": _filled("sac_sk", "cpu", base, fill=4096, obs_dim=83),
        "categorical": _filled(
            "sac_sk",
            "cpu",
            {**base, "policy_head": "categorical"},
            fill=4096,
            obs_dim=83,
            act_dim=17,
        ),
    }
    ms = cycle_ms(learners)
    print(
        f"| SAC-SK, set encoder, window 1 | {ms['gaussian']:.1f} | {ms['categorical']:.1f} | "
        f"{ms['categorical'] / ms['gaussian']:.2f}x |"
    )


def bench_n_step() -> None:
    """``n_step`` 3 against 1, ms per update over whole update cycles: the returns are read from
    the ring at sampling time (and the bootstrap windows gathered a second time)."""
    print("\n## n-step returns' cost, ms per update (batch 256, obs 8, act 2)")
    print("| learner | n_step 1 | n_step 3 | ratio |")
    print("|---|---|---|---|")
    for name, algo, over in [
        ("SAC (MLP 256, 256)", "sac", {}),
        ("SAC-SK cpu profile (sequence replay, T = 30)", "sac_sk", {}),
        ("SAC-SK cpu profile, window 4 (per-transition windows)", "sac_sk", {"window": 4}),
    ]:
        learners = {
            n: _filled(algo, "cpu", {"batch_size": 256, "n_step": n, **over}) for n in (1, 3)
        }
        ms = cycle_ms(learners)
        print(f"| {name} | {ms[1]:.2f} | {ms[3]:.2f} | {ms[3] / ms[1]:.2f}x |")


#: PPO over the pointer coding in the main job (docs/AGENTS.md, "PPO over the pointer coding"):
#: a rollout of two episodes per UAV, four minibatches, four epochs (CleanRL's discrete shape).
PPO_CHOICE = {"n_steps": 60, "batch_size": 90, "n_epochs": 4}


def _ppo_rollout(learner, rng: np.random.Generator) -> None:
    """Fill ``learner``'s rollout with acted steps on random observations (every slot present)."""
    n = learner.num_envs
    for i in range(learner.config.n_steps):
        o = rng.uniform(-1, 1, (n, learner.obs_dim)).astype(np.float32)
        a = learner.act(o)
        done = np.full(n, i % HORIZON == HORIZON - 1)
        learner.observe(o, a, rng.normal(size=n), o, np.zeros(n, bool), done)


def bench_ppo_choice(uavs: int = 6, rounds: int = 5) -> None:
    """The main job's learner over the pointer coding (obs 83 = 3 globals + 16 slots of 5, 17
    choices, the set encoder, 6 UAVs sharing it): PPO's update of one rollout against SAC-SK's
    update (discrete SAC, one per env step of the fleet), process CPU time."""
    print(f"\n## PPO over the pointer coding against SAC-SK's (obs 83, 17 choices, {uavs} UAVs)")
    print("| learner | ms per update | gradient steps | ms per gradient step | ms per env step |")
    print("|---|---|---|---|---|")
    enc = {"set_features": 5, "set_prefix": 3, "policy_head": "categorical"}
    sac = _filled(
        "sac_sk", "cpu", {**enc, "batch_size": 256, "window": 1}, fill=4096, obs_dim=83, act_dim=17
    )
    sac_ms = cycle_ms({"sac": sac}, rounds=rounds)["sac"]
    print(f"| SAC-SK, categorical (batch 256) | {sac_ms:.1f} | 1 | {sac_ms:.1f} | {sac_ms:.1f} |")
    space = gym.spaces.Box(-1.0, 1.0, (83,), np.float32)
    choices = gym.spaces.Box(-1.0, 1.0, (17,), np.float32)
    ppo = make_learner("ppo", space, choices, num_envs=uavs, overrides={**enc, **PPO_CHOICE})
    rng = np.random.default_rng(0)
    times, before = [], 0
    for r in range(rounds + 1):  # the first update is warm-up
        _ppo_rollout(ppo, rng)
        before = ppo.n_updates
        t0 = time.process_time()
        ppo.update()
        if r:
            times.append(1e3 * (time.process_time() - t0))
    ms, steps, cfg = float(np.median(times)), ppo.n_updates - before, ppo.config
    print(
        f"| PPO, categorical ({cfg.n_steps} steps x {uavs} UAVs, minibatch {cfg.batch_size}, "
        f"{cfg.n_epochs} epochs) | {ms:.1f} | {steps} | {ms / steps:.2f} | "
        f"{ms / cfg.n_steps:.2f} |"
    )


def bench_profiles() -> None:
    print("\n## SAC-SK width candidates for the cpu profile (batch 256, ms per update)")
    print("| SRU hidden | KAN widths (actor = critic) | ms per update |")
    print("|---|---|---|")
    for w in (32, 64, 128):
        ov = {
            "batch_size": 256,
            "actor_sru_hidden": w,
            "actor_kan": (w, w),
            "critic_sru_hidden": w,
            "critic_sru_layers": 1,
            "critic_kan": (w, w),
        }
        print(f"| {w} | ({w}, {w}) | {ms_per_update(_filled('sac_sk', 'cpu', ov)):.2f} |")


def bench_window() -> None:
    print(
        f"\n## SAC-SK cpu profile: window W (batch 256, episodes of T = {HORIZON}, ms per update)"
    )
    print("| W | ms per update | vs W = 1 |")
    print("|---|---|---|")
    base = None
    for w, label in ((1, "1 (no memory)"), (8, "8"), (None, f"T + 1 = {HORIZON + 1} (default)")):
        ms = ms_per_update(_filled("sac_sk", "cpu", {"window": w}))
        base = base or ms
        print(f"| {label} | {ms:.2f} | {ms / base:.2f}x |")


def bench_shared() -> None:
    print("\n## Multi-agent: ms per env step (act + observe + update), SAC-SK cpu profile")
    print("| agents | shared (one learner, batched) | independent (one learner each) |")
    print("|---|---|---|")
    rng = np.random.default_rng(0)
    for n in (1, 4, 16):
        ids = [f"uav_{i}" for i in range(n)]
        row = []
        for sharing in ("shared", "independent"):
            pm = PolicyMap(
                ids,
                sharing,
                lambda k: make_learner(
                    "sac_sk",
                    OBS,
                    ACT,
                    num_envs=k,
                    overrides={"learning_starts": 64},
                    horizon=HORIZON,
                ),
            )
            obs = {a: rng.uniform(-1, 1, 8).astype(np.float32) for a in ids}
            rew = {a: 0.0 for a in ids}
            false = {a: False for a in ids}

            def step(pm=pm, obs=obs, rew=rew, false=false):
                act = pm.act(obs)
                pm.observe(obs, act, rew, obs, false, false)
                pm.update()

            for _ in range(66):  # past learning_starts for every learner
                step()
            row.append(timeit(step, repeat=10, warmup=2))
        print(f"| {n} | {row[0]:.2f} | {row[1]:.2f} |")


def _filled_members(algo: str, members: int, fill: int = 1024, window: int | None = None):
    """A batched learner of ``members`` members (cpu profile, batch 256), each buffer filled."""
    extra = {} if window is None else {"window": window}
    learner = make_learner(
        algo,
        OBS,
        ACT,
        num_envs=1,
        members=members,
        seeds=list(range(members)),
        overrides={"learning_starts": 0, **extra},
        horizon=HORIZON,
    )
    rng = np.random.default_rng(0)
    for i in range(fill):
        o = rng.uniform(-1, 1, (members, 8)).astype(np.float32)
        learner.observe(
            o,
            rng.uniform(-1, 1, (members, 2)),
            rng.normal(size=members),
            o,
            np.zeros(members, bool),
            np.full(members, i % HORIZON == HORIZON - 1),
        )
    learner.pending_steps = 0
    return learner


def bench_members(ks: tuple[int, ...] = (1, 4, 16, 64)) -> None:
    """ms per update of K learners in one batched update against K lone learners' updates
    (K times one lone learner's update, measured on one lone learner), side by side."""
    print(
        "\n## K learners: one batched update against K lone updates (cpu profile, batch 256, "
        "obs 8, act 2; SAC-SK with its whole-episode window, T = 30)"
    )
    print(
        "| learner | K | batched ms per update | K lone updates ms | batched / one lone | "
        "speed-up |"
    )
    print("|---|---|---|---|---|---|")
    for algo, label, window in (
        ("sac", "SAC", None),
        ("sac_sk", "SAC-SK, window 1", 1),
        ("sac_sk", "SAC-SK (default window)", None),
    ):
        one = ms_per_update(_filled_members(algo, 1, window=window), n=10)
        for k in ks:
            batched = one if k == 1 else ms_per_update(_filled_members(algo, k, window=window), n=5)
            print(
                f"| {label} | {k} | {batched:.1f} | {k * one:.1f} | {batched / one:.2f}x | "
                f"{k * one / batched:.1f}x |",
                flush=True,
            )


def _wall(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def bench_fleet(steps: int = 600) -> None:
    """Training wall time on ``large_area`` (six clusters): six independent SAC-SK learners (one
    batched learner) against one shared learner, the same env steps, local backend."""
    import tempfile

    from multiswipt.config import load_scenario
    from multiswipt.network import build_network
    from multiswipt.orchestration.jobs import Job
    from multiswipt.orchestration.run.training import run_job

    print(
        f"\n## large_area: six independent SAC-SK learners against one shared ({steps} steps "
        "per UAV, learning from step 60, wall seconds of training)"
    )
    print("| sharing | wall s | vs shared |")
    print("|---|---|---|")
    times = {}
    for sharing in ("shared", "independent", "shared", "independent"):
        sc = load_scenario(
            ROOT / "scenarios" / "large_area.yaml",
            [
                f"train.steps={steps}",
                "train.eval_interval=0",
                "train.checkpoint_interval=0",
                f"agent.sharing={sharing}",
                "agent.hyperparameters={learning_starts: 360}"
                if sharing == "shared"
                else "agent.hyperparameters={learning_starts: 60}",
            ],
        )
        net = build_network(sc)
        with tempfile.TemporaryDirectory() as tmp:
            job = Job("fleet", None if sharing == "shared" else list(range(net.n_uavs)), 0, tmp)
            times.setdefault(sharing, []).append(
                _wall(lambda sc=sc, net=net, job=job: run_job(sc, net, job))
            )
    shared = min(times["shared"])
    for k, v in times.items():
        print(f"| {k} | {min(v):.1f} | {min(v) / shared:.2f}x |")


def bench_seeds(n_seeds: int = 5, steps: int = 900) -> None:
    """Wall time of ``n_seeds`` training seeds of SAC-SK on ``paper_uniform`` trained as one
    batch (``seed_batch``) against one seed alone, training and evaluation included."""
    import tempfile

    from multiswipt.config import load_scenario
    from multiswipt.orchestration.experiments.scale import point_scenario
    from multiswipt.orchestration.run.runner import start_run
    from multiswipt.orchestration.run.seed_batch import run_seed_batch

    sc = load_scenario(
        ROOT / "scenarios" / "paper_uniform.yaml",
        [
            "agent.profile=cpu",
            f"train.steps={steps}",
            "train.eval_interval=0",
            "train.checkpoint_interval=0",
            "agent.hyperparameters={learning_starts: 300}",
        ],
    )
    seeds = [point_scenario(sc, 1, s) for s in range(n_seeds)]
    print(
        f"\n## {n_seeds} seeds of SAC-SK (cpu) on paper_uniform, {steps} steps each: one batch "
        "against one seed (wall seconds, training and evaluation)"
    )
    with tempfile.TemporaryDirectory() as tmp:
        one = min(
            _wall(lambda: start_run(seeds[0], tmp, quiet=True, plots=False)) for _ in range(2)
        )
        batch = _wall(lambda: run_seed_batch(seeds, tmp, quiet=True, plots=False))
        lone = _wall(lambda: [start_run(s, tmp, quiet=True, plots=False) for s in seeds])
    print("| what | wall s | vs one seed |")
    print("|---|---|---|")
    print(f"| one seed | {one:.1f} | 1.00x |")
    print(f"| {n_seeds} seeds, one batch | {batch:.1f} | {batch / one:.2f}x |")
    print(f"| {n_seeds} seeds, one after another | {lone:.1f} | {lone / one:.2f}x |")


SECTIONS = {
    "memory": bench_memory,
    "kan": bench_kan,
    "sb3": bench_sb3,
    "updates": bench_updates,
    "profiles": bench_profiles,
    "paper_budget": bench_paper_budget,
    "window": bench_window,
    "shared": bench_shared,
    "members": bench_members,
    "encoder": bench_encoder,
    "choice": bench_choice,
    "n_step": bench_n_step,
    "ppo_choice": bench_ppo_choice,
    "fleet": bench_fleet,
    "seeds": bench_seeds,
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", default=",".join(SECTIONS))
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--device", default="cpu", help="device of the memory section")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    for name in args.only.split(","):
        SECTIONS[name](**({"device": args.device} if name == "memory" else {}))


if __name__ == "__main__":
    main()
