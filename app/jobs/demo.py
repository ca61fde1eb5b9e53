"""Demo run folders (shipped under ``checkpoints/demo/``) shown as read-only jobs.

Each sub-folder of a demo directory holding a valid ``config.json`` is one demo job, id ``demo-<folder>``. The
folder is the truth: the job store keeps a read-only row for it and drops the row when the folder goes away.
"""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from vdfp.config import TrainConfig

log = logging.getLogger("vdfp.app.jobs")


def demo_job_id(folder: str) -> str:
    return ("demo-" + re.sub(r"[^A-Za-z0-9_-]+", "-", folder).strip("-"))[:64]


def find_demo_runs(demo_dirs: tuple[Path, ...]) -> dict[str, tuple[Path, dict[str, Any], float]]:
    """job id -> (run folder, resolved config, created time); the first directory wins a name clash."""
    found: dict[str, tuple[Path, dict[str, Any], float]] = {}
    for demo_dir in demo_dirs:
        if not demo_dir.is_dir():
            continue
        for run_dir in sorted(p for p in demo_dir.iterdir() if p.is_dir()):
            job_id = demo_job_id(run_dir.name)
            config_file = run_dir / "config.json"
            if job_id in found or not config_file.is_file():
                continue
            try:
                config = TrainConfig.model_validate(json.loads(config_file.read_text())).resolved()
            except (OSError, ValueError, ValidationError) as exc:
                log.warning("skipping demo run %s: %s", run_dir, exc)
                continue
            found[job_id] = (run_dir.resolve(), config.model_dump(mode="json"), config_file.stat().st_mtime)
    return found
