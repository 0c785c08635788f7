"""Observation windows rebuilt from the replay buffer by index, never crossing an episode start."""

import numpy as np

from agents.buffers import ObsWindow, ReplayBuffer


def _fill(buf: ReplayBuffer, lengths_per_env: list[list[int]], steps: int):
    """Episodes of the given lengths per stream; obs encodes (env, episode, step in episode).
    Returns the log of (row, env) -> list of obs of the episode so far."""
    n = buf.num_envs
    ep = np.zeros(n, int)
    t = np.zeros(n, int)
    history: dict[tuple[int, int], list[float]] = {}
    current: list[list[float]] = [[] for _ in range(n)]
    for step in range(steps):
        obs = np.array([[e * 1000 + ep[e] * 10 + t[e]] for e in range(n)], np.float32)
        nxt = obs + 1
        done = np.array(
            [t[e] + 1 >= lengths_per_env[e][ep[e] % len(lengths_per_env[e])] for e in range(n)]
        )
        term = done & (np.arange(n) % 2 == 0)  # stream 0 terminates, stream 1 truncates
        trunc = done & ~term
        row = buf.pos
        buf.add(obs, np.zeros((n, 1)), np.zeros(n), nxt, term, trunc)
        for e in range(n):
            current[e].append(float(obs[e, 0]))
            history[(step, e)] = (row, list(current[e]), float(nxt[e, 0]))
            t[e] += 1
            if done[e]:
                ep[e] += 1
                t[e] = 0
                current[e] = []
    return history


def _check(buf: ReplayBuffer, history, window: int, oldest_step: int):
    for (step, e), (row, episode, nxt) in history.items():
        if step < oldest_step:
            continue
        assert buf.next_obs[row, e, 0] == nxt
        obs, mask, _ = buf.windows(np.array([row]), np.array([e]))
        # expected: the last `window` obs of the episode, but nothing overwritten
        avail = step - oldest_step + 1
        expect = episode[-min(window, len(episode), avail) :]
        got = obs[0, mask[0], 0].tolist()
        assert got == expect, (step, e, got, expect)
        assert mask[0, -1] and not mask[0, : window - len(expect)].any()
        assert (obs[0, ~mask[0]] == 0).all()


def test_windows_stop_at_episode_starts():
    buf = ReplayBuffer(capacity=400, num_envs=2, obs_dim=1, act_dim=1, window=4)
    history = _fill(buf, [[3, 1, 6, 2], [5, 2, 7]], steps=60)
    _check(buf, history, window=4, oldest_step=0)


def test_windows_do_not_reach_overwritten_rows():
    buf = ReplayBuffer(capacity=2 * 25, num_envs=2, obs_dim=1, act_dim=1, window=5)
    history = _fill(buf, [[9], [13]], steps=63)  # wraps the 25-row ring twice
    assert buf.full
    _check(buf, history, window=5, oldest_step=63 - 25)


def test_sampled_next_windows_are_shifted_windows():
    buf = ReplayBuffer(capacity=400, num_envs=2, obs_dim=1, act_dim=1, window=3)
    history = _fill(buf, [[4, 2], [3]], steps=40)
    batch = buf.sample(64, np.random.default_rng(0))
    np.testing.assert_array_equal(batch["next_obs"][:, :-1], batch["obs"][:, 1:])
    np.testing.assert_array_equal(batch["next_mask"][:, :-1], batch["mask"][:, 1:])
    assert batch["next_mask"][:, -1].all()
    np.testing.assert_array_equal(batch["next_obs"][:, -1, 0], batch["obs"][:, -1, 0] + 1)
    assert len(history) == 80


def test_action_windows_hold_the_actions_taken_at_the_window_steps():
    """A critic's SRU reads, at each past step, the action taken then; the newest is evaluated."""
    buf = ReplayBuffer(capacity=400, num_envs=2, obs_dim=1, act_dim=1, window=4)
    rng = np.random.default_rng(1)
    t = np.zeros(2, int)
    for step in range(50):
        obs = np.array([[step * 10 + e] for e in range(2)], np.float32)
        done = t + 1 >= np.array([3, 5])
        buf.add(obs, -obs, np.zeros(2), obs + 0.5, np.zeros(2, bool), done)  # action = -obs
        t = np.where(done, 0, t + 1)
    batch = buf.sample(128, rng)
    assert batch["past_actions"].shape == (128, 3, 1)
    np.testing.assert_array_equal(batch["actions"][:, 0], -batch["obs"][:, -1, 0])
    np.testing.assert_array_equal(batch["past_actions"][..., 0], -batch["obs"][:, :-1, 0])
    # the next window's past actions end with the action taken at the newest step
    np.testing.assert_array_equal(batch["next_past_actions"][:, -1], batch["actions"])
    np.testing.assert_array_equal(batch["next_past_actions"][:, :-1], batch["past_actions"][:, 1:])
    assert (batch["past_actions"][~batch["mask"][:, :-1]] == 0).all()
    assert (~batch["mask"]).any()  # some windows cross an episode start


def test_act_time_window_equals_replay_window():
    """The window the actor sees while acting is the one rebuilt for that transition."""
    buf = ReplayBuffer(capacity=400, num_envs=2, obs_dim=1, act_dim=1, window=3)
    win = ObsWindow(3)
    ep_len = [3, 4]
    t = np.zeros(2, int)
    seen = []
    for step in range(20):
        obs = np.array([[step * 10 + e] for e in range(2)], np.float32)
        o, m = win.push(obs, episode_start=None)
        seen.append((o.copy(), m.copy()))
        done = t + 1 >= ep_len
        buf.add(obs, np.zeros((2, 1)), np.zeros(2), obs + 0.5, np.zeros(2, bool), done)
        win.mark_done(done)
        t = np.where(done, 0, t + 1)
    for step, (o, m) in enumerate(seen):
        for e in range(2):
            ro, rm, _ = buf.windows(np.array([step]), np.array([e]))
            np.testing.assert_array_equal(rm[0], m[e])
            np.testing.assert_array_equal(ro[0], o[e])


def test_window_of_one_is_the_observation():
    buf = ReplayBuffer(capacity=10, num_envs=1, obs_dim=2, act_dim=1, window=1)
    for i in range(4):
        buf.add(
            np.full((1, 2), i),
            np.zeros((1, 1)),
            np.zeros(1),
            np.full((1, 2), i + 1),
            np.zeros(1, bool),
            np.ones(1, bool),
        )
    obs, mask, _ = buf.windows(np.arange(4), np.zeros(4, int))
    assert obs.shape == (4, 1, 2) and mask.all()
    np.testing.assert_array_equal(obs[:, 0, 0], np.arange(4))
