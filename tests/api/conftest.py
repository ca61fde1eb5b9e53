"""A real uvicorn server in a subprocess (free port, data directory in a tmp dir) and real worker processes.

``server``: shared by the tests that train (two job slots). ``idle_server``: ``VDFP_MAX_JOBS=0``, so jobs stay
queued and never use the CPU (bad-request battery, schemathesis). ``make_server``: a private server for tests
that restart it or change its settings. Every server is stopped at the end, and any worker process still
running from its data directory is killed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from live_server import free_port, start_uvicorn, stop_uvicorn, wait_for

# Seconds, not minutes: 300 steps of InvertedPendulum with tiny schedules, a checkpoint every 100 steps.
TINY: dict[str, Any] = {
    "env": "InvertedPendulum-v5", "steps": 300, "collect_steps": 50, "pretrain_steps": 50, "max_length": 64,
    "batch_size": 16, "eval_every": 0, "checkpoint_every": 100, "log_every": 50,
}
# Runs until stopped (a checkpoint every 100 steps, so one exists within seconds).
LONG: dict[str, Any] = {**TINY, "steps": 1_000_000}


def _worker_pids(data_dir: Path) -> list[int]:
    """Processes whose command line mentions this data directory (the workers of its jobs)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes().decode(errors="replace")
            except OSError:
                continue
            if str(data_dir) in cmdline and "vdfp" in cmdline and int(entry.name) != os.getpid():
                pids.append(int(entry.name))
    return pids


class Server:
    def __init__(self, data_dir: Path, **env: str):
        self.data_dir = data_dir
        self.env = {k: str(v) for k, v in env.items()}
        self.proc: subprocess.Popen[bytes] | None = None
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.client = httpx.Client(base_url=self.url, timeout=30)

    def start(self) -> Server:
        # Workers at the normal priority: on a machine shared with other test runs, nice 10 starves them.
        env = {"VDFP_REPO_DEMOS": "0", "VDFP_VIEWER": "0", "VDFP_WORKER_NICE": "0", **self.env}
        self.proc, _ = start_uvicorn(self.data_dir, self.data_dir.parent / f"server-{self.data_dir.name}.log", env,
                                     port=self.port)
        return self

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 30) -> int | None:
        if self.proc is None:
            return None
        code = stop_uvicorn(self.proc, sig, timeout)
        self.proc = None
        return code

    def close(self) -> None:
        self.stop()
        for pid in _worker_pids(self.data_dir):
            try:
                os.killpg(pid, signal.SIGKILL)
            except OSError:
                pass
        self.client.close()

    # -- helpers over the API ----------------------------------------------------------------------------

    def create(self, **config: Any) -> dict[str, Any]:
        r = self.client.post("/api/jobs", json=config)
        assert r.status_code == 201, r.text
        return r.json()

    def job(self, job_id: str) -> dict[str, Any]:
        r = self.client.get(f"/api/jobs/{job_id}")
        assert r.status_code == 200, r.text
        return r.json()

    def metrics(self, job_id: str, after: int = 0) -> list[dict[str, Any]]:
        r = self.client.get(f"/api/jobs/{job_id}/metrics", params={"after": after})
        assert r.status_code == 200, r.text
        return r.json()

    def wait_status(self, job_id: str, statuses: str | tuple[str, ...], timeout: float = 90) -> dict[str, Any]:
        wanted = (statuses,) if isinstance(statuses, str) else statuses
        return wait_for(lambda: (j := self.job(job_id))["status"] in wanted and j, timeout,
                        f"job {job_id} to be {wanted} (is {self.job(job_id)['status']})", interval=0.2)

    def wait_record(self, job_id: str, kind: str, timeout: float = 60, after: int = 0,
                    **match: Any) -> dict[str, Any]:
        def found() -> dict[str, Any] | None:
            for record in self.metrics(job_id, after):
                if record["kind"] == kind and all(record.get(k) == v for k, v in match.items()):
                    return record
            return None

        return wait_for(found, timeout, f"a {kind} record {match or ''} of job {job_id}", interval=0.2)

    def worker_pid(self, job_id: str) -> int:
        pids = [p for p in _worker_pids(self.data_dir / "jobs" / job_id)]
        assert len(pids) == 1, pids
        return pids[0]

    def stop_and_wait(self, job_id: str) -> None:
        """Best-effort clean-up for a test's long job, so that it frees its slot."""
        r = self.client.post(f"/api/jobs/{job_id}/stop")
        if r.status_code == 200:
            self.wait_status(job_id, ("stopped", "completed", "failed"), timeout=30)


