"""Live changes of a running job (beta, clip), passed from the job service to the worker through the run folder.

The service writes ``control.json`` atomically; the worker looks at its modification time at each update (one
``stat``), applies a changed value from its next update on, and records the change as a ``control`` metric.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from .run_folder import write_json_atomic

CONTROL = "control.json"
_UNSET = object()


def write_control(run_dir: Path | str, *, beta: Any = _UNSET, clip: Any = _UNSET) -> dict[str, Any]:
    """Merge the given values into ``control.json``; ``clip=None`` means no clip. Returns the new content."""
    path = Path(run_dir, CONTROL)
    current = read_control(run_dir)
    if beta is not _UNSET:
        if not isinstance(beta, (int, float)) or not math.isfinite(beta) or beta <= 0:
            raise ValueError("beta must be a finite number > 0")
        current["beta"] = float(beta)
    if clip is not _UNSET:
        if clip is not None and (not isinstance(clip, (int, float)) or not math.isfinite(clip) or clip < 0):
            raise ValueError("clip must be a finite number >= 0 or null")
        current["clip"] = None if clip is None else float(clip)
    write_json_atomic(path, current)
    return current


def read_control(run_dir: Path | str) -> dict[str, Any]:
    try:
        data = json.loads(Path(run_dir, CONTROL).read_text())
    except (FileNotFoundError, ValueError):
        return {}
    return {k: data[k] for k in ("beta", "clip") if k in data}


class ControlWatcher:
    """Worker side: returns the changed values when ``control.json`` has changed since the last look."""

    def __init__(self, run_dir: Path | str):
        self.path = Path(run_dir, CONTROL)
        self._stamp: tuple[int, int, int] | None = None  # the first poll returns whatever the file holds
        self._seen: dict[str, Any] = {}

    def _now(self) -> tuple[int, int, int] | None:
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            return None
        return st.st_ino, st.st_mtime_ns, st.st_size  # a replace gives a new inode

    def poll(self) -> dict[str, Any]:
        stamp = self._now()
        if stamp == self._stamp:
            return {}
        self._stamp = stamp
        values = read_control(self.path.parent)
        changed = {k: v for k, v in values.items() if self._seen.get(k, _UNSET) != v}
        self._seen = values
        return changed
