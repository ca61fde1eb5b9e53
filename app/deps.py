"""Shared concerns as FastAPI dependencies: the settings, the job manager, the metrics hub, the probe cache.

``async def`` on purpose: FastAPI runs a plain ``def`` dependency in the threadpool, which cost more than the
whole ``GET /api/jobs`` answer.
"""

from __future__ import annotations

from fastapi import Request

from .jobs.manager import JobManager
from .jobs.tailer import MetricsHub
from .probe_cache import ProbeCache
from .settings import Settings


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_manager(request: Request) -> JobManager:
    return request.app.state.manager


async def get_hub(request: Request) -> MetricsHub:
    return request.app.state.hub


async def get_probe_cache(request: Request) -> ProbeCache:
    return request.app.state.probe_cache