class EventReader:
    """Server-Sent Events parsed from one streaming response; ``until`` may be called again to read on."""

    def __init__(self, response: httpx.Response):
        self.response = response
        self.lines = response.iter_lines()

    def until(self, done: Callable[[list[dict[str, Any]]], bool], timeout: float = 30) -> list[dict[str, Any]]:
        """The events read by this call, up to the first point where ``done(events)`` holds."""
        events: list[dict[str, Any]] = []
        current: dict[str, Any] = {}
        deadline = time.monotonic() + timeout
        for line in self.lines:
            if time.monotonic() > deadline:
                raise AssertionError(f"SSE: timed out after {timeout} s with {len(events)} events")
            if line == "":
                if "data" in current:
                    current["json"] = json.loads(current["data"])
                    events.append(current)
                    if done(events):
                        return events
                current = {}
            elif not line.startswith(":"):  # ": ping" comments keep the stream open
                name, _, value = line.partition(":")
                current[name] = value[1:] if value.startswith(" ") else value
        raise AssertionError("SSE: the stream ended")


_readers: dict[int, EventReader] = {}


def read_sse(response: httpx.Response, done: Callable[[list[dict[str, Any]]], bool],
             timeout: float = 30) -> list[dict[str, Any]]:
    reader = _readers.get(id(response))
    if reader is None or reader.response is not response:
        reader = _readers[id(response)] = EventReader(response)
    return reader.until(done, timeout)


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    srv = Server(tmp_path_factory.mktemp("api") / "data", VDFP_MAX_JOBS="2", VDFP_STOP_GRACE="10").start()
    yield srv
    srv.close()


@pytest.fixture(scope="session")
def idle_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    data_dir = tmp_path_factory.mktemp("idle") / "data"
    demo = data_dir / "demo" / "pendulum"
    demo.mkdir(parents=True)
    (demo / "config.json").write_text(json.dumps(TINY))
    (demo / "metrics.jsonl").write_text(
        "".join(json.dumps({"seq": i + 1, "kind": "train", "step": 50 * (i + 1), "time": 0.0, "sps": 100.0})
                + "\n" for i in range(6)))
    srv = Server(data_dir, VDFP_MAX_JOBS="0").start()
    yield srv
    srv.close()


@pytest.fixture
def make_server(tmp_path: Path) -> Iterator[Callable[..., Server]]:
    made: list[Server] = []

    def make(data_dir: Path | None = None, **env: str) -> Server:
        srv = Server(data_dir or tmp_path / "data", **env)
        (data_dir or tmp_path / "data").mkdir(parents=True, exist_ok=True)
        made.append(srv)
        return srv

    yield make
    for srv in made:
        srv.close()


@pytest.fixture(scope="session")
def completed_job(server: Server) -> dict[str, Any]:
    """One tiny VD-DDPG job run to the end (shared by the tests that read a finished run)."""
    job = server.create(**TINY, seed=1)
    return server.wait_status(job["id"], "completed")


@pytest.fixture
def tiny() -> dict[str, Any]:
    return dict(TINY)


@pytest.fixture
def long_run() -> dict[str, Any]:
    return dict(LONG)


@pytest.fixture
def sse() -> Callable[..., list[dict[str, Any]]]:
    return read_sse
