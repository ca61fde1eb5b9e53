"""Job state in SQLite: WAL, a busy timeout, ``BEGIN IMMEDIATE`` for every write.

The manager is the only writer. Rows are also kept in memory, so reads (``GET /api/jobs`` under load) never touch
the disk. Every write takes the next value of one global revision counter; the SSE stream uses it to send each
job's latest state exactly once (see ``app/jobs/cursor.py``). Deleted jobs leave a tombstone with its revision.
The connection is opened by :meth:`JobStore.open`, called in the server's lifespan, so never before a fork.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

ACTIVE = ("queued", "running", "stopping")
STATUSES = ("queued", "running", "stopping", "stopped", "completed", "failed", "interrupted")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    status TEXT NOT NULL,
    config TEXT NOT NULL,
    grp TEXT,
    run_dir TEXT NOT NULL,
    read_only INTEGER NOT NULL DEFAULT 0,
    created REAL NOT NULL,
    started REAL,
    finished REAL,
    pid INTEGER,
    pid_start TEXT,
    exit_code INTEGER,
    error TEXT,
    resume INTEGER NOT NULL DEFAULT 0,
    attempts INTEGER NOT NULL DEFAULT 0,
    control TEXT,
    progress TEXT,
    last_metrics TEXT,
    rev INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS tombstones (id TEXT PRIMARY KEY, rev INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS counters (name TEXT PRIMARY KEY, value INTEGER NOT NULL);
"""

_JSON_COLUMNS = ("config", "control", "progress", "last_metrics")


@dataclass
class JobRow:
    id: str
    status: str
    config: dict[str, Any]
    run_dir: str
    created: float
    grp: str | None = None
    read_only: bool = False
    started: float | None = None
    finished: float | None = None
    pid: int | None = None
    pid_start: str | None = None
    exit_code: int | None = None
    error: str | None = None
    resume: bool = False
    attempts: int = 0
    control: dict[str, Any] | None = None
    progress: dict[str, Any] = field(default_factory=dict)
    last_metrics: dict[str, Any] = field(default_factory=dict)
    rev: int = 0


_COLUMNS = tuple(f.name for f in fields(JobRow))


def _encode(row: JobRow) -> tuple[Any, ...]:
    values = asdict(row)
    return tuple(json.dumps(values[c]) if c in _JSON_COLUMNS else values[c] for c in _COLUMNS)


def _decode(record: sqlite3.Row) -> JobRow:
    values = {c: record[c] for c in _COLUMNS}
    for c in _JSON_COLUMNS:
        values[c] = json.loads(values[c]) if values[c] is not None else None
    values["read_only"] = bool(values["read_only"])
    values["resume"] = bool(values["resume"])
    values["progress"] = values["progress"] or {}
    values["last_metrics"] = values["last_metrics"] or {}
    return JobRow(**values)


class JobStore:
    def __init__(self, path: Path):
        self.path = path
        self._conn: sqlite3.Connection | None = None
        self.rows: dict[str, JobRow] = {}
        self.tombstones: dict[str, int] = {}
        self.rev = 0

    def open(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        conn = sqlite3.connect(self.path, timeout=10.0, isolation_level=None)
        conn.row_factory = sqlite3.Row
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA busy_timeout=10000")
        conn.execute("PRAGMA synchronous=NORMAL")
        conn.executescript(_SCHEMA)
        self._conn = conn
        self.rows = {r["id"]: _decode(r) for r in conn.execute("SELECT * FROM jobs ORDER BY created, id")}
        self.tombstones = {r["id"]: r["rev"] for r in conn.execute("SELECT id, rev FROM tombstones")}
        found = conn.execute("SELECT value FROM counters WHERE name = 'rev'").fetchone()
        self.rev = found["value"] if found else 0

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    @contextmanager
    def _write(self, count: int = 1) -> Iterator[tuple[sqlite3.Connection, int]]:
        """One ``BEGIN IMMEDIATE`` transaction that takes the next ``count`` revisions (yields the first)."""
        assert self._conn is not None, "JobStore.open() first"
        conn = self._conn
        conn.execute("BEGIN IMMEDIATE")
        try:
            first = self.rev + 1
            conn.execute(
                "INSERT INTO counters(name, value) VALUES ('rev', ?) "
                "ON CONFLICT(name) DO UPDATE SET value = excluded.value", (self.rev + count,))
            yield conn, first
            conn.execute("COMMIT")
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        self.rev += count

    def insert(self, row: JobRow) -> JobRow:
        with self._write() as (conn, rev):
            row.rev = rev
            placeholders = ", ".join("?" for _ in _COLUMNS)
            conn.execute(f"INSERT OR REPLACE INTO jobs ({', '.join(_COLUMNS)}) VALUES ({placeholders})",
                         _encode(row))
            conn.execute("DELETE FROM tombstones WHERE id = ?", (row.id,))
        self.rows[row.id] = row
        self.tombstones.pop(row.id, None)
        return row

    def insert_many(self, rows: list[JobRow]) -> list[JobRow]:
        with self._write(len(rows)) as (conn, first):
            placeholders = ", ".join("?" for _ in _COLUMNS)
            for i, row in enumerate(rows):
                row.rev = first + i
                conn.execute(f"INSERT INTO jobs ({', '.join(_COLUMNS)}) VALUES ({placeholders})", _encode(row))
        for row in rows:
            self.rows[row.id] = row
        return rows

    def update(self, job_id: str, **changes: Any) -> JobRow:
        current = self.rows[job_id]
        unknown = set(changes) - set(_COLUMNS)
        if unknown:
            raise KeyError(f"unknown job columns {sorted(unknown)}")
        updated = JobRow(**{**asdict(current), **changes})
        with self._write() as (conn, rev):
            updated.rev = rev
            encoded = dict(zip(_COLUMNS, _encode(updated)))
            names = [c for c in _COLUMNS if c != "id"]
            conn.execute(f"UPDATE jobs SET {', '.join(f'{c} = ?' for c in names)} WHERE id = ?",
                         [encoded[c] for c in names] + [job_id])
        self.rows[job_id] = updated
        return updated

    def delete(self, job_id: str) -> None:
        with self._write() as (conn, rev):
            conn.execute("DELETE FROM jobs WHERE id = ?", (job_id,))
            conn.execute("INSERT OR REPLACE INTO tombstones(id, rev) VALUES (?, ?)", (job_id, rev))
        self.rows.pop(job_id, None)
        self.tombstones[job_id] = rev

    def changed_since(self, rev: int, ids: set[str] | None = None) -> list[tuple[int, str, JobRow | None]]:
        """(revision, id, row or None if deleted) of every job changed after ``rev``, oldest change first."""
        out: list[tuple[int, str, JobRow | None]] = []
        for job_id, row in self.rows.items():
            if row.rev > rev and (ids is None or job_id in ids):
                out.append((row.rev, job_id, row))
        for job_id, tomb_rev in self.tombstones.items():
            if tomb_rev > rev and (ids is None or job_id in ids):
                out.append((tomb_rev, job_id, None))
        out.sort(key=lambda item: item[0])
        return out
