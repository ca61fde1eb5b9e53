"""DDPG as in the paper's baseline (the official repository's): actor 200-100, critic s->200, [h,a]->100->1,
target networks with soft updates (tau = 1e-3), one update per step after the collection steps.

Time-limit truncation is not terminal: the TD target bootstraps unless the episode terminated.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch.nn import functional as F

from ..config import TrainConfig
from ..networks import Actor, Critic
from ..replay import Replay
from .meter import LossMeter
from .vd_ddpg import adam, ascend_actor


class DDPG:
    algo = "ddpg"

    def __init__(self, obs_dim: int, action_dim: int, config: TrainConfig):
        c = config.resolved()
        self.config = c
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.actor = Actor(obs_dim, action_dim)
        self.critic = Critic(obs_dim, action_dim)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_optim = adam(self.actor.parameters(), c.lr_actor)
        self.critic_optim = adam(self.critic.parameters(), c.lr_critic)
        self.losses = LossMeter()
        # PATCH of beta or clip is meaningless for DDPG but harmless; kept so both agents take the same control.
        self.beta, self.clip = c.beta, c.clip

    def networks(self) -> dict[str, torch.nn.Module]:
        return {"actor": self.actor, "critic": self.critic,
                "actor_target": self.actor_target, "critic_target": self.critic_target}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.actor_optim, "critic": self.critic_optim}

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.actor(torch.as_tensor(obs, dtype=torch.float32)[None])[0].numpy()

    def phase(self, step: int) -> str:
        return "collect" if step < self.config.collect_steps else "train"

    def update(self, replay: Replay, step: int, rng: np.random.Generator) -> None:
        if self.phase(step) == "collect" or len(replay) == 0:
            return
        obs, action, reward, next_obs, terminated = (
            torch.from_numpy(x) for x in replay.sample_transitions(rng, self.config.batch_size))
        self.update_critic(obs, action, reward, next_obs, terminated)
        self.update_actor(obs)
        self.soft_update()

    def update_critic(self, obs, action, reward, next_obs, terminated) -> float:
        with torch.no_grad():
            next_q = self.critic_target(next_obs, self.actor_target(next_obs))
            target = reward + self.config.gamma * (~terminated).float() * next_q
        loss = F.mse_loss(self.critic(obs, action), target)
        self.critic_optim.zero_grad(set_to_none=True)
        loss.backward()
        self.critic_optim.step()
        return self.losses.add(critic_loss=loss.item())["critic_loss"]

    def update_actor(self, obs: torch.Tensor) -> float:
        """Ascend Q(s, pi(s)) (Eq. 2); only the actor's weights receive gradients."""
        objective = self.critic(obs, self.actor(obs)).mean()
        ascend_actor(objective, self.actor, self.actor_optim)
        return self.losses.add(actor_objective=objective.item())["actor_objective"]

    @torch.no_grad()
    def soft_update(self) -> None:
        tau = self.config.tau
        for net, target in ((self.actor, self.actor_target), (self.critic, self.critic_target)):
            torch._foreach_lerp_(list(target.parameters()), list(net.parameters()), tau)

    @torch.no_grad()
    def q_value(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.critic(obs, action)
