"""Environments: an allow-list of gymnasium MuJoCo tasks, the paper's two reward-delay settings, a time feature.

Only ids in :data:`ENVS` ever reach ``gymnasium.make``: an id such as ``"module:Class"`` would make gymnasium
import arbitrary code.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np

DelayMode = Literal["none", "sparse", "shift"]
DELAY_MODES: tuple[str, ...] = ("none", "sparse", "shift")


@dataclass(frozen=True)
class EnvSpec:
    """What the dashboard and the configuration need to know of an allow-listed task."""

    id: str
    obs_dim: int
    action_dim: int
    max_episode_steps: int
    default_max_length: int  # the paper's segment length L for this task


# Dims are those of gymnasium 1.x's v5 tasks; tests check them against the real environments.
ENVS: dict[str, EnvSpec] = {
    spec.id: spec
    for spec in (
        EnvSpec("HalfCheetah-v5", 17, 6, 1000, 64),
        EnvSpec("Walker2d-v5", 17, 6, 1000, 256),
        EnvSpec("Hopper-v5", 11, 3, 1000, 256),
        EnvSpec("InvertedDoublePendulum-v5", 9, 1, 1000, 256),
        EnvSpec("InvertedPendulum-v5", 4, 1, 1000, 256),
        EnvSpec("Ant-v5", 105, 8, 1000, 256),
    )
}


class UnknownEnvError(ValueError):
    pass


def check_env_id(env_id: str) -> EnvSpec:
    """The allow-list entry for ``env_id``, or :class:`UnknownEnvError` naming the allowed ids."""
    spec = ENVS.get(env_id) if isinstance(env_id, str) else None
    if spec is None:
        raise UnknownEnvError(f"unknown env {env_id!r}; allowed: {', '.join(ENVS)}")
    return spec


class RewardDelay(gym.Wrapper):
    """The paper's delayed-reward settings (Section 5.2), applied outside the time limit.

    ``sparse`` (setting 1): the rewards accumulated since the last delivery are paid when ``(t+1) % d == 0``
    and at the episode's last step (terminated or truncated); 0 otherwise.
    ``shift`` (setting 2): ``r'_t = r_{t-d}`` (0 for ``t < d``); the last step also pays every reward not yet
    delivered. ``d = 0`` or mode ``none`` delivers each reward at once. In every mode the delivered rewards of an
    episode sum to its original rewards; the original reward is in ``info["original_reward"]``.
    """

    def __init__(self, env: gym.Env, mode: str = "none", delay: int = 0):
        super().__init__(env)
        if mode not in DELAY_MODES:
            raise ValueError(f"delay_mode must be one of {DELAY_MODES}, got {mode!r}")
        if int(delay) != delay or delay < 0:
            raise ValueError(f"delay must be a non-negative integer, got {delay!r}")
        self.mode = mode if delay > 0 else "none"
        self.delay = int(delay)
        self._t = 0
        self._pending: list[float] = []  # rewards not yet delivered, oldest first

    def reset(self, **kwargs: Any):
        self._t = 0
        self._pending = []
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        reward = float(reward)
        info = dict(info)
        info["original_reward"] = reward
        self._pending.append(reward)
        last = terminated or truncated
        if self.mode == "none":
            delivered = self._pending.pop()
        elif self.mode == "sparse":
            if (self._t + 1) % self.delay == 0 or last:
                delivered = float(sum(self._pending))
                self._pending = []
            else:
                delivered = 0.0
        else:  # shift: the reward of step t - d is paid now; the last step pays the rest
            if last:
                delivered = float(sum(self._pending))
                self._pending = []
            elif len(self._pending) > self.delay:
                delivered = self._pending.pop(0)
            else:
                delivered = 0.0
        self._t += 1
        return obs, delivered, terminated, truncated, info


class TimeFeature(gym.ObservationWrapper):
    """Appends ``t / 1000`` to the observation, as the official code does for both VD-DDPG and DDPG."""

    def __init__(self, env: gym.Env, scale: float = 1000.0):
        super().__init__(env)
        low = np.append(env.observation_space.low, 0.0).astype(np.float32)
        high = np.append(env.observation_space.high, np.inf).astype(np.float32)
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.scale = scale
        self._t = 0

    def reset(self, **kwargs: Any):
        self._t = 0
        return super().reset(**kwargs)

    def step(self, action):
        self._t += 1
        return super().step(action)

    def observation(self, observation):
        return np.append(observation, self._t / self.scale).astype(np.float32)


def make_env(
    env_id: str,
    delay_mode: str = "none",
    delay: int = 0,
    time_feature: bool = True,
    seed: int | None = None,
) -> gym.Env:
    """An allow-listed task with the time limit inside the reward delay (so the delay sees truncation)."""
    check_env_id(env_id)
    env = gym.make(env_id)
    env = RewardDelay(env, delay_mode, delay)
    if time_feature:
        env = TimeFeature(env)
    if seed is not None:
        env.reset(seed=seed)
        env.action_space.seed(seed)
    return env


def env_dims(env_id: str, time_feature: bool = True) -> tuple[int, int]:
    """(observation dim as the agent sees it, action dim)."""
    spec = check_env_id(env_id)
    return spec.obs_dim + (1 if time_feature else 0), spec.action_dim


def to_env_action(action: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Map a normalised action in [-1, 1] (the actor's tanh range) to the env's bounds."""
    return low + (action + 1.0) * 0.5 * (high - low)
