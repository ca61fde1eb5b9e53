"""Replay that stores each step once and cuts trajectory segments out of it as index windows.

The official code stored every zero-padded segment (L x D floats per step, ~2.5 GB for 100k steps at L=256);
here a step costs ``2 * obs_dim + action_dim + 3`` numbers, and a segment ``tau_{t:t+L}`` is gathered at sampling
time with its truncated discounted return ``sum_{j < min(L, T-t)} gamma^j r_{t+j}`` computed in one vectorised
pass. Segments of an episode become sampleable when the episode ends (Algorithm 1 stores experiences after each
episode); single transitions (for DDPG) at once.
"""

from __future__ import annotations

import numpy as np


class Replay:
    """A ring buffer of ``capacity`` steps with absolute step indices ``0, 1, 2, ...``."""

    def __init__(self, obs_dim: int, action_dim: int, capacity: int):
        self.obs_dim, self.action_dim, self.capacity = obs_dim, action_dim, capacity
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.action = np.zeros((capacity, action_dim), np.float32)
        self.reward = np.zeros(capacity, np.float32)  # the delivered reward r'
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.terminated = np.zeros(capacity, np.bool_)
        self.episode_end = np.zeros(capacity, np.int64)  # absolute index one past the episode's last step
        self.size_total = 0  # steps ever added
        self.closed = 0  # steps before this absolute index belong to finished episodes
        self._episode_start = 0

    def __len__(self) -> int:
        return min(self.size_total, self.capacity)

    @property
    def oldest(self) -> int:
        return max(0, self.size_total - self.capacity)

    def add(self, obs, action, reward: float, next_obs, terminated: bool, episode_over: bool) -> None:
        i = self.size_total % self.capacity
        self.obs[i] = obs
        self.action[i] = action
        self.reward[i] = reward
        self.next_obs[i] = next_obs
        self.terminated[i] = terminated
        self.size_total += 1
        if episode_over:
            self.close_episode()

    def close_episode(self) -> None:
        """Mark the steps since the last episode end as one finished episode (their segments become sampleable)."""
        start, end = max(self._episode_start, self.oldest), self.size_total
        idx = np.arange(start, end) % self.capacity
        self.episode_end[idx] = end
        self.closed = end
        self._episode_start = end

    def finished_steps(self) -> int:
        """How many steps of finished episodes are in the buffer (the possible segment starts)."""
        return max(0, self.closed - self.oldest)

    def sample_segment_starts(self, rng: np.random.Generator, batch: int, min_length: int = 0) -> np.ndarray:
        """Absolute start indices, uniform over the finished episodes' steps not in their last ``min_length``."""
        low, high = self.oldest, self.closed
        if high <= low:
            raise ValueError("no finished episode in the replay yet")
        if min_length <= 0:
            return rng.integers(low, high, size=batch)
        chosen = np.empty(0, np.int64)
        for _ in range(100):  # rejection sampling keeps the draw uniform over the allowed starts
            starts = rng.integers(low, high, size=2 * batch)
            keep = starts[self.episode_end[starts % self.capacity] - starts > min_length]
            chosen = np.concatenate([chosen, keep])
            if chosen.size >= batch:
                return chosen[:batch]
        raise ValueError(f"no segment start with more than {min_length} steps left in its episode")

    def segments(self, starts: np.ndarray, length: int, gamma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For absolute ``starts``: (segments [B, L, D] zero-padded after the episode end, conditions
        (s_t, a_t) [B, D], truncated discounted returns [B])."""
        offsets = np.arange(length)
        window = starts[:, None] + offsets[None, :]  # absolute indices [B, L]
        ends = self.episode_end[starts % self.capacity]
        valid = window < ends[:, None]
        ring = np.where(valid, window, starts[:, None]) % self.capacity
        pairs = np.concatenate([self.obs[ring], self.action[ring]], axis=2)
        pairs *= valid[:, :, None]
        discounts = (gamma ** offsets).astype(np.float32)
        returns = (self.reward[ring] * valid) @ discounts
        return pairs, pairs[:, 0, :].copy(), returns.astype(np.float32)

    def sample_transitions(self, rng: np.random.Generator, batch: int):
        """(obs, action, reward, next_obs, terminated) for DDPG, uniform over every stored step."""
        idx = rng.integers(self.oldest, self.size_total, size=batch) % self.capacity
        return self.obs[idx], self.action[idx], self.reward[idx], self.next_obs[idx], self.terminated[idx]

    # ---- persistence (plain arrays, so a checkpoint stores them as safetensors) ----
    def state_arrays(self) -> dict[str, np.ndarray]:
        n = len(self)
        return {
            "obs": self.obs[:n], "action": self.action[:n], "reward": self.reward[:n],
            "next_obs": self.next_obs[:n], "terminated": self.terminated[:n].astype(np.uint8),
            "episode_end": self.episode_end[:n],
            "counters": np.array([self.size_total, self.closed, self._episode_start], np.int64),
        }

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        size_total, closed, episode_start = (int(x) for x in arrays["counters"])
        n = arrays["obs"].shape[0]
        if n != min(size_total, self.capacity) or arrays["obs"].shape[1] != self.obs_dim:
            raise ValueError("replay arrays do not match this buffer")
        self.obs[:n] = arrays["obs"]
        self.action[:n] = arrays["action"]
        self.reward[:n] = arrays["reward"]
        self.next_obs[:n] = arrays["next_obs"]
        self.terminated[:n] = arrays["terminated"].astype(np.bool_)
        self.episode_end[:n] = arrays["episode_end"]
        self.size_total, self.closed, self._episode_start = size_total, closed, episode_start

    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.obs, self.action, self.reward, self.next_obs, self.terminated,
                                      self.episode_end))
