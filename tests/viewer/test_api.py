"""The viewer's HTTP routes in the app: address, loading a job's episode, the shared cursor, bad input."""

from __future__ import annotations

import json

import pytest

JOB = "demo-pend"


def test_the_address_points_at_a_running_viewer_on_loopback(api) -> None:
    body = api.get("/api/viewer", params={"view": "tab-1"}).json()
    assert body["running"] and body["host"] == "127.0.0.1" and body["port"] > 0
    port = body["port"]
    assert body["view_url"] == f"http://127.0.0.1:{port}/?websocket=ws://127.0.0.1:{port}/view/tab-1"
    assert api.get("/api/viewer").json()["view_url"] is None


def test_loading_a_jobs_episode_and_moving_the_cursor(api) -> None:
    response = api.post("/api/viewer/episode", json={"job": JOB, "seed": 3, "view": "tab-2", "samples": 4})
    assert response.status_code == 200, response.text
    loaded = response.json()
    assert (loaded["job"], loaded["step"], loaded["seed"], loaded["env"]) == (JOB, 0, 3, "InvertedPendulum-v5")
    assert loaded["length"] >= 1 and loaded["dt"] == pytest.approx(0.04)
    state = api.get("/api/viewer/views/tab-2").json()
    assert state["length"] == loaded["length"]
    assert state["episode"] == {"job": JOB, "step": 0, "seed": 3, "algo": "vd-ddpg", "env": "InvertedPendulum-v5"}
    moved = api.put("/api/viewer/views/tab-2/cursor", json={"t": 1, "playing": False}).json()
    assert (moved["t"], moved["playing"]) == (1, False)
    clamped = api.put("/api/viewer/views/tab-2/cursor", json={"t": 10**6}).json()
    assert clamped["t"] == loaded["length"]
    # the episode with the latest checkpoint (step null) into every view
    assert api.post("/api/viewer/episode", json={"job": JOB}).json()["view"] is None


def test_new_predictions_of_the_same_episode_keep_the_cursor(api) -> None:
    first = api.post("/api/viewer/episode", json={"job": JOB, "seed": 5, "view": "tab-5", "samples": 2}).json()
    t = min(2, first["length"])
    api.put("/api/viewer/views/tab-5/cursor", json={"t": t, "playing": False})
    again = api.post("/api/viewer/episode", json={"job": JOB, "seed": 5, "view": "tab-5", "clip": 0.0})
    assert again.status_code == 200
    state = api.get("/api/viewer/views/tab-5").json()
    assert (state["t"], state["playing"]) == (t, False)
    api.post("/api/viewer/episode", json={"job": JOB, "seed": 6, "view": "tab-5", "samples": 2})
    assert api.get("/api/viewer/views/tab-5").json()["playing"] is True  # another episode starts over


def test_the_event_stream_sends_the_cursor(api) -> None:
    api.put("/api/viewer/views/tab-3/cursor", json={"t": 0, "playing": False})
    with api.stream("GET", "/api/viewer/views/tab-3/events") as response:
        assert response.headers["content-type"].startswith("text/event-stream")
        lines = response.iter_lines()
        event = next(line for line in lines if line.startswith("event:"))
        data = next(line for line in lines if line.startswith("data:"))
    assert event.strip() == "event: cursor"
    assert json.loads(data[5:])["view"] == "tab-3"


@pytest.mark.parametrize("body, status, field", [
    ({"job": "no-such-job"}, 404, "job_id"),
    ({"job": JOB, "step": 999}, 404, "step"),
    ({"job": JOB, "seed": -1}, 422, "seed"),
    ({"job": JOB, "seed": 2**31}, 422, "seed"),
    ({"job": JOB, "view": "../x"}, 422, "view"),
    ({"job": "../../etc"}, 422, "job"),
    ({"job": JOB, "samples": 0}, 422, "samples"),
    ({"job": JOB, "extra": 1}, 422, "extra"),
])
def test_bad_episode_requests_get_a_4xx_naming_the_field(api, body, status, field) -> None:
    response = api.post("/api/viewer/episode", json=body)
    assert response.status_code == status, response.text
    assert field in json.dumps(response.json()["detail"])


def test_bad_cursor_requests_get_a_4xx(api) -> None:
    assert api.put("/api/viewer/views/tab-4/cursor", json={"t": -1}).status_code == 422
    assert api.put("/api/viewer/views/tab-4/cursor", json={"t": "x"}).status_code == 422
    assert api.put("/api/viewer/views/bad%20key/cursor", json={"t": 1}).status_code == 422
    assert api.get("/api/viewer/views/never-seen").status_code == 404
    assert api.get("/api/viewer", params={"view": "a/b"}).status_code == 422


def test_an_unbindable_host_leaves_the_app_up_without_the_viewer(tmp_path) -> None:
    import time

    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.settings import Settings

    started = time.monotonic()
    # 192.0.2.0/24 is TEST-NET-1: never an address of this machine.
    with TestClient(create_app(Settings(data_dir=tmp_path, host="192.0.2.10", demo_dirs=()))) as client:
        assert client.get("/api/viewer").json()["running"] is False
    assert time.monotonic() - started < 20


def test_without_the_viewer_the_routes_say_so(tmp_path) -> None:
    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.settings import Settings

    with TestClient(create_app(Settings(data_dir=tmp_path, viewer=False, demo_dirs=()))) as client:
        assert client.get("/api/viewer").json()["running"] is False
        assert client.post("/api/viewer/episode", json={"job": JOB}).status_code == 503
        assert client.put("/api/viewer/views/a/cursor", json={"t": 1}).status_code == 503
