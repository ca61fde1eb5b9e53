"""Segments cut from the step replay: contents and targets against a brute-force construction."""

import numpy as np
import pytest

from vdfp.replay import Replay


def fill(replay, episode_lengths, rng):
    """Add episodes of random steps; returns the per-episode arrays for brute force."""
    episodes = []
    for length in episode_lengths:
        obs = rng.normal(size=(length, replay.obs_dim)).astype(np.float32)
        act = rng.uniform(-1, 1, size=(length, replay.action_dim)).astype(np.float32)
        rew = rng.normal(size=length).astype(np.float32)
        for t in range(length):
            replay.add(obs[t], act[t], rew[t], obs[t] + 1, t == length - 1, t == length - 1)
        episodes.append((obs, act, rew))
    return episodes


def brute_force_segment(obs, act, rew, t, length, gamma):
    pairs = np.zeros((length, obs.shape[1] + act.shape[1]), np.float32)
    n = min(length, len(rew) - t)
    pairs[:n] = np.concatenate([obs[t:t + n], act[t:t + n]], axis=1)
    target = sum(gamma**j * float(rew[t + j]) for j in range(n))
    return pairs, target


@pytest.mark.parametrize("length", [1, 16, 64, 256])
def test_segment_targets_match_brute_force_sum(length):
    rng = np.random.default_rng(0)
    replay = Replay(5, 2, 10_000)
    lengths = [300, 37, 1, 120]
    episodes = fill(replay, lengths, rng)
    starts_of = np.cumsum([0, *lengths])
    all_starts = np.arange(sum(lengths))
    segments, conditions, returns = replay.segments(all_starts, length, 0.99)
    for absolute in all_starts:
        e = np.searchsorted(starts_of, absolute, side="right") - 1
        obs, act, rew = episodes[e]
        pairs, target = brute_force_segment(obs, act, rew, absolute - starts_of[e], length, 0.99)
        np.testing.assert_array_equal(segments[absolute], pairs)
        np.testing.assert_array_equal(conditions[absolute], pairs[0])
        assert returns[absolute] == pytest.approx(target, rel=1e-5, abs=1e-5)


def test_segments_of_the_open_episode_are_not_sampled():
    rng = np.random.default_rng(1)
    replay = Replay(3, 1, 1000)
    fill(replay, [50], rng)
    for _ in range(30):  # an episode still running
        replay.add(np.zeros(3), np.zeros(1), 0.0, np.zeros(3), False, False)
    starts = replay.sample_segment_starts(rng, 10_000)
    assert starts.min() >= 0 and starts.max() < 50
    # DDPG's transitions include the running episode at once
    assert len(replay) == 80


def test_ring_buffer_keeps_windows_inside_live_steps():
    rng = np.random.default_rng(2)
    replay = Replay(4, 2, 500)
    episodes = fill(replay, [200] * 6, rng)  # 1200 steps through a 500-step ring
    starts = replay.sample_segment_starts(rng, 5000)
    assert starts.min() >= replay.oldest == 700
    segments, _, returns = replay.segments(starts, 64, 0.9)
    for i in rng.choice(len(starts), 50, replace=False):
        s = starts[i]
        obs, act, rew = episodes[s // 200]
        pairs, target = brute_force_segment(obs, act, rew, s % 200, 64, 0.9)
        np.testing.assert_array_equal(segments[i], pairs)
        assert returns[i] == pytest.approx(target, rel=1e-5, abs=1e-5)


def test_min_segment_length_skips_episode_tails():
    rng = np.random.default_rng(3)
    replay = Replay(2, 1, 1000)
    fill(replay, [40, 40], rng)
    starts = replay.sample_segment_starts(rng, 2000, min_length=16)
    assert np.all(replay.episode_end[starts] - starts > 16)


def test_memory_grows_with_steps_times_pair_dim_not_segment_length():
    replay = Replay(18, 6, 100_000)
    per_step = replay.nbytes() / 100_000
    assert per_step == (2 * 18 + 6 + 1) * 4 + 1 + 8  # obs, next_obs, action, reward, flag, episode end
    assert replay.nbytes() < 50e6


def test_state_arrays_round_trip():
    rng = np.random.default_rng(4)
    a = Replay(3, 2, 100)
    fill(a, [70, 60], rng)
    b = Replay(3, 2, 100)
    b.load_state_arrays(a.state_arrays())
    starts = np.arange(a.oldest, a.closed)
    for x, y in zip(a.segments(starts, 16, 0.99), b.segments(starts, 16, 0.99)):
        np.testing.assert_array_equal(x, y)
