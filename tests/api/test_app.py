"""The pages and the read-only description routes."""

from __future__ import annotations


def test_pages_docs_and_static_files_are_served(idle_server):
    c = idle_server.client
    r = c.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert c.get("/docs").status_code == 200
    paths = c.get("/openapi.json").json()["paths"]
    assert {"/api/jobs", "/api/comparisons", "/api/events", "/api/jobs/{job_id}/value-probe"} <= set(paths)
    r = c.get("/vendor/plotly.min.js")
    assert r.status_code == 200 and "javascript" in r.headers["content-type"]
    assert c.get("/static/does-not-exist.css").status_code == 404


def test_envs_and_algorithms_describe_the_form(idle_server):
    envs = {e["id"]: e for e in idle_server.client.get("/api/envs").json()}
    assert envs["HalfCheetah-v5"]["obs_dim"] == 17 and "module:Class" not in envs
    algorithms = idle_server.client.get("/api/algorithms").json()
    assert algorithms["algorithms"] == ["vd-ddpg", "ddpg"] and algorithms["defaults"]["beta"] == 1000.0
    assert algorithms["fields"]["steps"]["exclusiveMinimum"] == 0
