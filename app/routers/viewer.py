"""The 3D view: where it is, which episode it shows, and its time cursor (protocol: docs/viewer.md).

``lifespan(app)`` starts one :class:`app.viewer.ViewerService` (viser, its own thread and port:
``VDFP_VIEWER_PORT`` on ``VDFP_HOST``) with the app and stops it with the app; ``app.main`` runs it.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Depends, FastAPI, Query, Request
from fastapi import Path as PathParam
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field
from sse_starlette.sse import EventSourceResponse

from ..auth import require_write
from ..deps import get_manager, get_settings
from ..errors import field_error
from ..jobs.manager import JobManager
from ..schemas import JOB_ID_PATTERN, MAX_SEED
from ..settings import Settings
from ..viewer import ViewerService
from ..viewer.episodes import episode_series, probe_episode
from ..viewer.service import VIEW_KEY, UnknownViewError
from .checkpoints import find_checkpoint

log = logging.getLogger("vdfp.viewer")
router = APIRouter(prefix="/api/viewer", tags=["viewer"])
EVENT_INTERVAL_S = 0.05  # at most 20 cursor events a second per stream

ViewKey = Annotated[str, PathParam(pattern=VIEW_KEY.pattern, max_length=64, description="view key")]


class ViewerAddress(BaseModel):
    running: bool
    available: bool = Field(description="the same as `running`")
    host: str | None
    port: int | None
    url: str | None = Field(description="the viewer's page; a browser opening it gets a view of its own")
    view: str | None
    view_url: str | None = Field(description="the page attached to view `view` (the dashboard's iframe src)")
    fps: float


class EpisodeRef(BaseModel):
    model_config = ConfigDict(extra="allow")
    env: str


class ViewState(BaseModel):
    view: str | None
    t: int = Field(description="the frame shown: qpos[t], the state before action t")
    length: int = Field(description="steps of the episode (frames 0..length)")
    playing: bool
    speed: float
    loop: bool
    episode: EpisodeRef | None
    clients: int = Field(description="browsers attached to this view")
    version: int = Field(description="increases whenever t, playing, speed, loop or the episode changes")


class EpisodeRequest(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    job: str = Field(pattern=JOB_ID_PATTERN, max_length=64, description="job id")
    step: int | None = Field(None, ge=0, description="checkpoint step (null: the latest)")
    seed: int = Field(0, ge=0, le=MAX_SEED, description="seed of the episode")
    view: str | None = Field(None, pattern=VIEW_KEY.pattern, max_length=64,
                             description="view key (null: every view, and the default of new ones)")
    clip: float | None = Field(0.2, ge=0, le=100, description="noise clip c of the predicted value")
    samples: int = Field(32, ge=1, le=1024, description="latent draws K of the predicted value")
    noise_seed: int = Field(0, ge=0, le=MAX_SEED, description="seed of the latent draws")


class EpisodeLoaded(BaseModel):
    view: str | None
    job: str
    step: int
    seed: int
    env: str
    length: int
    dt: float = Field(description="seconds of simulated time per step (playback at 1x shows one step per dt)")


class CursorRequest(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    t: float = Field(ge=0, le=1e9, description="frame to show (clamped to the episode's last)")
    playing: bool | None = Field(None, description="play (true) or pause (false); null: unchanged")


def get_viewer(request: Request) -> ViewerService:
    service = getattr(request.app.state, "viewer", None)
    if service is None or not service.running:
        raise field_error(503, ["app", "viewer"], "the 3D view is not running", kind="unavailable")
    return service


Viewer = Annotated[ViewerService, Depends(get_viewer)]


@contextlib.asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    """Starts the viewer with the app, stops it with the app. An unbindable host leaves the app up without it
    (a port in use: viser takes the next free one)."""
    settings: Settings = app.state.settings
    service = ViewerService()
    try:
        await run_in_threadpool(service.start, settings.host, settings.viewer_port)
    except OSError as exc:
        log.warning("3D view not started on %s:%s: %s", settings.host, settings.viewer_port, exc)
    app.state.viewer = service
    try:
        yield
    finally:
        await run_in_threadpool(service.stop)


@router.get("", response_model=ViewerAddress)
async def viewer_address(request: Request,
                         view: Annotated[str | None, Query(pattern=VIEW_KEY.pattern, max_length=64)] = None
                         ) -> dict[str, Any]:
    """The viewer's address; with ``view``, the page to embed for that view (see docs/viewer.md)."""
    service: ViewerService | None = getattr(request.app.state, "viewer", None)
    if service is None:
        return ViewerAddress(running=False, available=False, host=None, port=None, url=None, view=view,
                             view_url=None, fps=0.0).model_dump()
    return service.address(view, host=request.url.hostname)


