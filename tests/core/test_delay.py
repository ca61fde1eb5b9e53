"""The reward-delay wrapper (DESIGN section 2) on real MuJoCo episodes, for termination and for truncation."""

import gymnasium as gym
import numpy as np
import pytest

from vdfp.envs import ENVS, RewardDelay, check_env_id, make_env


def run_episode(env, seed=0, max_steps=None, actions_seed=0):
    rng = np.random.default_rng(actions_seed)
    env.reset(seed=seed)
    original, delivered = [], []
    while True:
        _, r, terminated, truncated, info = env.step(rng.uniform(env.action_space.low, env.action_space.high))
        original.append(info["original_reward"])
        delivered.append(r)
        if terminated or truncated:
            return np.array(original), np.array(delivered), terminated, truncated


def delayed(env_id, mode, d, max_episode_steps=None):
    env = gym.make(env_id, max_episode_steps=max_episode_steps)
    return RewardDelay(env, mode, d)


@pytest.mark.parametrize("mode", ["sparse", "shift"])
@pytest.mark.parametrize("d", [1, 7, 32])
def test_delay_preserves_episode_sum_on_truncation(mode, d):
    original, delivered, terminated, truncated = run_episode(delayed("HalfCheetah-v5", mode, d, 100))
    assert truncated and not terminated and len(original) == 100
    assert delivered.sum() == pytest.approx(original.sum(), rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("mode", ["sparse", "shift"])
def test_delay_preserves_episode_sum_on_termination(mode):
    # Hopper with random actions falls within a few dozen steps: a terminated (not truncated) episode.
    original, delivered, terminated, truncated = run_episode(delayed("Hopper-v5", mode, 16))
    assert terminated and not truncated
    assert delivered.sum() == pytest.approx(original.sum(), rel=1e-9, abs=1e-9)
    assert delivered[-1] != 0.0  # the last step pays what is undelivered


def test_sparse_delay_pays_every_d_steps_and_at_the_end():
    d = 8
    original, delivered, _, _ = run_episode(delayed("HalfCheetah-v5", "sparse", d, 100))
    for t in range(100):
        if (t + 1) % d == 0:
            assert delivered[t] == pytest.approx(original[t + 1 - d: t + 1].sum())
        elif t == 99:
            assert delivered[t] == pytest.approx(original[96:100].sum())
        else:
            assert delivered[t] == 0.0


def test_shift_delay_moves_each_reward_by_d():
    d = 5
    original, delivered, _, _ = run_episode(delayed("HalfCheetah-v5", "shift", d, 50))
    assert np.all(delivered[:d] == 0.0)
    np.testing.assert_allclose(delivered[d:49], original[: 49 - d])
    assert delivered[49] == pytest.approx(original[49 - d:].sum())


@pytest.mark.parametrize("mode", ["none", "sparse", "shift"])
def test_zero_delay_or_none_mode_delivers_at_once(mode):
    original, delivered, _, _ = run_episode(delayed("HalfCheetah-v5", mode, 0 if mode != "none" else 4, 30))
    np.testing.assert_array_equal(original, delivered)


def test_delay_rejects_bad_values():
    env = gym.make("HalfCheetah-v5")
    with pytest.raises(ValueError, match="delay_mode"):
        RewardDelay(env, "later", 3)
    with pytest.raises(ValueError, match="delay"):
        RewardDelay(env, "sparse", -1)


def test_make_env_sees_truncation_and_adds_time_feature():
    env = make_env("HalfCheetah-v5", "sparse", 32, time_feature=True, seed=0)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (18,) and obs[-1] == 0.0
    obs, *_ = env.step(np.zeros(6))
    assert obs[-1] == pytest.approx(0.001)
    original, delivered, _, truncated = run_episode(env)
    assert truncated and len(original) == 1000
    assert delivered.sum() == pytest.approx(original.sum())


@pytest.mark.parametrize("env_id", list(ENVS))
def test_allow_list_dims_match_the_real_envs(env_id):
    env = gym.make(env_id)
    spec = ENVS[env_id]
    assert env.observation_space.shape == (spec.obs_dim,)
    assert env.action_space.shape == (spec.action_dim,)
    assert env.spec.max_episode_steps == spec.max_episode_steps


@pytest.mark.parametrize(
    "bad", ["CartPole-v1", "gymnasium.envs.mujoco:HalfCheetahEnv", "os:system", "", "halfcheetah-v5"])
def test_only_allow_listed_ids_reach_gymnasium(bad):
    with pytest.raises(ValueError, match="unknown env"):
        check_env_id(bad)
    with pytest.raises(ValueError, match="unknown env"):
        make_env(bad)
