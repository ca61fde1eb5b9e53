"""The HTTP API's bodies and answers: pydantic models, the single source of the OpenAPI schema."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from vdfp.config import Algo, TrainConfig

JobStatus = Literal["queued", "running", "stopping", "stopped", "completed", "failed", "interrupted"]
JOB_ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$"
MAX_SEED = 2**31 - 1


class Progress(BaseModel):
    step: int = Field(description="environment steps done (the largest `step` of any metric record)")
    total: int = Field(description="configured steps")
    sps: float | None = Field(None, description="env steps per second at the last train record")
    eta_s: float | None = Field(None, description="seconds left at that rate (running jobs only)")


class Job(BaseModel):
    id: str
    status: JobStatus
    config: dict[str, Any] = Field(description="the resolved TrainConfig (the run folder's config.json)")
    group: str | None = Field(None, description="comparison group id, if created by POST /api/comparisons")
    read_only: bool = Field(False, description="a shipped demo run: no stop, resume, PATCH or delete")
    demo: bool = Field(False, description="one of the demo run folders under checkpoints/demo/")
    created: float = Field(description="unix seconds")
    started: float | None = Field(None, description="unix seconds of the latest start or resume")
    finished: float | None = Field(None, description="unix seconds of the latest end")
    progress: Progress
    last_metrics: dict[str, dict[str, Any]] = Field(
        default_factory=dict, description="the latest metric record of each kind")
    control: dict[str, Any] | None = Field(None, description="live changes sent with PATCH (beta, clip)")
    error: str | None = Field(None, description="why a failed job failed (exit status and log tail)")
    exit_code: int | None = None
    attempts: int = Field(0, description="worker processes started for this job (1 + resumes)")


class JobPatch(BaseModel):
    """Live changes to a running job; the worker applies them from its next update."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    beta: float | None = Field(None, gt=0, le=1e6, description="KL weight beta (Eq. 11)")
    clip: float | None = Field(None, ge=0, le=100, description="noise clip c (Eq. 12); null: no clip")


class Comparison(BaseModel):
    """One job for each (algo, seed, delay); every other setting from ``base``."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    base: TrainConfig = Field(default_factory=TrainConfig, description="the shared configuration")
    algos: list[Algo] = Field(min_length=1, max_length=2, description="algorithms to compare")
    seeds: list[Annotated[int, Field(ge=0, le=MAX_SEED)]] = Field(
        [0], min_length=1, max_length=64, description="seeds")
    delays: list[Annotated[int, Field(ge=0, le=1000)]] = Field(
        [0], min_length=1, max_length=64, description="reward delays d, each with the base's delay_mode")

    @field_validator("algos", "seeds", "delays")
    @classmethod
    def _distinct(cls, v: list[Any]) -> list[Any]:
        return _unique(v)


def _unique(values: list[Any]) -> list[Any]:
    if len(set(values)) != len(values):
        raise ValueError("entries must be distinct")
    return values


class ComparisonCreated(BaseModel):
    group: str
    jobs: list[Job]


class ProbeRequest(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    step: int | None = Field(None, ge=0, description="checkpoint step (null: the latest)")
    clip: float | None = Field(0.2, ge=0, le=100, description="noise clip c (null: no clip; 0: deterministic)")
    samples: int = Field(32, ge=1, le=1024, description="latent draws K")
    seed: int = Field(0, ge=0, le=MAX_SEED, description="seed of the probed episode")
    noise_seed: int = Field(0, ge=0, le=MAX_SEED, description="seed of the latent draws")


class CheckpointOut(BaseModel):
    step: int
    path: str = Field(description="relative to the run folder")
    meta: dict[str, Any]
    size_bytes: int = Field(description="total size of the step folder")
    download: str = Field(description="URL of the zip of the step folder")


class EnvOut(BaseModel):
    id: str
    obs_dim: int
    action_dim: int
    max_episode_steps: int
    default_max_length: int


class Health(BaseModel):
    status: Literal["ok"] = "ok"
    version: str
    jobs_running: int
    jobs_queued: int
    max_jobs: int
    token_required: bool = Field(description="mutating routes need `Authorization: Bearer <VDFP_TOKEN>`")
    mutations_allowed: bool = Field(description="false on a non-loopback bind without a token")
