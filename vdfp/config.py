"""The one typed training configuration, shared by the CLI, the run folder and the HTTP API.

Every hyperparameter has its paper default and a help string. Fields left as ``None`` take the algorithm's
default (the paper's VD-DDPG and DDPG differ in learning rate and in steps before updates) and are filled in by
:meth:`TrainConfig.resolved`, which is what a run folder's ``config.json`` holds.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from .envs import ENVS, check_env_id

Algo = Literal["vd-ddpg", "ddpg"]
ALGOS: tuple[str, ...] = ("vd-ddpg", "ddpg")

AGGREGATED_LENGTH = 64  # f_CNN sees 64 rows; longer segments are aggregated k = L / 64 pairs at a time

# The paper's per-algorithm defaults (appendix, Table 4 and "Training setup").
ALGO_DEFAULTS: dict[str, dict[str, Any]] = {
    "vd-ddpg": {"collect_steps": 5000, "lr_actor": 2.5e-4},
    "ddpg": {"collect_steps": 10000, "lr_actor": 1e-4},
}


class TrainConfig(BaseModel):
    """A training run. Names are the CLI flags with underscores."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    algo: Algo = Field("vd-ddpg", description="algorithm: vd-ddpg (decomposed critic) or ddpg")
    env: str = Field("HalfCheetah-v5", description="allow-listed gymnasium MuJoCo task id")
    steps: int = Field(1_000_000, gt=0, le=10_000_000, description="total environment steps")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="seed of the env, the networks and the noise")
    delay_mode: Literal["none", "sparse", "shift"] = Field(
        "none", description="reward delay: none, sparse (setting 1) or shift (setting 2)")
    delay: int = Field(0, ge=0, le=1000, description="reward delay d in steps (0: no delay)")
    time_feature: bool = Field(True, description="append t/1000 to the observation (official code)")

    # VD-DDPG
    beta: float = Field(1000.0, gt=0, le=1e6, description="KL weight beta of the conditional VAE (Eq. 11)")
    clip: float | None = Field(0.2, ge=0, le=100, description="clip c of the generative noise (Eq. 12); null: no clip")
    max_length: int | None = Field(
        None, gt=0, le=1024, description="segment length L (null: 64 for HalfCheetah, else 256)")
    collect_steps: int | None = Field(
        None, ge=0, description="steps before any update (null: 5000 for vd-ddpg, 10000 for ddpg)")
    pretrain_steps: int = Field(15000, ge=0, description="vd-ddpg steps after collection with the actor frozen")
    return_every_pretrain: int = Field(10, gt=0, description="return-model update interval while pre-training")
    return_every: int = Field(50, gt=0, description="return-model update interval after pre-training")
    z_dim: int = Field(50, gt=0, le=1024, description="latent dim of the conditional VAE")
    m_dim: int = Field(100, gt=0, le=1024, description="trajectory representation dim")
    dropout: float = Field(0.0, ge=0, lt=1, description="dropout in f_CNN (paper 0.2; a no-op in official code)")
    return_model: Literal["linear", "leaky-relu"] = Field("linear", description="U: linear or leaky-ReLU layer")
    min_segment_length: int = Field(
        0, ge=0, description="skip segment starts in an episode's last N steps (official: 16 for HalfCheetah)")
    lr_vae: float = Field(1e-3, gt=0, le=1, description="learning rate of the conditional VAE")
    lr_return: float = Field(5e-4, gt=0, le=1, description="learning rate of the representation and return model")

    # Shared
    lr_actor: float | None = Field(
        None, gt=0, le=1, description="actor learning rate (null: 2.5e-4 vd-ddpg, 1e-4 ddpg)")
    lr_critic: float = Field(1e-3, gt=0, le=1, description="DDPG critic learning rate")
    tau: float = Field(1e-3, gt=0, le=1, description="DDPG target update rate")
    gamma: float = Field(0.99, gt=0, le=1, description="discount factor")
    batch_size: int = Field(64, gt=0, le=4096, description="mini-batch size")
    buffer_size: int = Field(100_000, gt=0, le=2_000_000, description="replay capacity in steps")
    exploration_noise: float = Field(0.1, ge=0, le=10, description="std of the Gaussian exploration noise")

    # Bookkeeping
    eval_every: int = Field(5000, ge=0, description="deterministic evaluation interval in steps (0: never)")
    eval_episodes: int = Field(5, gt=0, le=100, description="episodes per evaluation")
    checkpoint_every: int = Field(25000, ge=0, description="checkpoint interval in steps (0: only at the end)")
    log_every: int = Field(1000, gt=0, description="interval of train-metric records in steps")
    probe_every: int = Field(0, ge=0, description="value-probe record interval in steps (0: at checkpoints)")
    probe_samples: int = Field(32, gt=0, le=1024, description="latent draws K of the value probe")
    threads: int = Field(1, gt=0, le=64, description="torch threads (one per job shares the cores)")

    @field_validator("env")
    @classmethod
    def _allow_listed(cls, v: str) -> str:
        check_env_id(v)
        return v

    @field_validator("beta", "clip", "lr_vae", "lr_return", "lr_actor", "lr_critic", "tau", "gamma", "dropout")
    @classmethod
    def _finite(cls, v: float | None) -> float | None:
        if v is not None and not math.isfinite(v):
            raise ValueError("must be a finite number")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> TrainConfig:
        length = self.max_length
        if length is not None and length > AGGREGATED_LENGTH and length % AGGREGATED_LENGTH:
            raise ValueError(f"max_length above {AGGREGATED_LENGTH} must be a multiple of {AGGREGATED_LENGTH}")
        return self

    def resolved(self) -> TrainConfig:
        """A copy with every algorithm- and env-dependent default filled in."""
        fill: dict[str, Any] = {}
        for key, value in ALGO_DEFAULTS[self.algo].items():
            if getattr(self, key) is None:
                fill[key] = value
        if self.max_length is None:
            fill["max_length"] = ENVS[self.env].default_max_length
        return self.model_copy(update=fill)


def config_schema() -> dict[str, Any]:
    """Defaults, bounds and help of every field (what ``GET /api/algorithms`` serves to the form)."""
    schema = TrainConfig.model_json_schema()
    return {
        "algorithms": list(ALGOS),
        "algorithm_defaults": ALGO_DEFAULTS,
        "fields": schema["properties"],
        "defaults": TrainConfig().model_dump(),
    }