@router.post("/episode", response_model=EpisodeLoaded, dependencies=[Depends(require_write)])
async def load_episode(body: EpisodeRequest, request: Request, service: Viewer,
                       manager: Annotated[JobManager, Depends(get_manager)]) -> dict[str, Any]:
    """Loads one episode of a checkpoint's deterministic policy into a view (or all) and plays it from t=0.

    The same job, step and seed again (say with another ``clip``) only updates the values shown; the cursor stays.

    404: unknown job, or no checkpoint at ``step``; 409: the checkpoint is unreadable; 422: bad field.
    """
    run_dir = Path(manager.get(body.job).run_dir)  # JobNotFound -> 404
    ckpt = await run_in_threadpool(find_checkpoint, run_dir, body.step, ["body", "step"])
    from vdfp.checkpoint import CheckpointError

    cache = getattr(request.app.state, "probe_cache", None)
    try:
        episode, result = await run_in_threadpool(
            probe_episode, cache, body.job, ckpt.step, Path(ckpt.path), seed=body.seed, clip=body.clip,
            samples=body.samples, noise_seed=body.noise_seed)
    except CheckpointError as exc:
        raise field_error(409, ["body", "step"], f"checkpoint unreadable: {exc}") from None
    label = {"job": body.job, "step": ckpt.step, "seed": body.seed, "algo": result.get("algo")}
    await run_in_threadpool(
        lambda: service.load_episode(result["env"], episode.qpos, label=label, view=body.view,
                                     **episode_series(result)))
    from app.viewer.models import env_model

    return {"view": body.view, "job": body.job, "step": ckpt.step, "seed": body.seed, "env": result["env"],
            "length": int(len(episode.qpos) - 1), "dt": env_model(result["env"]).dt}


@router.get("/views/{view}", response_model=ViewState, responses={404: {"description": "no such view"}})
async def view_state(view: ViewKey, service: Viewer) -> dict[str, Any]:
    """The view's playback state (404 until a browser, a cursor or an episode has created the view)."""
    try:
        return service.view_state(view)
    except UnknownViewError:
        raise field_error(404, ["path", "view"], f"no view {view!r}", kind="not_found") from None


@router.put("/views/{view}/cursor", response_model=ViewState, dependencies=[Depends(require_write)])
async def set_cursor(view: ViewKey, body: CursorRequest, service: Viewer) -> dict[str, Any]:
    """Moves the view's time cursor (and optionally plays or pauses); creates the view if new."""
    return service.set_cursor(view, body.t, body.playing)[0]


@router.get("/views/{view}/events", response_class=EventSourceResponse)
async def view_events(view: ViewKey, request: Request, service: Viewer,
                      settings: Annotated[Settings, Depends(get_settings)]) -> EventSourceResponse:
    """Server-Sent Events ``cursor`` with the view's state: once at once, then on every change (<= 20/s)."""
    service.open_view(view)

    async def stream() -> AsyncIterator[dict[str, Any]]:
        last = None
        while service.running and not await request.is_disconnected():
            version = service.view_version(view)
            if version is None:  # forgotten (too many idle views) or the service restarted
                return
            if version != last:
                last = version
                yield {"event": "cursor", "data": json.dumps(service.view_state(view))}
            await asyncio.sleep(EVENT_INTERVAL_S)

    return EventSourceResponse(stream(), ping=settings.sse_ping_s)
