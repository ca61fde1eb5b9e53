"""A real ``uvicorn app.main:app`` in a subprocess, shared by the API, dashboard and viewer tests.

The server runs on a free loopback port in its own session, with its output in a log file; ``stop`` sends a
signal (SIGTERM lets the app stop its workers, which checkpoint) and, if the server does not exit, kills it.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate: Callable[[], Any], timeout: float, what: str, interval: float = 0.1) -> Any:
    """The first truthy value of ``predicate()``; AssertionError after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(interval)


def start_uvicorn(data_dir: Path, log: Path, env: dict[str, str], port: int | None = None,
                  timeout: float = 60) -> tuple[subprocess.Popen[bytes], str]:
    """Start the server with ``VDFP_DATA_DIR=data_dir`` and ``env``; returns (process, base URL) once
    ``/api/health`` answers."""
    port = port or free_port()
    full_env = {**os.environ, "VDFP_DATA_DIR": str(data_dir), **env}
    with open(log, "ab") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "uvicorn", "app.main:app", "--host", "127.0.0.1", "--port", str(port),
             "--log-level", "warning"],
            cwd=REPO, env=full_env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}"

    def healthy() -> bool:
        if proc.poll() is not None:
            raise AssertionError(f"server exited with {proc.returncode}:\n{log.read_text()[-3000:]}")
        try:
            with urllib.request.urlopen(url + "/api/health", timeout=2) as r:
                return r.status == 200
        except OSError:
            return False

    try:
        wait_for(healthy, timeout, "the server to answer /api/health", interval=0.2)
    except AssertionError:
        stop_uvicorn(proc)
        raise
    return proc, url


def stop_uvicorn(proc: subprocess.Popen[bytes], sig: int = signal.SIGTERM, timeout: float = 30) -> int:
    """Send ``sig``, wait up to ``timeout`` s, then kill the server's process group; returns the exit code."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # workers have sessions of their own and are not in this group
    except ProcessLookupError:
        pass
    return proc.wait(timeout=10)
