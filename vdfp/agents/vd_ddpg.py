"""VD-DDPG: DDPG whose critic is decomposed as Q(s,a) = U(P(s,a)) (Algorithm 1 of the appendix).

Where each equation lives:
- Eq. 10, the return loss, trains f_CNN and U: :meth:`VDDDPG.update_return_model`.
- Eq. 11, the beta-VAE loss, trains the encoder and the decoder: :meth:`VDDDPG.update_vae`.
- Eq. 12, the prediction with clipped generative noise, and U on top of it: :meth:`VDDDPG.predict_return`.
- Eq. 7, the value-decomposed policy gradient, moves the actor only: :meth:`VDDDPG.update_actor`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.nn import functional as F

from ..config import TrainConfig
from ..networks import Actor, ConditionalVAE, ReturnModel, TrajectoryRepresentation
from ..replay import Replay
from .meter import LossMeter

TRAINING_NOISE_CLIP = 2.0  # the reparameterisation noise while training the VAE (official code)


def clipped_noise(shape: tuple[int, ...], clip: float | None, generator: torch.Generator | None = None):
    """eps ~ Clip(N(0, I), -c, c); ``clip=None`` leaves it unclipped, ``clip=0`` gives the mean (zeros)."""
    eps = torch.randn(shape, generator=generator)
    return eps if clip is None else eps.clamp_(-clip, clip)


def adam(params, lr: float) -> torch.optim.Adam:
    return torch.optim.Adam(params, lr=lr, fused=True)


def ascend_actor(objective: torch.Tensor, actor: torch.nn.Module, optim: torch.optim.Optimizer) -> None:
    """One Adam step of the actor up ``objective``. Only the actor's parameters are inputs of the backward pass,
    so no weight gradient of the critic's networks is computed (they would be discarded anyway)."""
    params = list(actor.parameters())
    for param, grad in zip(params, torch.autograd.grad(-objective, params)):
        param.grad = grad
    optim.step()


@dataclass
class _TargetBatches:
    """Representations m = f(tau) for the coming VAE batches, computed in one pass after a return update."""

    conditions: torch.Tensor  # [n, B, D]
    targets: torch.Tensor  # [n, B, m_dim]
    starts: np.ndarray  # [n, B] absolute replay indices, to notice overwritten steps
    closed: int  # replay.closed when computed: a newly finished episode changes the distribution
    used: int = 0


