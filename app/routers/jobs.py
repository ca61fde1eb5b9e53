"""Jobs: create, list, read, stop, resume, change live, delete, and read their metric records."""

from __future__ import annotations

import shutil
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Query, Request, Response
from fastapi.concurrency import run_in_threadpool

from vdfp.config import TrainConfig

from ..auth import require_write
from ..deps import get_hub, get_manager, get_probe_cache
from ..errors import field_error
from ..jobs.manager import JobManager
from ..jobs.tailer import MetricsHub
from ..probe_cache import ProbeCache
from ..schemas import Job, JobPatch, JobStatus
from .common import JobId, JobListCache, job_out

router = APIRouter(prefix="/api", tags=["jobs"])
Manager = Annotated[JobManager, Depends(get_manager)]


def check_threads(config: TrainConfig, loc: list[Any]) -> None:
    if config.threads != 1:
        raise field_error(422, [*loc, "threads"], "the job service runs each job on one torch thread")


@router.get("/jobs", response_model=list[Job])
async def list_jobs(request: Request, manager: Manager, status: JobStatus | None = None,
                    group: Annotated[str | None, Query(max_length=64)] = None) -> Any:
    """Every job, oldest first (demo runs included, with ``read_only``); ``status`` and ``group`` filter."""
    rows = manager.list()
    if status is None and group is None:
        cache = getattr(request.app.state, "job_list_cache", None)
        if cache is None:
            cache = request.app.state.job_list_cache = JobListCache()
        return Response(cache.get(manager.store.rev, rows), media_type="application/json")
    return [job_out(r) for r in rows if (status is None or r.status == status) and (group is None or r.grp == group)]


@router.post("/jobs", status_code=201, response_model=Job, dependencies=[Depends(require_write)])
async def create_job(config: TrainConfig, manager: Manager) -> Job:
    """One training job; omitted fields take the defaults of ``GET /api/algorithms``. Queued if all slots are busy."""
    check_threads(config, ["body"])
    return job_out(manager.create([config])[0])


@router.get("/jobs/{job_id}", response_model=Job)
async def get_job(job_id: JobId, manager: Manager) -> Job:
    return job_out(manager.get(job_id))


@router.post("/jobs/{job_id}/stop", response_model=Job, dependencies=[Depends(require_write)])
async def stop_job(job_id: JobId, manager: Manager) -> Job:
    """SIGTERM: the worker writes a final checkpoint and ends ``stopped``; SIGKILL after the grace period.
    A queued job is simply ``stopped``. 409 for a job that is not queued or running."""
    return job_out(manager.stop(job_id))


@router.post("/jobs/{job_id}/resume", response_model=Job, dependencies=[Depends(require_write)])
async def resume_job(job_id: JobId, manager: Manager) -> Job:
    """Queue a stopped, interrupted or failed job again: a new worker from its latest checkpoint, same id,
    metric ``seq`` continuing. 409 otherwise."""
    return job_out(manager.resume(job_id))


@router.patch("/jobs/{job_id}", response_model=Job, dependencies=[Depends(require_write)])
async def patch_job(job_id: JobId, body: JobPatch, manager: Manager) -> Job:
    """Change ``beta`` and/or ``clip`` of a running VD-DDPG job from its next update (via ``control.json``);
    the worker records the change as a ``control`` metric record. 409 if the job is not running."""
    changes = body.model_dump(include=body.model_fields_set)
    if not changes:
        raise field_error(422, ["body"], "give beta and/or clip")
    if "beta" in changes and changes["beta"] is None:
        raise field_error(422, ["body", "beta"], "beta must be a number")
    row = manager.get(job_id)
    if not row.read_only and row.status == "running" and row.config.get("algo") != "vd-ddpg":
        raise field_error(422, ["body", next(iter(changes))], "beta and clip are VD-DDPG settings")
    return job_out(manager.patch(job_id, changes))


@router.delete("/jobs/{job_id}", status_code=204, response_class=Response, dependencies=[Depends(require_write)])
async def delete_job(job_id: JobId, manager: Manager,
                     probes: Annotated[ProbeCache, Depends(get_probe_cache)]) -> Response:
    """Forget a job and remove its run folder. 409 for a running or stopping job (stop it first)."""
    run_dir = manager.delete(job_id)
    probes.drop_job(job_id)
    if run_dir is not None:
        await run_in_threadpool(shutil.rmtree, run_dir, True)
    return Response(status_code=204)


@router.get("/jobs/{job_id}/metrics", response_model=list[dict[str, Any]])
async def job_metrics(job_id: JobId, manager: Manager, hub: Annotated[MetricsHub, Depends(get_hub)],
                      after: Annotated[int, Query(ge=0, le=2**53, description="only records with seq > after")] = 0,
                      limit: Annotated[int | None, Query(ge=1, le=1_000_000)] = None) -> list[dict[str, Any]]:
    """The job's metric records with ``seq > after``, oldest first: a JSON list of the records of
    docs/contracts.md (``seq``, ``kind``, ``step``, ``time`` and the kind's fields)."""
    manager.get(job_id)
    tail = hub.tail(job_id)
    tail.poll()
    return tail.since(after, limit)
