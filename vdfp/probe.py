"""The value probe: along one episode of a policy, the critic's estimate against Monte Carlo returns.

For VD-DDPG, Q~_t = U(Dec(eps, s_t, a_t)) for K draws of eps clipped at c (mean and 10th/90th percentiles),
against G^L_t, the truncated discounted return of the delivered rewards that U is trained on; for DDPG, Q(s_t,a_t)
against the full discounted return G_t. The episode is kept, so a new c or K recomputes only the predictions.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .agents import DDPG, Agent
from .agents.vd_ddpg import clipped_noise
from .checkpoint import load_agent
from .config import TrainConfig
from .envs import make_env, to_env_action


@dataclass
class Episode:
    """One deterministic episode: per step t the observation, action (normalised) and rewards, and the MuJoCo
    state before each step and after the last (``qpos``/``qvel`` have ``length + 1`` rows)."""

    seed: int
    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray  # original reward
    delivered: np.ndarray  # what the agent received under the run's delay
    qpos: np.ndarray
    qvel: np.ndarray
    terminated: bool

    @property
    def length(self) -> int:
        return len(self.rewards)

    @property
    def return_(self) -> float:
        return float(self.rewards.sum())


def run_episode(agent: Agent, config: TrainConfig, seed: int) -> Episode:
    """One episode of the deterministic policy under the run's reward setting."""
    env = make_env(config.env, config.delay_mode, config.delay, config.time_feature, seed=None)
    obs, _ = env.reset(seed=seed)
    data = env.unwrapped.data
    low, high = env.action_space.low, env.action_space.high
    rows: dict[str, list] = {k: [] for k in ("obs", "actions", "rewards", "delivered", "qpos", "qvel")}
    terminated = False
    while True:
        action = agent.act(obs)
        rows["obs"].append(obs)
        rows["actions"].append(action)
        rows["qpos"].append(data.qpos.copy())
        rows["qvel"].append(data.qvel.copy())
        obs, delivered, terminated, truncated, info = env.step(to_env_action(action, low, high))
        rows["rewards"].append(info["original_reward"])
        rows["delivered"].append(delivered)
        if terminated or truncated:
            break
    rows["qpos"].append(data.qpos.copy())
    rows["qvel"].append(data.qvel.copy())
    env.close()
    arrays = {k: np.asarray(v, dtype=np.float64 if k in ("qpos", "qvel") else np.float32) for k, v in rows.items()}
    return Episode(seed=seed, terminated=bool(terminated), **arrays)


def discounted_returns(rewards: np.ndarray, gamma: float, horizon: int | None = None) -> np.ndarray:
    """G_t = sum_{j < min(horizon, T-t)} gamma^j r_{t+j} for every t (``horizon=None``: to the episode end)."""
    rewards = np.asarray(rewards, np.float64)
    full = np.zeros(len(rewards) + 1)
    for t in range(len(rewards) - 1, -1, -1):
        full[t] = rewards[t] + gamma * full[t + 1]
    if horizon is None:
        return full[:-1]
    # G^L_t = G_t - gamma^L G_{t+L}, with G = 0 past the end
    shifted = np.zeros_like(full)
    shifted[: max(0, len(full) - horizon)] = full[horizon:]
    return (full - gamma**horizon * shifted)[:-1]


def summary(prediction: np.ndarray, target: np.ndarray) -> dict[str, float | None]:
    error = prediction - target
    corr = None
    if len(target) > 1 and prediction.std() > 0 and target.std() > 0:
        corr = float(np.corrcoef(prediction, target)[0, 1])
    return {"rmse": float(np.sqrt(np.mean(error**2))), "bias": float(np.mean(error)), "corr": corr}


class ValueProbe:
    """A loaded agent and its episodes (cached by seed)."""

    def __init__(self, agent: Agent, config: TrainConfig, step: int, max_cached: int = 4):
        self.agent, self.config, self.step = agent, config.resolved(), step
        self._episodes: OrderedDict[int, Episode] = OrderedDict()
        self._max_cached = max_cached

    @classmethod
    def from_checkpoint(cls, ckpt_dir: Path | str) -> ValueProbe:
        agent, config, meta = load_agent(ckpt_dir)
        return cls(agent, config, int(meta["step"]))

    def episode(self, seed: int = 0) -> Episode:
        if seed in self._episodes:
            self._episodes.move_to_end(seed)
            return self._episodes[seed]
        episode = run_episode(self.agent, self.config, seed)
        self._episodes[seed] = episode
        while len(self._episodes) > self._max_cached:
            self._episodes.popitem(last=False)
        return episode

    @torch.no_grad()
    def predictions(self, episode: Episode, clip: float | None, samples: int, noise_seed: int = 0) -> np.ndarray:
        """[K, T] predicted returns U(Dec(eps_k, s_t, a_t)); ``clip == 0`` gives one deterministic row.

        The same K draws are used at every t (common random numbers): each t still sees K independent draws of
        Clip(N(0, I), -c, c), and the band moves coherently along the episode when c changes."""
        agent = self.agent
        conditions = torch.from_numpy(np.concatenate([episode.obs, episode.actions], axis=1))
        if clip == 0:
            samples = 1
        generator = torch.Generator().manual_seed(noise_seed)
        eps = clipped_noise((samples, agent.config.z_dim), clip, generator)
        return agent.predict_return_samples(conditions, eps).numpy()

    def evaluate(self, episode: Episode, clip: float | None = 0.2, samples: int = 32,
                 noise_seed: int = 0) -> dict[str, Any]:
        """The arrays and summary that the dashboard's decomposition view draws (DESIGN section 2)."""
        c = self.config
        mc_truncated = discounted_returns(episode.delivered, c.gamma, c.max_length)
        mc_full = discounted_returns(episode.delivered, c.gamma)
        out: dict[str, Any] = {
            "algo": c.algo, "env": c.env, "step": self.step, "seed": episode.seed, "length": episode.length,
            "return": episode.return_, "t": list(range(episode.length)),
            "reward": episode.rewards.tolist(), "delivered_reward": episode.delivered.tolist(),
            "mc_truncated": mc_truncated.tolist(), "mc_full": mc_full.tolist(),
        }
        if isinstance(self.agent, DDPG):
            q = self.agent.q_value(torch.from_numpy(episode.obs), torch.from_numpy(episode.actions)).numpy()
            out.update(clip=None, samples=1, q=q.tolist(), summary={**summary(q, mc_full), "target": "mc_full"})
            return out
        pred = self.predictions(episode, clip, samples, noise_seed)
        mean = pred.mean(axis=0)
        p10, p90 = np.percentile(pred, [10, 90], axis=0)
        out.update(clip=clip, samples=pred.shape[0],
                   predicted={"mean": mean.tolist(), "p10": p10.tolist(), "p90": p90.tolist()},
                   summary={**summary(mean, mc_truncated), "target": "mc_truncated"})
        return out
