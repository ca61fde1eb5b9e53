"""The job manager: one OS process per job, a cap on how many run, a queue for the rest, and honest states.

Every state change happens on the event loop thread (routes call these methods directly, the monitor runs as a
task), so no two changes interleave. A job's state comes only from what its process did:

- exit after ``stop`` -> ``stopped``; exit during server shutdown -> ``interrupted``;
- exit 0 with a final ``status: completed`` record -> ``completed``; any other exit (SIGKILL, a crash, exit 2
  for a bad configuration) -> ``failed`` with the exit status and the tail of ``worker.log``.

At start-up, jobs left ``running`` by an earlier server are reconciled: a worker that still lives (same pid and
kernel start time) is stopped with SIGTERM so it writes a final checkpoint, and every such job becomes
``interrupted`` (or ``stopped``, if a stop was pending; ``completed``, if it finished meanwhile). They resume from
their latest checkpoint with ``POST /api/jobs/{id}/resume``.
"""

from __future__ import annotations

import asyncio
import fcntl
import json
import logging
import signal
import subprocess
import time
import uuid
from pathlib import Path
from typing import IO, Any

from vdfp.config import TrainConfig

from ..settings import Settings
from .demo import find_demo_runs
from .store import JobRow, JobStore
from .tailer import MetricsHub
from .worker import has_run, log_tail, proc_start_time, resumable_checkpoint, signal_group, spawn_worker

log = logging.getLogger("vdfp.app.jobs")

PROGRESS_WRITE_INTERVAL_S = 1.0
TICK_S = 0.1


class JobNotFound(LookupError):
    pass


class JobConflict(RuntimeError):
    """The request does not fit the job's state (HTTP 409)."""


