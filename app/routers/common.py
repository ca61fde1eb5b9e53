"""Pieces the resource routers share: the job id path parameter and the job JSON."""

from __future__ import annotations

import json
from typing import Annotated

from fastapi import Path

from ..jobs.store import JobRow
from ..schemas import JOB_ID_PATTERN, Job, Progress

JobId = Annotated[str, Path(pattern=JOB_ID_PATTERN, max_length=64, description="job id")]


def job_out(row: JobRow) -> Job:
    progress = {"step": 0, "total": int(row.config.get("steps", 0)), **(row.progress or {})}
    return Job(id=row.id, status=row.status, config=row.config, group=row.grp, read_only=row.read_only,
               demo=row.read_only, created=row.created, started=row.started, finished=row.finished,
               progress=Progress(**progress), last_metrics=row.last_metrics or {}, control=row.control,
               error=row.error, exit_code=row.exit_code, attempts=row.attempts)


class JobListCache:
    """The encoded ``GET /api/jobs`` answer, rebuilt only when the job store's revision moved: the list is
    read far more often (dashboards polling, many tabs) than jobs change (about once a second per running job)."""

    def __init__(self) -> None:
        self.rev = -1
        self.body = b"[]"

    def get(self, rev: int, rows: list[JobRow]) -> bytes:
        if rev != self.rev:
            self.body = json.dumps([job_out(r).model_dump(mode="json") for r in rows],
                                   separators=(",", ":")).encode()
            self.rev = rev
        return self.body
