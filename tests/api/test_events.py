"""The multiplexed SSE stream: metrics of several jobs, job-state events, and Last-Event-ID resumption."""

from __future__ import annotations

import json
import signal
import time

import httpx


def _metric_seqs(events, job_id):
    return [e["json"]["seq"] for e in events if e.get("event") == "metric" and e["json"]["job"] == job_id]


def test_sse_resumes_from_last_event_id_without_loss_or_duplicates(server, long_run, sse, request):
    live = server.create(**long_run)["id"]
    done = request.getfixturevalue("completed_job")["id"]  # runs beside the live job
    url = f"{server.url}/api/events"
    try:
        server.wait_record(live, "train")
        with httpx.stream("GET", url, params={"jobs": f"{live},{done}"}, timeout=30) as r:
            assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
            first = sse(r, lambda ev: len(_metric_seqs(ev, live)) >= 3 and len(_metric_seqs(ev, done)) >= 5)
        jobs_seen = {e["json"]["id"] for e in first if e["event"] == "job"}
        assert jobs_seen == {live, done}
        last_id = first[-1]["id"]
        seen = server.metrics(live)[-1]["seq"]
        server.wait_record(live, "train", after=seen)  # more records were written while disconnected

        total_done = len(server.metrics(done))
        with httpx.stream("GET", url, params={"jobs": f"{live},{done}"}, headers={"Last-Event-ID": last_id},
                          timeout=30) as r:
            second = sse(r, lambda ev: (_metric_seqs(first + ev, live) or [0])[-1] > seen
                         and len(_metric_seqs(first + ev, done)) == total_done)
        for job_id in (live, done):
            seqs = _metric_seqs(first + second, job_id)
            assert seqs == list(range(1, seqs[-1] + 1)), f"lost or repeated records of {job_id}"
        assert all(json.loads(e["data"])["job"] in (live, done) for e in second if e["event"] == "metric")
    finally:
        server.stop_and_wait(live)


def test_job_events_follow_status_changes(idle_server, tiny, sse):
    srv = idle_server
    with httpx.stream("GET", f"{srv.url}/api/events", timeout=30) as r:
        initial = sse(r, lambda ev: any(e["json"].get("id") == "demo-pendulum" for e in ev))
        job_id = srv.create(**tiny)["id"]
        assert srv.client.post(f"/api/jobs/{job_id}/stop").status_code == 200
        events = sse(r, lambda ev: any(e["json"].get("id") == job_id and e["json"]["status"] == "stopped"
                                       for e in ev))
    mine = [e["json"]["status"] for e in events if e["json"].get("id") == job_id]
    assert mine[-1] == "stopped" and set(mine) <= {"queued", "stopped"}
    assert srv.client.delete(f"/api/jobs/{job_id}").status_code == 204
    with httpx.stream("GET", f"{srv.url}/api/events", params={"cursor": events[-1]["id"]}, timeout=30) as r:
        after = sse(r, lambda ev: any(e["event"] == "job_deleted" for e in ev))
    assert [(e["event"], e["json"]["id"]) for e in after] == [("job_deleted", job_id)]  # nothing sent twice
    assert initial[0]["id"].startswith("@")


def test_bad_stream_requests_name_the_field(idle_server):
    c = idle_server.client
    r = c.get("/api/events", params={"jobs": "nosuchjob"})
    assert r.status_code == 404 and r.json()["detail"][0]["loc"] == ["query", "jobs"]
    r = c.get("/api/events", headers={"Last-Event-ID": "garbage"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["header", "last-event-id"]
    r = c.get("/api/events", params={"jobs": ",".join(f"j{i}" for i in range(65))})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "jobs"]


def test_stream_sends_heartbeats_and_ends_on_shutdown(make_server):
    srv = make_server(VDFP_MAX_JOBS="0", VDFP_SSE_PING="0.2").start()
    with httpx.stream("GET", f"{srv.url}/api/events", timeout=30) as r:
        lines = r.iter_lines()
        pings = 0
        for line in lines:
            pings += line.startswith(":")
            if pings >= 2:
                break
        t0 = time.monotonic()
        srv.proc.send_signal(signal.SIGTERM)
        rest = list(lines)  # returns when the server closes the stream
    assert pings >= 2 and time.monotonic() - t0 < 10
    assert srv.proc.wait(10) in (0, -signal.SIGTERM)
    assert not any(line.startswith("event: metric") for line in rest)
