"""A job's worker process, seen from the server: how it is started, signalled, and recognised later.

The worker is exactly ``python -m vdfp train --config <run>/config.json --out <run> --no-progress [--resume]``
(docs/contracts.md), in its own session so that a signal to its process group reaches it and nothing else, on
one thread (``OMP_NUM_THREADS=1``), at a lower priority than the server, with its output in ``worker.log``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from ..settings import REPO_ROOT
from .tailer import METRICS_FILE

WORKER_LOG = "worker.log"


def has_run(run_dir: Path) -> bool:
    """True once a worker has written to the run folder (a new start must then be a ``--resume``)."""
    return (run_dir / METRICS_FILE).exists()


def resumable_checkpoint(run_dir: Path) -> Any:
    from vdfp.checkpoint import latest_checkpoint

    return latest_checkpoint(run_dir, resumable=True)


def spawn_worker(run_dir: Path, nice: int = 0) -> subprocess.Popen[bytes]:
    """Start the worker of ``run_dir``; a run folder that ran before continues from its latest checkpoint."""
    cmd = [sys.executable, "-m", "vdfp", "train", "--config", str(run_dir / "config.json"),
           "--out", str(run_dir), "--no-progress"]
    if has_run(run_dir):
        cmd.append("--resume")
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get("PYTHONPATH")) if p)
    with open(run_dir / WORKER_LOG, "ab") as worker_log:
        proc = subprocess.Popen(cmd, cwd=run_dir, env=env, stdin=subprocess.DEVNULL, stdout=worker_log,
                                stderr=subprocess.STDOUT, start_new_session=True, close_fds=True)
    if nice:
        try:  # training is batch work: the server (API, streams, probes) keeps priority over it
            os.setpriority(os.PRIO_PROCESS, proc.pid, nice)
        except OSError:
            pass
    return proc


def proc_start_time(pid: int) -> str | None:
    """The kernel's start time of ``pid`` (field 22 of /proc/pid/stat), or None if gone or a zombie.

    Recorded at spawn, it tells a later server whether a pid is still that worker or a reused number."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rfind(")") + 2:].split()
    if fields[0] in ("Z", "X"):
        return None
    return fields[19]


def signal_group(pid: int, sig: int) -> None:
    try:
        os.killpg(pid, sig)  # start_new_session: the worker leads its own process group
    except (ProcessLookupError, PermissionError):
        pass


def log_tail(run_dir: Path, lines: int = 8) -> str:
    """The last lines of ``worker.log`` (why a worker failed)."""
    try:
        with open(run_dir / WORKER_LOG, "rb") as f:
            f.seek(max(0, f.seek(0, 2) - 4096))
            text = f.read().decode("utf-8", "replace")
    except OSError:
        return ""
    return "\n".join(text.strip().splitlines()[-lines:])
