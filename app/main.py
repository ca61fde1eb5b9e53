"""``uvicorn app.main:app``: the job service, the dashboard's static files and (when present) the 3D view.

One process: the job manager lives in this server (do not run uvicorn with several workers). The lifespan opens
the job store (after any fork), reconciles jobs an earlier server left, starts the monitor and the metrics
poller, and on shutdown stops every worker (each writes a final checkpoint; the jobs become ``interrupted``).

The viewer's router (``app/routers/viewer.py``, another part) is included when it exists; if that module has
``lifespan(app)`` (an async context manager), it runs inside this one, after the job manager is up
(``VDFP_VIEWER=0`` skips it: the API without the 3D view).
"""

from __future__ import annotations

import asyncio
import contextlib
import importlib
import importlib.util
import logging
import os
from collections.abc import AsyncIterator

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from . import __version__
from .errors import request_validation_handler
from .jobs.manager import JobConflict, JobManager, JobNotFound
from .jobs.store import JobStore
from .jobs.tailer import MetricsHub
from .limits import BodySizeLimit
from .probe_cache import ProbeCache
from .routers import checkpoints, comparisons, events, jobs, meta, probe
from .settings import REPO_ROOT, Settings

STATIC_DIR = REPO_ROOT / "static"
PLACEHOLDER = """<!doctype html><meta charset="utf-8"><title>VDFP Lab</title>
<h1>VDFP Lab</h1><p>The dashboard is not installed; the API is at <a href="/docs">/docs</a>.</p>"""
log = logging.getLogger("vdfp.app")


def _viewer_module():
    if importlib.util.find_spec("app.routers.viewer") is None:
        return None
    return importlib.import_module("app.routers.viewer")


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings.from_env()
    viewer = _viewer_module()

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        hub = MetricsHub(settings.poll_interval_s)
        manager = JobManager(settings, JobStore(settings.db_path), hub)
        manager.start()
        app.state.hub, app.state.manager = hub, manager
        app.state.probe_cache = ProbeCache(settings.probe_cache_size)
        tasks = [asyncio.create_task(hub.run()), asyncio.create_task(manager.run())]
        try:
            async with contextlib.AsyncExitStack() as stack:
                if viewer is not None and settings.viewer and hasattr(viewer, "lifespan"):
                    await stack.enter_async_context(viewer.lifespan(app))
                yield
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            await manager.shutdown()

    app = FastAPI(title="VDFP Lab", version=__version__, lifespan=lifespan,
                  description="Train VD-DDPG and DDPG under delayed rewards, stream their metrics, probe their "
                              "value predictions. See docs/api.md.")
    app.state.settings = settings
    app.add_middleware(BodySizeLimit, max_bytes=settings.max_body_bytes)

    app.add_exception_handler(RequestValidationError, request_validation_handler)

    @app.exception_handler(JobNotFound)
    async def _not_found(request: Request, exc: JobNotFound) -> JSONResponse:
        return JSONResponse({"detail": [{"loc": ["path", "job_id"], "msg": f"no job {str(exc)[:64]!r}",
                                         "type": "not_found"}]}, status_code=404)

    @app.exception_handler(JobConflict)
    async def _conflict(request: Request, exc: JobConflict) -> JSONResponse:
        return JSONResponse({"detail": [{"loc": ["path", "job_id"], "msg": str(exc), "type": "conflict"}]},
                            status_code=409)

    for module in (meta, jobs, comparisons, checkpoints, probe, events):
        app.include_router(module.router)
    if viewer is not None:
        app.include_router(viewer.router)

    app.mount("/static", StaticFiles(directory=STATIC_DIR, check_dir=False), name="static")

    @app.get("/", include_in_schema=False, response_model=None)
    async def index() -> FileResponse | HTMLResponse:
        page = STATIC_DIR / "index.html"
        return FileResponse(page, media_type="text/html") if page.is_file() else HTMLResponse(PLACEHOLDER)

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    async def plotly_js() -> FileResponse:
        import plotly

        path = os.path.join(os.path.dirname(plotly.__file__), "package_data", "plotly.min.js")
        return FileResponse(path, media_type="text/javascript", headers={"Cache-Control": "public, max-age=86400"})

    return app


app = create_app()
