"""The value probe of a checkpoint: U(P(s,a)) against the Monte Carlo returns along one episode (DESIGN 2)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Response
from fastapi.concurrency import run_in_threadpool

from ..deps import get_manager, get_probe_cache
from ..errors import field_error
from ..jobs.manager import JobManager
from ..probe_cache import ProbeCache
from ..schemas import ProbeRequest
from .checkpoints import find_checkpoint
from .common import JobId

router = APIRouter(prefix="/api", tags=["probe"])


@router.post("/jobs/{job_id}/value-probe")
async def value_probe(job_id: JobId, body: ProbeRequest, response: Response,
                      manager: Annotated[JobManager, Depends(get_manager)],
                      cache: Annotated[ProbeCache, Depends(get_probe_cache)]) -> dict[str, Any]:
    """``vdfp.probe``'s dict for one episode of the checkpoint's deterministic policy (``step`` null: the
    latest). Probes are cached per (job, step) and episodes per seed, so a new ``clip`` or ``samples`` only
    recomputes the predictions. ``Server-Timing`` gives the server time (``probe``) and its CPU time
    (``probe-cpu``). 404: no such checkpoint."""
    run_dir = Path(manager.get(job_id).run_dir)
    ckpt = await run_in_threadpool(find_checkpoint, run_dir, body.step, ["body", "step"])
    from vdfp.checkpoint import CheckpointError

    try:
        result, seconds, cpu_seconds = await run_in_threadpool(
            cache.evaluate, job_id, ckpt.step, Path(ckpt.path), seed=body.seed, clip=body.clip,
            samples=body.samples, noise_seed=body.noise_seed)
    except CheckpointError as exc:
        raise field_error(409, ["body", "step"], f"checkpoint unreadable: {exc}") from None
    response.headers["Server-Timing"] = f"probe;dur={seconds * 1000:.1f}, probe-cpu;dur={cpu_seconds * 1000:.1f}"
    return result
