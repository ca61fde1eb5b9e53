"""Stop, resume, SIGKILL, server restarts and live changes, with real worker processes."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path


def _alive(pid: int) -> bool:
    """Running (not gone, not a zombie waiting for a reaper)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rfind(")") + 2] not in "ZX"


def _seqs_strictly_increase(records):
    seqs = [r["seq"] for r in records]
    assert seqs == sorted(set(seqs)), "duplicate or out-of-order seq"
    assert seqs == list(range(1, len(seqs) + 1)), "a gap in seq"


def test_stop_leaves_a_final_checkpoint_and_resume_continues(server, long_run):
    job = server.create(**long_run)
    job_id = job["id"]
    try:
        server.wait_record(job_id, "checkpoint")
        assert server.client.post(f"/api/jobs/{job_id}/resume").status_code == 409  # running
        assert server.client.delete(f"/api/jobs/{job_id}").status_code == 409  # running
        t0 = time.monotonic()
        r = server.client.post(f"/api/jobs/{job_id}/stop")
        assert r.status_code == 200 and r.json()["status"] in ("stopping", "stopped")
        stopped = server.wait_status(job_id, ("stopped", "failed"), timeout=10)
        assert stopped["status"] == "stopped" and time.monotonic() - t0 < 10
        records = server.metrics(job_id)
        final = records[-1]
        assert final["kind"] == "status" and final["status"] == "stopped"
        steps = [c["step"] for c in server.client.get(f"/api/jobs/{job_id}/checkpoints").json()]
        assert steps[-1] == final["step"] == stopped["progress"]["step"]
        assert server.client.post(f"/api/jobs/{job_id}/stop").status_code == 409  # already stopped

        r = server.client.post(f"/api/jobs/{job_id}/resume")
        assert r.status_code == 200 and r.json()["status"] in ("queued", "running")
        restart = server.wait_record(job_id, "status", after=final["seq"], status="running")
        assert restart["seq"] == final["seq"] + 1 and restart["step"] == final["step"]
        assert server.job(job_id)["attempts"] == 2
        _seqs_strictly_increase(server.metrics(job_id))
    finally:
        server.stop_and_wait(job_id)
    r = server.client.delete(f"/api/jobs/{job_id}")
    assert r.status_code == 204
    assert server.client.get(f"/api/jobs/{job_id}").status_code == 404
    assert not (server.data_dir / "jobs" / job_id).exists()


def test_sigkill_of_a_worker_ends_failed_keeping_metrics_and_checkpoints(server, long_run):
    job_id = server.create(**long_run)["id"]
    try:
        server.wait_record(job_id, "checkpoint")
        before = server.metrics(job_id)
        os.killpg(server.worker_pid(job_id), signal.SIGKILL)
        failed = server.wait_status(job_id, ("failed", "stopped", "completed"), timeout=15)
        assert failed["status"] == "failed" and "signal 9" in failed["error"]
        after = server.metrics(job_id)
        assert after[: len(before)] == before and after[-1]["kind"] != "status"
        assert server.client.get(f"/api/jobs/{job_id}/checkpoints").json()
        r = server.client.post(f"/api/jobs/{job_id}/resume")  # from the last checkpoint before the kill
        assert r.status_code == 200, r.text
        server.wait_record(job_id, "status", after=after[-1]["seq"], status="running")
    finally:
        server.stop_and_wait(job_id)
    assert server.job(job_id)["status"] == "stopped"
    _seqs_strictly_increase(server.metrics(job_id))


def test_server_restart_mid_run_ends_interrupted_and_resume_continues(make_server, long_run, tmp_path):
    data_dir = tmp_path / "data"
    srv = make_server(data_dir, VDFP_MAX_JOBS="1").start()
    job_id = srv.create(**long_run)["id"]
    srv.wait_record(job_id, "checkpoint")

    # A crash of the server: its worker lives on (own session); the next server stops it and says interrupted.
    worker = srv.worker_pid(job_id)
    srv.stop(signal.SIGKILL)
    assert _alive(worker)
    srv = make_server(data_dir, VDFP_MAX_JOBS="1").start()
    job = srv.job(job_id)
    assert job["status"] == "interrupted" and not _alive(worker)
    last = srv.metrics(job_id)[-1]
    # The latest checkpoint before resuming (the resumed worker soon writes newer ones).
    latest = srv.client.get(f"/api/jobs/{job_id}/checkpoints").json()[-1]["step"]
    assert srv.client.post(f"/api/jobs/{job_id}/resume").status_code == 200
    resumed = srv.wait_record(job_id, "status", after=last["seq"], status="running")
    assert resumed["step"] == latest

    # A clean shutdown: the worker writes a final checkpoint, and the job is interrupted after the restart.
    assert srv.stop(signal.SIGTERM) in (0, -signal.SIGTERM)  # uvicorn re-raises the signal it handled
    srv = make_server(data_dir, VDFP_MAX_JOBS="1").start()
    job = srv.job(job_id)
    assert job["status"] == "interrupted" and job["attempts"] == 2
    records = srv.metrics(job_id)
    assert records[-1]["kind"] == "status" and records[-1]["status"] == "stopped"
    assert [r for r in records if r["kind"] == "checkpoint"][-1]["step"] == records[-1]["step"]  # final one
    assert srv.client.get(f"/api/jobs/{job_id}/checkpoints").json()[-1]["step"] == records[-1]["step"]
    _seqs_strictly_increase(records)


def test_live_beta_change_reaches_the_worker(server, long_run):
    job_id = server.create(**long_run)["id"]
    try:
        server.wait_record(job_id, "train")
        r = server.client.patch(f"/api/jobs/{job_id}", json={"beta": 5.0})
        assert r.status_code == 200, r.text
        assert r.json()["control"] == {"beta": 5.0}
        record = server.wait_record(job_id, "control", beta=5.0, timeout=20)
        r = server.client.patch(f"/api/jobs/{job_id}", json={"clip": None})
        assert r.status_code == 200 and r.json()["control"] == {"beta": 5.0, "clip": None}
        later = server.wait_record(job_id, "control", after=record["seq"], timeout=20)
        assert later["clip"] is None and "beta" not in later
    finally:
        server.stop_and_wait(job_id)
    assert server.client.patch(f"/api/jobs/{job_id}", json={"beta": 2.0}).status_code == 409


def test_a_worker_ignoring_sigterm_is_killed_and_the_queue_moves_on(make_server, long_run, tiny):
    srv = make_server(VDFP_MAX_JOBS="1", VDFP_STOP_GRACE="1").start()
    job_id = srv.create(**long_run)["id"]
    waiting = srv.create(**tiny)["id"]
    srv.wait_record(job_id, "status", status="running")
    assert srv.job(waiting)["status"] == "queued"  # one slot, taken
    pid = srv.worker_pid(job_id)
    os.kill(pid, signal.SIGSTOP)  # a hung worker: SIGTERM stays pending, only SIGKILL ends it
    try:
        assert srv.client.post(f"/api/jobs/{job_id}/stop").json()["status"] == "stopping"
        job = srv.wait_status(job_id, ("stopped", "failed"), timeout=10)
    finally:
        if _alive(pid):
            os.kill(pid, signal.SIGCONT)
    assert job["status"] == "stopped" and job["exit_code"] == -signal.SIGKILL
    assert srv.wait_status(waiting, ("running", "completed"), timeout=10)["attempts"] == 1  # the freed slot
