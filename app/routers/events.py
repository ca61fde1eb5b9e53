"""One multiplexed Server-Sent Events stream for many jobs.

Events:
- ``job``: the job JSON, whenever a job's status, progress or live settings change (all jobs when ``jobs`` is
  not given, else those listed); ``job_deleted``: ``{"id": ...}``.
- ``metric``: one metric record of a listed job, plus ``"job": "<id>"``; each job's records in ``seq`` order.
Every event's ``id`` is a cursor (``app/jobs/cursor.py``: ``@<rev>,<job>:<seq>,...``); reconnecting with
``Last-Event-ID`` (or ``?cursor=``) sends exactly what was missed: no loss, no duplicates. A new stream sends
the listed jobs' records from the first. Comment lines (``: ping``) keep idle streams open; the stream ends when
the server shuts down.
"""

from __future__ import annotations

import json
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Header, Query, Request
from sse_starlette.sse import EventSourceResponse

from ..deps import get_hub, get_manager, get_settings
from ..errors import field_error
from ..jobs.cursor import Cursor
from ..jobs.manager import JobManager
from ..jobs.tailer import MetricsHub
from ..settings import Settings
from .common import job_out

router = APIRouter(prefix="/api", tags=["events"])
MAX_STREAM_JOBS = 64
BATCH = 500


@router.get("/events", response_class=EventSourceResponse,
            responses={200: {"content": {"text/event-stream": {}}, "description": "Server-Sent Events"}})
async def events(
    request: Request,
    manager: Annotated[JobManager, Depends(get_manager)],
    hub: Annotated[MetricsHub, Depends(get_hub)],
    settings: Annotated[Settings, Depends(get_settings)],
    jobs: Annotated[str | None, Query(max_length=MAX_STREAM_JOBS * 65,
                                      description="comma-separated job ids whose metrics to stream")] = None,
    cursor: Annotated[str | None, Query(max_length=8192, description="resume from this event id")] = None,
    last_event_id: Annotated[str | None, Header(max_length=8192)] = None,
) -> EventSourceResponse:
    ids: list[str] = []
    if jobs is not None:
        ids = list(dict.fromkeys(j.strip() for j in jobs.split(",") if j.strip()))
        if not ids:
            raise field_error(422, ["query", "jobs"], "give at least one job id")
        if len(ids) > MAX_STREAM_JOBS:
            raise field_error(422, ["query", "jobs"], f"at most {MAX_STREAM_JOBS} jobs per stream")
        for job_id in ids:
            if job_id not in manager.store.rows:
                raise field_error(404, ["query", "jobs"], f"no job {job_id[:64]!r}")
    start = Cursor()
    for loc, text in ((["header", "last-event-id"], last_event_id), (["query", "cursor"], cursor)):
        if text:
            try:
                start = Cursor.parse(text)
            except ValueError as exc:
                raise field_error(422, loc, str(exc)) from None
            break
    start.seqs = {job_id: start.seqs.get(job_id, 0) for job_id in ids}
    return EventSourceResponse(_stream(request, manager, hub, ids, start), ping=settings.sse_ping_s)


async def _stream(request: Request, manager: JobManager, hub: MetricsHub, ids: list[str],
                  cur: Cursor) -> AsyncIterator[dict[str, Any]]:
    only = set(ids) if ids else None
    for job_id in ids:
        hub.watch(job_id)
    try:
        while True:
            version = hub.version
            more = False
            for rev, job_id, row in manager.store.changed_since(cur.rev, only):
                cur.rev = rev
                if row is None:
                    yield {"event": "job_deleted", "id": cur.format(), "data": json.dumps({"id": job_id})}
                else:
                    yield {"event": "job", "id": cur.format(), "data": job_out(row).model_dump_json()}
            for job_id in ids:
                if job_id not in manager.store.rows:
                    continue
                records = hub.tail(job_id).since(cur.seqs[job_id], BATCH)
                more = more or len(records) == BATCH
                for record in records:
                    cur.seqs[job_id] = record["seq"]
                    yield {"event": "metric", "id": cur.format(), "data": json.dumps({**record, "job": job_id})}
            if await request.is_disconnected():
                return
            if not more:
                await hub.wait(version, timeout=1.0)
    finally:
        for job_id in ids:
            hub.unwatch(job_id)
