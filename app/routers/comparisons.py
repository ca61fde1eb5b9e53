"""Comparisons: lists of algorithms, seeds and delays expanded into jobs that share every other setting."""

from __future__ import annotations

import itertools
import uuid
from typing import Annotated

from fastapi import APIRouter, Depends
from pydantic import ValidationError

from vdfp.config import TrainConfig

from ..auth import require_write
from ..deps import get_manager, get_settings
from ..errors import field_error, validation_error
from ..jobs.manager import JobManager
from ..schemas import Comparison, ComparisonCreated
from ..settings import Settings
from .common import job_out
from .jobs import check_threads

router = APIRouter(prefix="/api", tags=["comparisons"])


@router.post("/comparisons", status_code=201, response_model=ComparisonCreated,
             dependencies=[Depends(require_write)])
async def create_comparison(body: Comparison, manager: Annotated[JobManager, Depends(get_manager)],
                            settings: Annotated[Settings, Depends(get_settings)]) -> ComparisonCreated:
    """One job per (algo, seed, delay), all in one new group; ``base.algo``, ``base.seed`` and ``base.delay`` are
    replaced. At most ``VDFP_MAX_COMPARISON_JOBS`` (32) jobs."""
    count = len(body.algos) * len(body.seeds) * len(body.delays)
    if count > settings.max_comparison_jobs:
        longest = "seeds" if len(body.seeds) >= len(body.delays) else "delays"
        raise field_error(422, ["body", longest], f"algos x seeds x delays = {count} jobs; at most "
                          f"{settings.max_comparison_jobs} in one comparison")
    if body.base.delay_mode == "none" and any(body.delays):
        raise field_error(422, ["body", "base", "delay_mode"],
                          "delays above 0 need base.delay_mode 'sparse' or 'shift'")
    check_threads(body.base, ["body", "base"])
    base = body.base.model_dump()
    configs = []
    for algo, seed, delay in itertools.product(body.algos, body.seeds, body.delays):
        try:
            configs.append(TrainConfig.model_validate({**base, "algo": algo, "seed": seed, "delay": delay}))
        except ValidationError as exc:
            raise validation_error(exc, ["body", "base"]) from None
    group = "g-" + uuid.uuid4().hex[:10]
    rows = manager.create(configs, group=group)
    return ComparisonCreated(group=group, jobs=[job_out(r) for r in rows])
