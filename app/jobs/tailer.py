"""Tailing ``metrics.jsonl``: one tailer per job, shared by every client, reading only the bytes appended.

A :class:`MetricsTail` keeps the byte offset it has parsed up to, the recent records in memory, and the byte
offset of every record, so a client asking for old records costs one seek, never a re-read of the whole file.
The :class:`MetricsHub` polls the tails of running and watched jobs (one ``stat`` each per interval) and wakes
every waiting SSE stream when anything changed.
"""

from __future__ import annotations

import asyncio
import bisect
import json
import os
from array import array
from collections import OrderedDict
from pathlib import Path
from typing import Any

METRICS_FILE = "metrics.jsonl"


class MetricsTail:
    def __init__(self, run_dir: Path, keep: int = 2048):
        self.path = Path(run_dir) / METRICS_FILE
        self.keep = keep
        self._reset()

    def _reset(self) -> None:
        self.offset = 0  # bytes read so far (parsed lines plus the partial last line)
        self._partial = b""
        self._inode: int | None = None
        self.recent: list[dict[str, Any]] = []  # the newest records (between keep and 2 * keep of them)
        self._seqs = array("q")  # 16 bytes per record for the whole file: seq and byte offset of its line
        self._starts = array("q")
        self.last_by_kind: dict[str, dict[str, Any]] = {}
        self.last_seq = 0
        self.max_step = 0
        self.generation = 0  # bumps when the file was replaced or truncated

    def poll(self) -> list[dict[str, Any]]:
        """Parse what was appended since the last call; returns the new records."""
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            return []
        if (self._inode is not None and st.st_ino != self._inode) or st.st_size < self.offset:
            generation = self.generation + 1
            self._reset()
            self.generation = generation
        self._inode = st.st_ino
        if st.st_size == self.offset:
            return []
        with open(self.path, "rb") as f:
            f.seek(self.offset)
            data = f.read(st.st_size - self.offset)
        line_start = self.offset - len(self._partial)
        self.offset += len(data)
        lines = (self._partial + data).split(b"\n")
        self._partial = lines.pop()  # b"" when the data ended with a newline; else a half-written line
        new: list[dict[str, Any]] = []
        for line in lines:
            start, line_start = line_start, line_start + len(line) + 1
            record = _parse(line)
            if record is None or record["seq"] <= self.last_seq:
                continue
            self._seqs.append(record["seq"])
            self._starts.append(start)
            self.recent.append(record)
            if len(self.recent) >= 2 * self.keep:
                del self.recent[: -self.keep]
            self.last_seq = record["seq"]
            self.last_by_kind[record["kind"]] = record
            step = record.get("step")
            if isinstance(step, int) and step > self.max_step:
                self.max_step = step
            new.append(record)
        return new

    def since(self, after: int, limit: int | None = None) -> list[dict[str, Any]]:
        """Records with ``seq > after`` (parsed so far), oldest first, at most ``limit``."""
        if after >= self.last_seq:
            return []
        i = bisect.bisect_right(self._seqs, after)
        if i >= len(self._seqs):
            return []
        first_recent = len(self._seqs) - len(self.recent)
        if i >= first_recent:
            j = i - first_recent
            return self.recent[j: j + limit] if limit is not None else self.recent[j:]
        out: list[dict[str, Any]] = []
        with open(self.path, "rb") as f:
            f.seek(self._starts[i])
            while f.tell() < self.offset - len(self._partial):
                record = _parse(f.readline())
                if record is not None and record["seq"] > after:
                    out.append(record)
                    if limit is not None and len(out) >= limit:
                        break
        return out


def _parse(line: bytes) -> dict[str, Any] | None:
    try:
        record = json.loads(line)
    except ValueError:
        return None
    if not isinstance(record, dict) or not isinstance(record.get("seq"), int) or "kind" not in record:
        return None
    return record


class MetricsHub:
    """The job id -> tail map, the poll loop, and a broadcast that wakes waiting streams."""

    def __init__(self, poll_interval_s: float = 0.1, max_idle_tails: int = 64):
        self.poll_interval_s = poll_interval_s
        self.max_idle_tails = max_idle_tails
        self._tails: OrderedDict[str, MetricsTail] = OrderedDict()
        self._run_dirs: dict[str, Path] = {}
        self._active: set[str] = set()  # running jobs: polled whether or not anyone watches
        self._watchers: dict[str, int] = {}
        self.version = 0
        self._changed = asyncio.Event()

    def register(self, job_id: str, run_dir: Path | str) -> None:
        self._run_dirs[job_id] = Path(run_dir)

    def tail(self, job_id: str) -> MetricsTail:
        tail = self._tails.get(job_id)
        if tail is None:
            tail = MetricsTail(self._run_dirs[job_id])
            tail.poll()
            self._tails[job_id] = tail
            self._evict()
        else:
            self._tails.move_to_end(job_id)
        return tail

    def forget(self, job_id: str) -> None:
        self._tails.pop(job_id, None)
        self._run_dirs.pop(job_id, None)
        self._active.discard(job_id)
        self._watchers.pop(job_id, None)
        self.notify()

    def set_active(self, job_id: str, active: bool) -> None:
        (self._active.add if active else self._active.discard)(job_id)

    def watch(self, job_id: str) -> None:
        self._watchers[job_id] = self._watchers.get(job_id, 0) + 1

    def unwatch(self, job_id: str) -> None:
        left = self._watchers.get(job_id, 0) - 1
        if left > 0:
            self._watchers[job_id] = left
        else:
            self._watchers.pop(job_id, None)

    def _evict(self) -> None:
        idle = [j for j in self._tails if j not in self._active and j not in self._watchers]
        for job_id in idle[: max(0, len(idle) - self.max_idle_tails)]:
            del self._tails[job_id]

    def notify(self) -> None:
        self.version += 1
        changed, self._changed = self._changed, asyncio.Event()
        changed.set()

    async def wait(self, version: int, timeout: float) -> None:
        """Return when anything changed after ``version`` was read, or after ``timeout`` seconds."""
        if self.version != version:
            return
        try:
            await asyncio.wait_for(self._changed.wait(), timeout)
        except asyncio.TimeoutError:
            pass

    def poll_once(self) -> bool:
        changed = False
        for job_id in list(self._active | set(self._watchers)):
            if job_id in self._run_dirs and self.tail(job_id).poll():
                changed = True
        if changed:
            self.notify()
        return changed

    async def run(self) -> None:
        while True:
            try:
                self.poll_once()
            except OSError:
                pass  # a run folder deleted under us; the next poll sees it gone
            await asyncio.sleep(self.poll_interval_s)
