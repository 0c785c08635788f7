"""Sequence replay: whole episodes sampled, the SRU run once per sequence, and the same numbers
as the per-transition windows on the same transitions."""

import copy

import numpy as np
import pytest
import torch
from toy_envs import Chain

from agents import make_learner
from agents.buffers import ReplayBuffer, to_tensors

T = 6  # episode length the whole-episode window is made for (Chain: 2-6 steps)


def _fill(buf: ReplayBuffer, lengths: list[list[int]], steps: int) -> None:
    """Episodes of the given lengths per stream; obs = (stream, episode, step in episode)."""
    n = buf.num_envs
    ep, t = np.zeros(n, int), np.zeros(n, int)
    for _ in range(steps):
        obs = np.stack([np.arange(n), ep, t], 1).astype(np.float32)
        done = np.array([t[e] + 1 >= lengths[e][ep[e] % len(lengths[e])] for e in range(n)])
        buf.add(
            obs,
            obs[:, 2:] + 0.5,
            obs[:, 2] * 0.1,
            obs + [[0, 0, 1]],
            done & (ep % 2 == 0),
            done & (ep % 2 == 1),
        )
        t = np.where(done, 0, t + 1)
        ep = ep + done


@pytest.mark.parametrize("capacity", [400, 2 * 17])  # the second wraps the ring
def test_sequences_are_the_stored_episodes(capacity):
    buf = ReplayBuffer(capacity, num_envs=2, obs_dim=3, act_dim=1, window=T + 1)
    _fill(buf, [[3, 1, 6, 2], [5, 2, 4]], steps=60)
    rngs = [np.random.default_rng(1), np.random.default_rng(2)]
    b = buf.sample_sequence_members(5, 40, rngs, streams=1, where=True)
    m, length, s, _ = b["seq_obs"].shape
    assert (m, length, s) == (2, T, 5)
    stored = {
        (int(buf.obs[r, e, 0]), int(buf.obs[r, e, 1]), int(buf.obs[r, e, 2]))
        for r in range(buf.rows)
        for e in range(2)
    }
    for mi in range(m):
        for j in range(s):
            seq = b["seq_obs"][mi, :, j]
            n = int((seq[:, 2] > 0).sum() + 1)  # step numbers count from 0, padding is zeros
            env, episode, first = seq[0]
            assert env == mi  # member m draws from its own stream
            np.testing.assert_array_equal(seq[:n, 2], first + np.arange(n))
            assert (seq[:n, 1] == episode).all() and (seq[n:] == 0).all()
            # from the episode's first stored step to its last
            assert first == 0 or (env, episode, first - 1) not in stored
            assert (env, episode, first + n) not in stored
    # every evaluated step is the stored transition at its index
    idx, pos = b["index"] % s, b["index"] // s
    rows, envs = b["rows"].reshape(m, -1), b["envs"].reshape(m, -1)
    for mi in range(m):
        np.testing.assert_array_equal(b["seq_obs"][mi, pos[mi], idx[mi]], b["obs"][mi])
        np.testing.assert_array_equal(buf.obs[rows[mi], envs[mi]], b["obs"][mi])
        np.testing.assert_array_equal(buf.next_obs[rows[mi], envs[mi]], b["next_obs"][mi])
        np.testing.assert_array_equal(b["seq_actions"][mi, pos[mi], idx[mi]], b["actions"][mi])


def test_every_step_weights_the_valid_steps_equally():
    buf = ReplayBuffer(400, num_envs=1, obs_dim=3, act_dim=1, window=T + 1)
    _fill(buf, [[3, 1, 6, 2]], steps=50)
    b = buf.sample_sequence_members(4, None, [np.random.default_rng(0)], streams=1)
    w = b["weight"][0].reshape(T, 4)
    valid = (b["seq_obs"][0, :, :, 2] > 0) | (np.arange(T)[:, None] == 0)
    np.testing.assert_allclose(w[valid], 1.0 / valid.sum())
    assert (w[~valid] == 0).all()


def test_evaluated_steps_are_uniform_over_transitions():
    """Episodes drawn in proportion to their length, then steps uniform on them: each stored
    transition is evaluated equally often, as per-transition sampling draws it."""
    buf = ReplayBuffer(1000, num_envs=1, obs_dim=3, act_dim=1, window=T + 1)
    _fill(buf, [[1, 6, 2, 5]], steps=140)  # lengths 1 to 6
    rng = np.random.default_rng(0)
    hits = np.zeros(buf.pos)
    for _ in range(4000):
        b = buf.sample_sequence_members(8, 64, [rng], streams=1, where=True)
        np.add.at(hits, b["rows"], 1)
    share = hits / hits.sum() * buf.pos
    assert share.std() < 0.05 and share.min() > 0.85  # uniform: 1 +- sampling noise
    by_len = {}
    lengths = np.diff(np.flatnonzero(np.r_[buf.episode_start[: buf.pos, 0], True]))
    for start, n in zip(np.flatnonzero(buf.episode_start[: buf.pos, 0]), lengths, strict=True):
        by_len.setdefault(n, []).append(share[start : start + n].mean())
    means = {n: float(np.mean(v)) for n, v in by_len.items()}
    assert max(means.values()) - min(means.values()) < 0.06, means


