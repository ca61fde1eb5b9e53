"""Checkpoints of a job: the list, and the download of one step folder as a zip.

A checkpoint is addressed by job id and step only; the path comes from the run folder, never from the client.
Nothing here unpickles anything (the files are safetensors and JSON, served as bytes).
"""

from __future__ import annotations

import os
import tempfile
import zipfile
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Depends
from fastapi import Path as PathParam
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse
from starlette.background import BackgroundTask

from ..deps import get_manager
from ..errors import field_error
from ..jobs.manager import JobManager
from ..schemas import CheckpointOut
from .common import JobId

router = APIRouter(prefix="/api", tags=["checkpoints"])
Manager = Annotated[JobManager, Depends(get_manager)]
Step = Annotated[int, PathParam(ge=0, le=10**12, description="checkpoint step")]


def checkpoints_of(run_dir: Path) -> list[Any]:
    from vdfp.checkpoint import list_checkpoints

    return list_checkpoints(run_dir)


def find_checkpoint(run_dir: Path, step: int | None, loc: list[Any]) -> Any:
    """The checkpoint at ``step`` (None: the latest); 404 naming ``loc`` if there is none."""
    found = checkpoints_of(run_dir)
    if not found:
        raise field_error(404, ["path", "job_id"], "this job has no checkpoint yet")
    if step is None:
        return found[-1]
    for ckpt in found:
        if ckpt.step == step:
            return ckpt
    raise field_error(404, loc, f"no checkpoint at step {step}; steps: {[c.step for c in found][-20:]}")


def _files(folder: Path) -> list[Path]:
    try:
        return sorted(p for p in folder.iterdir() if p.is_file() and not p.is_symlink())
    except FileNotFoundError:
        return []


def _size(files: list[Path]) -> int:
    total = 0
    for path in files:
        try:
            total += path.stat().st_size
        except FileNotFoundError:  # the worker drops older checkpoints' resume state as it goes
            pass
    return total


@router.get("/jobs/{job_id}/checkpoints", response_model=list[CheckpointOut])
async def list_job_checkpoints(job_id: JobId, manager: Manager) -> list[CheckpointOut]:
    run_dir = Path(manager.get(job_id).run_dir)
    out = []
    for ckpt in await run_in_threadpool(checkpoints_of, run_dir):
        folder = Path(ckpt.path)
        out.append(CheckpointOut(
            step=ckpt.step, path=os.path.relpath(folder, run_dir), meta=dict(ckpt.meta or {}),
            size_bytes=_size(_files(folder)),
            download=f"/api/jobs/{job_id}/checkpoints/{ckpt.step}/download"))
    return out


def _zip_folder(folder: Path, arc_root: str) -> str | None:
    """A temporary zip of the folder's files; None if the folder went away meanwhile."""
    fd, tmp = tempfile.mkstemp(prefix="vdfp-ckpt-", suffix=".zip")
    written = 0
    with os.fdopen(fd, "wb") as raw, zipfile.ZipFile(raw, "w", zipfile.ZIP_STORED) as zf:
        for path in _files(folder):
            try:
                zf.write(path, f"{arc_root}/{path.name}")
                written += 1
            except FileNotFoundError:  # resume state dropped by the worker while we read: weights stay
                pass
    if not written:
        os.unlink(tmp)
        return None
    return tmp


@router.get("/jobs/{job_id}/checkpoints/{step}/download", response_class=FileResponse,
            responses={200: {"content": {"application/zip": {}}, "description": "the step folder as a zip"}})
async def download_checkpoint(job_id: JobId, step: Step, manager: Manager) -> FileResponse:
    """A zip (stored, not compressed) of ``ckpt/step_<N>/``: ``model.safetensors``, ``meta.json`` and, for the
    latest checkpoint of a run, the resume state, under a folder ``step_<N>/``."""
    run_dir = Path(manager.get(job_id).run_dir)
    ckpt = await run_in_threadpool(find_checkpoint, run_dir, step, ["path", "step"])
    tmp = await run_in_threadpool(_zip_folder, Path(ckpt.path), f"step_{ckpt.step}")
    if tmp is None:
        raise field_error(404, ["path", "step"], f"checkpoint at step {step} was removed")
    return FileResponse(tmp, media_type="application/zip", filename=f"{job_id}-step_{ckpt.step}.zip",
                        background=BackgroundTask(os.unlink, tmp))
