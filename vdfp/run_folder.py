"""A run folder: config.json, an append-only metrics.jsonl with a strictly increasing ``seq``, and log.txt."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .config import TrainConfig

CONFIG, METRICS, LOG = "config.json", "metrics.jsonl", "log.txt"


def write_json_atomic(path: Path, data: Any) -> None:
    """Write ``data`` as JSON to a temporary file and rename it into place, so readers never see half of it."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1, sort_keys=True)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def read_config(run_dir: Path | str) -> TrainConfig:
    return TrainConfig.model_validate_json(Path(run_dir, CONFIG).read_text())


def read_metrics(run_dir: Path | str, after: int = 0) -> list[dict[str, Any]]:
    """The records with ``seq > after``; a half-written last line (a worker mid-write) is skipped."""
    path = Path(run_dir, METRICS)
    if not path.exists():
        return []
    records = []
    with open(path, "rb") as f:
        for line in f:
            if not line.endswith(b"\n"):
                break
            try:
                record = json.loads(line)
            except ValueError:
                continue
            if record.get("seq", 0) > after:
                records.append(record)
    return records


def last_seq(run_dir: Path | str) -> int:
    records = read_metrics(run_dir)
    return records[-1]["seq"] if records else 0


class RunFolder:
    """The writer side, used by the training loop (one writer per run folder)."""

    def __init__(self, path: Path | str, on_record: Callable[[dict[str, Any]], None] | None = None):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        self.on_record = on_record
        self.seq = last_seq(self.path)
        # O_APPEND with one write per record: a reader never sees two records interleaved.
        self._metrics_fd = os.open(self.path / METRICS, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        self._log = open(self.path / LOG, "a", buffering=1)

    def write_config(self, config: TrainConfig) -> None:
        write_json_atomic(self.path / CONFIG, config.model_dump(mode="json"))

    def emit(self, kind: str, step: int, **fields: Any) -> dict[str, Any]:
        self.seq += 1
        record = {"seq": self.seq, "kind": kind, "step": step, "time": round(time.time(), 3), **fields}
        os.write(self._metrics_fd, (json.dumps(record, allow_nan=False, default=float) + "\n").encode())
        if self.on_record is not None:
            self.on_record(record)
        return record

    def log(self, message: str) -> None:
        self._log.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {message}\n")

    def close(self) -> None:
        os.close(self._metrics_fd)
        self._log.close()
