"""A job from POST to completed, its metrics and checkpoints, comparisons, and the value probe."""

from __future__ import annotations

import io
import zipfile


def test_job_runs_to_completed_with_metrics_and_checkpoints(server, completed_job):
    job_id = completed_job["id"]
    assert completed_job["progress"]["step"] == completed_job["progress"]["total"] == 300
    assert completed_job["last_metrics"]["status"]["status"] == "completed"
    assert completed_job["config"]["collect_steps"] == 50 and completed_job["attempts"] == 1
    records = server.metrics(job_id)
    seqs = [r["seq"] for r in records]
    assert seqs == list(range(1, len(seqs) + 1))
    assert {"status", "episode", "train", "checkpoint"} <= {r["kind"] for r in records}
    assert [r["seq"] for r in server.metrics(job_id, after=seqs[-3])] == seqs[-2:]

    ckpts = server.client.get(f"/api/jobs/{job_id}/checkpoints").json()
    assert [c["step"] for c in ckpts] == [100, 200, 300]
    assert ckpts[-1]["path"] == "ckpt/step_300" and ckpts[-1]["meta"]["algo"] == "vd-ddpg"
    r = server.client.get(ckpts[-1]["download"])
    assert r.status_code == 200 and r.headers["content-type"] == "application/zip"
    names = zipfile.ZipFile(io.BytesIO(r.content)).namelist()
    assert {"step_300/model.safetensors", "step_300/meta.json"} <= set(names)

    r = server.client.get(f"/api/jobs/{job_id}/checkpoints/250/download")
    assert r.status_code == 404 and r.json()["detail"][0]["loc"] == ["path", "step"]


def test_comparison_expands_algorithms_into_one_group(server, tiny):
    base = {**tiny, "steps": 150, "checkpoint_every": 0}  # only the final checkpoint
    r = server.client.post("/api/comparisons", json={"base": base, "algos": ["vd-ddpg", "ddpg"], "seeds": [3]})
    assert r.status_code == 201, r.text
    body = r.json()
    jobs = body["jobs"]
    assert sorted(j["config"]["algo"] for j in jobs) == ["ddpg", "vd-ddpg"]
    assert all(j["group"] == body["group"] and j["config"]["seed"] == 3 for j in jobs)
    shared = [{k: v for k, v in j["config"].items() if k not in ("algo", "lr_actor")} for j in jobs]
    assert shared[0] == shared[1]
    listed = server.client.get("/api/jobs", params={"group": body["group"]}).json()
    assert {j["id"] for j in listed} == {j["id"] for j in jobs}
    for job in jobs:
        done = server.wait_status(job["id"], "completed")
        assert done["progress"]["step"] == 150 and done["last_metrics"]["checkpoint"]["step"] == 150


def test_value_probe_caches_the_episode_and_recomputes_predictions(server, completed_job):
    job_id = completed_job["id"]
    url = f"/api/jobs/{job_id}/value-probe"
    r = server.client.post(url, json={"clip": 0.2, "samples": 16, "seed": 1})
    assert r.status_code == 200, r.text
    first = r.json()
    assert first["step"] == 300 and first["clip"] == 0.2 and first["samples"] == 16
    assert len(first["predicted"]["mean"]) == first["length"] == len(first["mc_truncated"])
    r = server.client.post(url, json={"clip": 1.0, "samples": 16, "seed": 1, "step": 300})
    again = r.json()
    assert again["reward"] == first["reward"] and again["clip"] == 1.0  # same episode, new predictions
    timing = dict(part.strip().split(";dur=") for part in r.headers["server-timing"].split(","))
    assert float(timing["probe"]) < 1000 and float(timing["probe-cpu"]) >= 0
    r = server.client.post(url, json={"step": 150})
    assert r.status_code == 404 and r.json()["detail"][0]["loc"] == ["body", "step"]


def test_a_finished_job_refuses_stop_resume_and_live_changes(server, completed_job):
    job_id = completed_job["id"]
    for method, path, body in [("POST", "/stop", None), ("POST", "/resume", None), ("PATCH", "", {"beta": 2.0})]:
        r = server.client.request(method, f"/api/jobs/{job_id}{path}", json=body)
        assert r.status_code == 409 and r.json()["detail"][0]["loc"] == ["path", "job_id"], (method, path)
    assert server.job(job_id)["status"] == "completed"
