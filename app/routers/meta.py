"""Health, the env allow-list and the hyperparameters' defaults and bounds (for the dashboard's form)."""

from __future__ import annotations

from dataclasses import asdict
from typing import Annotated, Any

from fastapi import APIRouter, Depends

from vdfp.config import config_schema
from vdfp.envs import ENVS

from ..deps import get_manager, get_settings
from ..jobs.manager import JobManager
from ..schemas import EnvOut, Health
from ..settings import Settings

router = APIRouter(prefix="/api", tags=["meta"])


@router.get("/health", response_model=Health)
async def health(manager: Annotated[JobManager, Depends(get_manager)],
                 settings: Annotated[Settings, Depends(get_settings)]) -> Health:
    from .. import __version__

    queued = sum(1 for r in manager.list() if r.status == "queued")
    return Health(version=__version__, jobs_running=manager.running_count, jobs_queued=queued,
                  max_jobs=settings.max_jobs, token_required=bool(settings.token),
                  mutations_allowed=bool(settings.token) or settings.mutations_allowed_without_token)


@router.get("/envs", response_model=list[EnvOut])
async def envs() -> list[EnvOut]:
    return [EnvOut(**asdict(spec)) for spec in ENVS.values()]


@router.get("/algorithms")
async def algorithms() -> dict[str, Any]:
    """``vdfp.config.config_schema()``: algorithms, per-algorithm defaults, every field's bounds and help."""
    return config_schema()