class VDDDPG:
    """The actor, f_CNN with U, and the conditional VAE, with their three Adam optimisers."""

    algo = "vd-ddpg"

    def __init__(self, obs_dim: int, action_dim: int, config: TrainConfig):
        c = config.resolved()
        self.config = c
        self.obs_dim, self.action_dim = obs_dim, action_dim
        pair_dim = obs_dim + action_dim
        self.actor = Actor(obs_dim, action_dim)
        self.representation = TrajectoryRepresentation(pair_dim, c.max_length, c.m_dim, c.dropout)
        self.return_model = ReturnModel(c.m_dim, c.return_model)
        self.vae = ConditionalVAE(pair_dim, c.m_dim, c.z_dim)
        self.actor_optim = adam(self.actor.parameters(), c.lr_actor)
        self.return_optim = adam([*self.representation.parameters(), *self.return_model.parameters()], c.lr_return)
        self.vae_optim = adam(self.vae.parameters(), c.lr_vae)
        self.beta = c.beta
        self.clip = c.clip
        self._targets: _TargetBatches | None = None
        self.losses = LossMeter()

    # ---- what a checkpoint holds ----
    def networks(self) -> dict[str, torch.nn.Module]:
        return {"actor": self.actor, "representation": self.representation,
                "return_model": self.return_model, "vae": self.vae}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.actor_optim, "return_model": self.return_optim, "vae": self.vae_optim}

    # ---- acting ----
    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.actor(torch.as_tensor(obs, dtype=torch.float32)[None])[0].numpy()

    # ---- the schedule (appendix, "Training setup") ----
    def phase(self, step: int) -> str:
        c = self.config
        if step < c.collect_steps:
            return "collect"
        return "pretrain" if step < c.collect_steps + c.pretrain_steps else "train"

    def update(self, replay: Replay, step: int, rng: np.random.Generator) -> None:
        """One environment step's worth of updates; ``step`` counts the steps taken before this one."""
        phase = self.phase(step)
        if phase == "collect" or replay.finished_steps() == 0:
            return
        since = step - self.config.collect_steps
        every = self.config.return_every_pretrain if phase == "pretrain" else self.config.return_every
        if since % every == 0 or self._targets is None:
            self.update_return_model(replay, rng)
            self._prepare_targets(replay, rng, every - since % every)
        conditions, targets = self._next_targets(replay, rng, every - since % every)
        self.update_vae(conditions, targets)
        if phase == "train":
            starts = replay.sample_segment_starts(rng, self.config.batch_size, self.config.min_segment_length)
            self.update_actor(torch.from_numpy(replay.obs[starts % replay.capacity]))

    # ---- Eq. 10 ----
    def update_return_model(self, replay: Replay, rng: np.random.Generator) -> float:
        """L_Ret(omega) = E[(U(f(tau_{t:t+L})) - sum_j gamma^j r_{t+j})^2]; moves f_CNN and U."""
        c = self.config
        starts = replay.sample_segment_starts(rng, c.batch_size, c.min_segment_length)
        segments, _, returns = replay.segments(starts, c.max_length, c.gamma)
        self.representation.train()
        prediction = self.return_model(self.representation(torch.from_numpy(segments)))
        loss = F.mse_loss(prediction, torch.from_numpy(returns))
        self.return_optim.zero_grad(set_to_none=True)
        loss.backward()
        self.return_optim.step()
        return self.losses.add(return_loss=loss.item())["return_loss"]

    @torch.no_grad()
    def represent(self, segments: torch.Tensor) -> torch.Tensor:
        """m = f_CNN(tau) as a fixed target (dropout off)."""
        self.representation.eval()
        return self.representation(segments)

    def _prepare_targets(self, replay: Replay, rng: np.random.Generator, count: int) -> None:
        # f_CNN is fixed until the next return-model update, so the targets of the next `count` VAE batches
        # can be computed in one pass; the draw is the same as one batch a step while the replay's finished
        # episodes stay the same (checked in _next_targets).
        c = self.config
        starts = replay.sample_segment_starts(rng, count * c.batch_size, c.min_segment_length)
        segments, conditions, _ = replay.segments(starts, c.max_length, c.gamma)
        targets = self.represent(torch.from_numpy(segments))
        self._targets = _TargetBatches(
            torch.from_numpy(conditions).view(count, c.batch_size, -1), targets.view(count, c.batch_size, -1),
            starts.reshape(count, c.batch_size), replay.closed)

    def _next_targets(self, replay: Replay, rng: np.random.Generator, remaining: int):
        t = self._targets
        if (t is None or t.used >= len(t.starts) or t.closed != replay.closed
                or t.starts[t.used].min() < replay.oldest):
            self._prepare_targets(replay, rng, remaining)
            t = self._targets
        t.used += 1
        return t.conditions[t.used - 1], t.targets[t.used - 1]

    # ---- Eq. 11 ----
    def update_vae(self, conditions: torch.Tensor, targets: torch.Tensor) -> tuple[float, float]:
        """L_VAE = ||m - m~||^2 (mean over the batch and dims) + beta * KL(N(mu, sigma) || N(0, I)).

        ``targets`` m come from f_CNN and are constants here: only the encoder and decoder move.
        """
        mean, log_std = self.vae.encoder(conditions, targets)
        std = log_std.exp()
        z = mean + std * clipped_noise(mean.shape, TRAINING_NOISE_CLIP)
        reconstruction = self.vae.decoder(conditions, z)
        recon = F.mse_loss(reconstruction, targets)
        kl = -0.5 * (1 + 2 * log_std - mean.square() - std.square()).sum(dim=1).mean()
        loss = recon + self.beta * kl
        self.vae_optim.zero_grad(set_to_none=True)
        loss.backward()
        self.vae_optim.step()
        added = self.losses.add(vae_recon=recon.item(), vae_kl=kl.item(), vae_loss=loss.item())
        return added["vae_recon"], added["vae_kl"]

    # ---- Eq. 12 ----
    def predict_return(self, conditions: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """Q~(s, a) = U(P(s, a, eps)) with m~ = Dec(eps, s, a) and eps clipped by the caller."""
        return self.return_model(self.vae.decoder(conditions, eps))

    @torch.no_grad()
    def predict_return_samples(self, conditions: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """U(P(s_t, a_t, eps_k)) for conditions [T, D] and noise [K, z] (the same K draws at every t) or [K, T, z]
        -> [K, T]. Equal to :meth:`predict_return` row by row, computed faster: the condition stream once per t,
        the latent stream once per draw, and for a linear U the decoder's last layer folded into U (both are
        linear: ``w_U (W h + b) + b_U = (w_U W) h + (w_U b + b_U)``)."""
        decoder, u = self.vae.decoder, self.return_model
        gate = torch.sigmoid(decoder.gate.condition(conditions))  # [T, 200]
        latent = F.relu(decoder.gate.main(eps))  # [K, 200] or [K, T, 200]
        if latent.dim() == 2:
            latent = latent[:, None, :]
        hidden = F.relu(decoder.fc(gate * latent), inplace=True)  # [K, T, 400]
        if u.hidden is None:
            weight = u.out.weight @ decoder.out.weight  # [1, 400]
            bias = u.out.weight @ decoder.out.bias + u.out.bias
            return (hidden @ weight.T).squeeze(-1) + bias
        return u(decoder.out(hidden))

    # ---- Eq. 7 ----
    def update_actor(self, obs: torch.Tensor) -> float:
        """Ascend U(Dec(eps, s, pi(s))): the gradient flows through U and the decoder into the actor only."""
        action = self.actor(obs)
        eps = clipped_noise((obs.shape[0], self.config.z_dim), self.clip)
        objective = self.predict_return(torch.cat([obs, action], dim=1), eps).mean()
        ascend_actor(objective, self.actor, self.actor_optim)
        return self.losses.add(actor_objective=objective.item())["actor_objective"]
