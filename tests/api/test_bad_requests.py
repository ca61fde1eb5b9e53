"""Every bad request gets a 4xx that names the field, and never changes a job's state."""

from __future__ import annotations

import pytest


def _loc(response):
    return response.json()["detail"][0]["loc"]


@pytest.mark.parametrize("field, value", [
    ("env", "Nope-v0"),
    ("env", "gymnasium.envs.mujoco:HalfCheetahEnv"),
    ("steps", 0),
    ("steps", 10**12),
    ("seed", -1),
    ("delay", 5000),
    ("delay_mode", "later"),
    ("beta", -1.0),
    ("clip", 1e9),
    ("algo", "td3"),
    ("batch_size", "many"),
    ("threads", 4),
    ("no_such_field", 1),
])
def test_bad_job_config_is_422_naming_the_field(idle_server, field, value):
    r = idle_server.client.post("/api/jobs", json={field: value})
    assert r.status_code == 422, r.text
    assert _loc(r) == ["body", field]


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_numbers_are_422(idle_server, literal):
    r = idle_server.client.post("/api/jobs", content=f'{{"beta": {literal}}}',
                                headers={"content-type": "application/json"})
    assert r.status_code == 422 and _loc(r) == ["body", "beta"]


def test_bad_comparisons_name_the_field(idle_server, tiny):
    c = idle_server.client
    r = c.post("/api/comparisons", json={"base": tiny, "algos": ["vd-ddpg", "ddpg"], "seeds": list(range(20))})
    assert r.status_code == 422 and _loc(r) == ["body", "seeds"] and "at most 32" in r.json()["detail"][0]["msg"]
    r = c.post("/api/comparisons", json={"base": {**tiny, "delay_mode": "sparse"}, "algos": ["ddpg"],
                                         "delays": [0, -3]})
    assert r.status_code == 422 and _loc(r) == ["body", "delays", 1]
    r = c.post("/api/comparisons", json={"base": {**tiny, "env": "x:Y"}, "algos": ["ddpg"]})
    assert r.status_code == 422 and _loc(r) == ["body", "base", "env"]
    r = c.post("/api/comparisons", json={"base": tiny, "algos": ["ddpg"], "delays": [0, 32]})
    assert r.status_code == 422 and _loc(r) == ["body", "base", "delay_mode"]
    r = c.post("/api/comparisons", json={"base": tiny, "algos": []})
    assert r.status_code == 422 and _loc(r) == ["body", "algos"]


@pytest.mark.parametrize("method, path, body", [
    ("GET", "/api/jobs/{id}", None),
    ("POST", "/api/jobs/{id}/stop", None),
    ("POST", "/api/jobs/{id}/resume", None),
    ("PATCH", "/api/jobs/{id}", {"beta": 2.0}),
    ("DELETE", "/api/jobs/{id}", None),
    ("GET", "/api/jobs/{id}/metrics", None),
    ("GET", "/api/jobs/{id}/checkpoints", None),
    ("GET", "/api/jobs/{id}/checkpoints/100/download", None),
    ("POST", "/api/jobs/{id}/value-probe", {}),
])
def test_unknown_job_is_404(idle_server, method, path, body):
    r = idle_server.client.request(method, path.format(id="feedfacecafe"), json=body)
    assert r.status_code == 404 and _loc(r) == ["path", "job_id"]


def test_state_conflicts_are_409_and_change_nothing(idle_server, tiny):
    c = idle_server.client
    job_id = idle_server.create(**tiny)["id"]  # stays queued: VDFP_MAX_JOBS=0
    assert c.post(f"/api/jobs/{job_id}/resume").status_code == 409
    assert c.patch(f"/api/jobs/{job_id}", json={"beta": 2.0}).status_code == 409
    assert idle_server.job(job_id)["status"] == "queued"
    assert c.post(f"/api/jobs/{job_id}/stop").json()["status"] == "stopped"
    r = c.post(f"/api/jobs/{job_id}/stop")
    assert r.status_code == 409 and _loc(r) == ["path", "job_id"] and "stopped" in r.json()["detail"][0]["msg"]
    assert idle_server.job(job_id)["status"] == "stopped"
    r = c.post(f"/api/jobs/{job_id}/value-probe", json={})
    assert r.status_code == 404 and "no checkpoint" in r.json()["detail"][0]["msg"]
    r = c.get(f"/api/jobs/{job_id}/checkpoints/100/download")
    assert r.status_code == 404


def test_bad_field_values_on_job_routes(idle_server, tiny):
    c = idle_server.client
    job_id = idle_server.create(**tiny)["id"]
    for body, loc in [({"beta": 0}, ["body", "beta"]), ({"clip": -1}, ["body", "clip"]),
                      ({"gamma": 0.5}, ["body", "gamma"]), ({}, ["body"])]:
        r = c.patch(f"/api/jobs/{job_id}", json=body)
        assert r.status_code == 422 and _loc(r) == loc, (body, r.text)
    r = c.get(f"/api/jobs/{job_id}/metrics", params={"after": -1})
    assert r.status_code == 422 and _loc(r) == ["query", "after"]
    for body, field in [({"samples": 0}, "samples"), ({"clip": 1e6}, "clip"), ({"seed": 2**40}, "seed"),
                        ({"step": -5}, "step")]:
        r = c.post(f"/api/jobs/{job_id}/value-probe", json=body)
        assert r.status_code == 422 and _loc(r) == ["body", field], r.text
    r = c.get(f"/api/jobs/{job_id}/checkpoints/-1/download")
    assert r.status_code == 422 and _loc(r) == ["path", "step"]
    r = c.get("/api/jobs/bad%20id")
    assert r.status_code == 422 and _loc(r) == ["path", "job_id"]


def test_oversized_bodies_are_413(idle_server):
    big = b'{"env": "' + b"x" * 70_000 + b'"}'
    r = idle_server.client.post("/api/jobs", content=big, headers={"content-type": "application/json"})
    assert r.status_code == 413 and _loc(r) == ["body"]

    def chunks():  # no Content-Length: the limit counts the streamed bytes
        yield b'{"env": "'
        for _ in range(20):
            yield b"x" * 8192
        yield b'"}'

    r = idle_server.client.post("/api/jobs", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413


def test_demo_runs_are_read_only(idle_server):
    c = idle_server.client
    demo = idle_server.job("demo-pendulum")
    assert demo["read_only"] and demo["demo"] and demo["status"] == "completed"
    assert demo["progress"]["step"] == 300 and demo["last_metrics"]["train"]["seq"] == 6
    assert [r["seq"] for r in idle_server.metrics("demo-pendulum", after=4)] == [5, 6]
    for method, path, body in [("POST", "/stop", None), ("POST", "/resume", None), ("DELETE", "", None),
                               ("PATCH", "", {"beta": 1.0})]:
        r = c.request(method, f"/api/jobs/demo-pendulum{path}", json=body)
        assert r.status_code == 409 and "read-only" in r.json()["detail"][0]["msg"], (method, path)
    assert idle_server.job("demo-pendulum")["status"] == "completed"
