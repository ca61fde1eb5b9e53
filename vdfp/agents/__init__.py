"""The two agents: VD-DDPG (decomposed critic U(P(s,a))) and the DDPG baseline."""

from __future__ import annotations

from ..config import TrainConfig
from .ddpg import DDPG
from .vd_ddpg import VDDDPG

Agent = VDDDPG | DDPG


def make_agent(config: TrainConfig, obs_dim: int, action_dim: int) -> Agent:
    cls = {"vd-ddpg": VDDDPG, "ddpg": DDPG}[config.algo]
    return cls(obs_dim, action_dim, config)


__all__ = ["DDPG", "VDDDPG", "Agent", "make_agent"]