class JobManager:
    def __init__(self, settings: Settings, store: JobStore, hub: MetricsHub):
        self.settings = settings
        self.store = store
        self.hub = hub
        self._procs: dict[str, subprocess.Popen[bytes]] = {}
        self._kill_at: dict[str, float] = {}
        self._progress_written: dict[str, tuple[float, int]] = {}
        self._shutting_down = False
        self._lock: IO[str] | None = None

    # -- lifecycle ------------------------------------------------------------------------------------------

    def start(self) -> None:
        """Take the data directory, open the store, import the demo runs, reconcile what an earlier server left."""
        self.settings.jobs_dir.mkdir(parents=True, exist_ok=True)
        # One server per data directory: a second one would take the first one's workers for orphans.
        self._lock = open(self.settings.data_dir / "server.lock", "a")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            raise RuntimeError(f"another VDFP Lab server uses {self.settings.data_dir}") from None
        self.store.open()
        for row in self.store.rows.values():
            self.hub.register(row.id, row.run_dir)
        self._import_demos()
        self._reconcile()

    async def run(self) -> None:
        while True:
            try:
                self.tick()
            except Exception:  # the monitor must outlive any one bad job
                log.exception("job monitor tick failed")
            await asyncio.sleep(TICK_S)

    async def shutdown(self) -> None:
        """SIGTERM every worker (each writes a final checkpoint), wait the grace period, then SIGKILL."""
        self._shutting_down = True
        for pid in [p.pid for p in self._procs.values()]:
            signal_group(pid, signal.SIGTERM)
        deadline = time.monotonic() + self.settings.stop_grace_s
        while self._procs and time.monotonic() < deadline:
            self._reap()
            await asyncio.sleep(0.05)
        for proc in self._procs.values():
            signal_group(proc.pid, signal.SIGKILL)
        for proc in self._procs.values():
            proc.wait()
        self._reap()
        self.store.close()
        if self._lock is not None:
            self._lock.close()

    # -- reads ----------------------------------------------------------------------------------------------

    def get(self, job_id: str) -> JobRow:
        row = self.store.rows.get(job_id)
        if row is None:
            raise JobNotFound(job_id)
        return row

    def list(self) -> list[JobRow]:
        return list(self.store.rows.values())

    @property
    def running_count(self) -> int:
        return len(self._procs)

    # -- changes --------------------------------------------------------------------------------------------

    def create(self, configs: list[TrainConfig], group: str | None = None) -> list[JobRow]:
        rows = []
        now = time.time()
        for config in configs:
            job_id = uuid.uuid4().hex[:12]
            run_dir = self.settings.jobs_dir / job_id
            run_dir.mkdir(parents=True)
            resolved = config.resolved().model_dump(mode="json")
            tmp = run_dir / "config.json.tmp"
            tmp.write_text(json.dumps(resolved, indent=2))
            tmp.replace(run_dir / "config.json")
            rows.append(JobRow(id=job_id, status="queued", config=resolved, run_dir=str(run_dir), created=now,
                               grp=group, progress={"step": 0, "total": resolved["steps"]}))
        self.store.insert_many(rows)
        for row in rows:
            self.hub.register(row.id, row.run_dir)
        self.hub.notify()
        self._start_queued()
        return [self.store.rows[r.id] for r in rows]

    def stop(self, job_id: str) -> JobRow:
        row = self._writable(job_id)
        if row.status == "queued":
            return self._update(job_id, status="stopped", finished=time.time())
        if row.status != "running":
            raise JobConflict(f"job {job_id} is {row.status}; only queued or running jobs can be stopped")
        proc = self._procs.get(job_id)
        if proc is None:
            raise JobConflict(f"job {job_id} has no worker process")
        signal_group(proc.pid, signal.SIGTERM)
        self._kill_at[job_id] = time.monotonic() + self.settings.stop_grace_s
        return self._update(job_id, status="stopping")

    def resume(self, job_id: str) -> JobRow:
        row = self._writable(job_id)
        if row.status not in ("stopped", "interrupted", "failed"):
            raise JobConflict(
                f"job {job_id} is {row.status}; only stopped, interrupted or failed jobs can be resumed")
        if has_run(Path(row.run_dir)) and resumable_checkpoint(Path(row.run_dir)) is None:
            raise JobConflict(f"job {job_id} has no resumable checkpoint (it ended before its first one)")
        row = self._update(job_id, status="queued", resume=True, error=None, exit_code=None, finished=None)
        self._start_queued()
        return self.store.rows[job_id]

    def patch(self, job_id: str, changes: dict[str, Any]) -> JobRow:
        row = self._writable(job_id)
        if row.status != "running":
            raise JobConflict(f"job {job_id} is {row.status}; only a running job takes live changes")
        from vdfp.control import write_control

        control = {**(row.control or {}), **changes}
        write_control(Path(row.run_dir), **control)
        return self._update(job_id, control=control)

    def delete(self, job_id: str) -> Path | None:
        """Forget the job; returns the run folder for the caller to remove (off the event loop)."""
        row = self._writable(job_id)
        if row.status in ("running", "stopping"):
            raise JobConflict(f"job {job_id} is {row.status}; stop it before deleting it")
        self.store.delete(job_id)
        self.hub.forget(job_id)
        run_dir = Path(row.run_dir).resolve()
        return run_dir if run_dir.parent == self.settings.jobs_dir.resolve() else None

    # -- internals ------------------------------------------------------------------------------------------

    def _writable(self, job_id: str) -> JobRow:
        row = self.get(job_id)
        if row.read_only:
            raise JobConflict(f"job {job_id} is a read-only demo run")
        return row

    def _update(self, job_id: str, **changes: Any) -> JobRow:
        row = self.store.update(job_id, **changes)
        self.hub.notify()
        return row

    def tick(self) -> None:
        self._reap()
        now = time.monotonic()
        for job_id, kill_at in list(self._kill_at.items()):
            if now >= kill_at and job_id in self._procs:
                log.warning("job %s ignored SIGTERM for %.0f s; SIGKILL", job_id, self.settings.stop_grace_s)
                signal_group(self._procs[job_id].pid, signal.SIGKILL)
                del self._kill_at[job_id]
        self._start_queued()
        for job_id in list(self._procs):
            self._write_progress(job_id)

    def _reap(self) -> None:
        for job_id, proc in list(self._procs.items()):
            code = proc.poll()
            if code is not None:
                del self._procs[job_id]
                self._kill_at.pop(job_id, None)
                self.hub.set_active(job_id, False)
                self._finish(job_id, code)

    def _finish(self, job_id: str, code: int) -> None:
        row = self.store.rows.get(job_id)
        if row is None:
            return
        tail = self.hub.tail(job_id)
        tail.poll()
        final = tail.last_by_kind.get("status", {}).get("status")
        error = None
        if code == 0 and final == "completed":
            status = "completed"
        elif row.status == "stopping":
            status = "stopped"
        elif self._shutting_down:
            status = "interrupted"
        elif code == 0 and final == "stopped":
            status = "stopped"  # someone else sent the worker SIGTERM
        else:
            status = "failed"
            how = f"killed by signal {-code}" if code < 0 else f"exit status {code}"
            error = f"worker {how}"
            detail = log_tail(Path(row.run_dir))
            if detail:
                error += ": " + detail
        self._update(job_id, status=status, exit_code=code, error=error, finished=time.time(), pid=None,
                     pid_start=None, **self._progress_fields(row))
        self._progress_written.pop(job_id, None)

    def _start_queued(self) -> None:
        if self._shutting_down:
            return
        queued = sorted((r for r in self.store.rows.values() if r.status == "queued"),
                        key=lambda r: (r.created, r.rev))
        for row in queued:
            if len(self._procs) >= self.settings.max_jobs:
                break
            self._spawn(row)

    def _spawn(self, row: JobRow) -> None:
        try:
            proc = spawn_worker(Path(row.run_dir), nice=self.settings.worker_nice)
        except OSError as exc:
            self._update(row.id, status="failed", error=f"could not start the worker: {exc}",
                         finished=time.time())
            return
        self._procs[row.id] = proc
        self.hub.set_active(row.id, True)
        self._update(row.id, status="running", pid=proc.pid, pid_start=proc_start_time(proc.pid),
                     started=time.time(), finished=None, attempts=row.attempts + 1)

    def _progress_fields(self, row: JobRow) -> dict[str, Any]:
        tail = self.hub.tail(row.id)
        total = int(row.config.get("steps", 0))
        train = tail.last_by_kind.get("train", {})
        sps = train.get("sps") if isinstance(train.get("sps"), (int, float)) else None
        step = tail.max_step
        eta = (total - step) / sps if sps and row.id in self._procs and step < total else None
        return {"progress": {"step": step, "total": total, "sps": sps, "eta_s": eta},
                "last_metrics": dict(tail.last_by_kind)}

    def _write_progress(self, job_id: str) -> None:
        tail = self.hub.tail(job_id)
        written_at, seq = self._progress_written.get(job_id, (0.0, 0))
        now = time.monotonic()
        if tail.last_seq != seq and now - written_at >= PROGRESS_WRITE_INTERVAL_S:
            self._update(job_id, **self._progress_fields(self.store.rows[job_id]))
            self._progress_written[job_id] = (now, tail.last_seq)

    def _reconcile(self) -> None:
        stale = [r for r in self.store.rows.values() if r.status in ("running", "stopping")]
        alive = [r for r in stale if r.pid and r.pid_start and proc_start_time(r.pid) == r.pid_start]
        for row in alive:
            log.warning("job %s: worker %d outlived the previous server; stopping it", row.id, row.pid)
            signal_group(row.pid, signal.SIGTERM)
        deadline = time.monotonic() + self.settings.stop_grace_s
        while time.monotonic() < deadline and any(proc_start_time(r.pid) == r.pid_start for r in alive):
            time.sleep(0.05)
        for row in alive:
            if proc_start_time(row.pid) == row.pid_start:
                signal_group(row.pid, signal.SIGKILL)
        for row in stale:
            tail = self.hub.tail(row.id)
            tail.poll()
            final = tail.last_by_kind.get("status", {}).get("status")
            status = "completed" if final == "completed" else "stopped" if row.status == "stopping" else "interrupted"
            self._update(row.id, status=status, pid=None, pid_start=None, finished=time.time(),
                         **self._progress_fields(row))

    def _import_demos(self) -> None:
        """Demo run folders become read-only ``completed`` jobs; rows of vanished demo folders are dropped."""
        found = find_demo_runs(self.settings.demo_dirs)
        for row in [r for r in self.store.rows.values() if r.read_only and r.id not in found]:
            self.store.delete(row.id)
        for job_id, (run_dir, config, created) in found.items():
            current = self.store.rows.get(job_id)
            if current is not None and current.run_dir == str(run_dir) and current.config == config:
                continue
            self.hub.register(job_id, run_dir)
            row = JobRow(id=job_id, status="completed", config=config, run_dir=str(run_dir), created=created,
                         read_only=True, grp="demo")
            row.progress = {"step": 0, "total": int(config.get("steps", 0))}
            self.store.insert(row)
            self._update(job_id, **self._progress_fields(row))
