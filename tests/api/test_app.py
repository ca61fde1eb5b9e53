"""The pages, the read-only description routes, and one server per data directory."""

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


def test_a_second_server_on_the_same_data_directory_refuses_to_start(idle_server, make_server):
    second = make_server(idle_server.data_dir, VDFP_MAX_JOBS="0")
    try:
        second.start()
    except AssertionError as exc:
        assert "exited" in str(exc)
    else:
        raise AssertionError("a second server started on the same data directory")
    assert idle_server.client.get("/api/health").status_code == 200