def _learner(**extra):
    over = {
        "actor_sru_hidden": 8,
        "actor_kan": (8,),
        "critic_sru_hidden": 8,
        "critic_sru_layers": 2,
        "critic_kan": (8,),
        "batch_size": 48,
        "sequences": 5,
        "learning_starts": 0,
        "policy_frequency": 1,
        "buffer_size": 200,
        **extra,
    }
    return make_learner(
        "sac_sk",
        Chain.observation_space,
        Chain.action_space,
        num_envs=2,
        overrides=over,
        members=2,
        seeds=[3, 4],
        horizon=T,
    )


def _filled(learner, steps=150):
    env = [Chain(2, seed=s) for s in (0, 1)]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        a = rng.uniform(-1, 1, (4, 1)).astype(np.float32)
        parts = [e.step(x) for e, x in zip(env, np.split(a, 2), strict=True)]
        o, r, nxt, term, trunc = (np.concatenate([p[i] for p in parts]) for i in range(5))
        learner.observe(o, a, r, nxt, term, trunc)
    learner.pending_steps = 0
    return learner


def _double(learner):
    for name in ("actor", "critic", "critic_target"):
        getattr(learner, name).double()
    for opt in (learner.actor_opt, learner.critic_opt, learner.alpha_opt):
        for g in opt.param_groups:
            g["lr"] = 0.0  # gradients are compared, not steps
    return learner


def _tensors(batch):
    return {
        k: v.double() if v.is_floating_point() else v
        for k, v in to_tensors(batch, torch.device("cpu")).items()
    }


def test_sequences_equal_per_transition_windows_in_double():
    """Whole-episode window: actor outputs, Q values, every loss and every gradient of one
    update agree with the per-transition windows of the same transitions (float64)."""
    torch.set_num_threads(1)
    seq = _double(_filled(_learner()))
    assert seq.sequence_replay and seq.config.window == T + 1 and seq.buffer.full  # wrapped
    win = copy.deepcopy(seq)
    b = seq.buffer.sample_sequence_members(5, 48, seq.rngs, seq.num_envs, where=True)
    rows, envs = b.pop("rows"), b.pop("envs")
    old = {k: v.reshape(2, 48, *v.shape[1:]) for k, v in seq.buffer._gather(rows, envs).items()}
    bs, bw = _tensors(b), _tensors(old)
    assert bw["mask"][:, :, 0].logical_not().all()  # the windows reach each episode's start
    (cs, ns), (cw, nw) = seq._views(bs), win._views(bw)
    worst = 0.0

    def same(a, c):
        nonlocal worst
        dev = float((a - c).abs().max().detach() / c.abs().max().detach())
        worst = max(worst, dev)
        assert dev < 1e-6, dev

    with torch.no_grad():
        for s_, w_ in ((cs, cw), (ns, nw)):
            for a, c in zip(seq.actor(s_.obs, s_.mask), win.actor(w_.obs, w_.mask), strict=True):
                same(a, c)
            act = torch.tanh(bs["rewards"]).unsqueeze(-1)
            same(
                seq.critic(s_.obs, s_.mask, act, s_.past_actions),
                win.critic(w_.obs, w_.mask, act, w_.past_actions),
            )
            same(
                seq.critic(s_.obs, s_.mask, act, s_.past_actions, frozen_prefix=True),
                win.critic(w_.obs, w_.mask, act, w_.past_actions, frozen_prefix=True),
            )
    ls, lw = seq._train_step(bs), win._train_step(bw)
    assert set(ls) == set(lw)
    for k in ls:
        same(ls[k], lw[k])
    for name in ("actor", "critic"):
        for (pn, p), q in zip(
            getattr(seq, name).named_parameters(), getattr(win, name).parameters(), strict=True
        ):
            assert p.grad is not None and q.grad is not None, pn
            same(p.grad, q.grad)
    same(seq.log_alpha.grad, win.log_alpha.grad)
    print(f"largest relative deviation: {worst:.2e}")


def test_sequence_replay_is_the_default_only_for_the_whole_episode():
    assert _learner().sequence_replay
    whole = make_learner("sac_sk", Chain.observation_space, Chain.action_space, horizon=T)
    assert whole.config.sequences > 0 and whole.sequence_replay
    short = make_learner(
        "sac_sk", Chain.observation_space, Chain.action_space, overrides={"window": 3}, horizon=T
    )
    assert short.config.sequences == 0 and not short.sequence_replay
    off = make_learner(
        "sac_sk", Chain.observation_space, Chain.action_space, overrides={"sequences": 0}, horizon=T
    )
    assert off.config.window == T + 1 and not off.sequence_replay


@pytest.mark.parametrize("steps", ["sample", "all"])
def test_sequence_replay_trains(steps):
    learner = _filled(_learner(sequence_steps=steps), steps=80)
    learner.pending_steps = 3
    out = learner.update()
    assert out and all(np.isfinite(v) for v in out.values())
