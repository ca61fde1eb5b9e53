"""A configured token guards every mutation; a public bind without a token refuses them; reads stay open."""

from __future__ import annotations


def test_token_is_required_for_mutations(make_server, tiny, tmp_path):
    srv = make_server(tmp_path / "token", VDFP_MAX_JOBS="0", VDFP_TOKEN="s3cret").start()
    c = srv.client
    r = c.post("/api/jobs", json=tiny)
    assert r.status_code == 401 and r.json()["detail"][0]["loc"] == ["header", "Authorization"]
    assert r.headers["www-authenticate"] == "Bearer"
    assert c.post("/api/jobs", json=tiny, headers={"Authorization": "Bearer wrong"}).status_code == 401
    assert c.get("/api/jobs").json() == []  # nothing was created
    good = {"Authorization": "Bearer s3cret"}
    r = c.post("/api/jobs", json=tiny, headers=good)
    assert r.status_code == 201
    job_id = r.json()["id"]
    assert c.post(f"/api/jobs/{job_id}/stop").status_code == 401
    assert c.delete(f"/api/jobs/{job_id}").status_code == 401
    assert c.post("/api/comparisons", json={"base": tiny, "algos": ["ddpg"]}).status_code == 401
    assert c.get(f"/api/jobs/{job_id}").json()["status"] == "queued"
    assert c.post(f"/api/jobs/{job_id}/stop", headers=good).json()["status"] == "stopped"
    assert c.get("/api/health").json()["token_required"] is True


def test_public_bind_without_token_refuses_mutations(make_server, tiny, tmp_path):
    # uvicorn itself listens on 127.0.0.1 here (and the 3D view is off): only the setting says "public".
    srv = make_server(tmp_path / "public", VDFP_MAX_JOBS="0", VDFP_HOST="0.0.0.0").start()
    r = srv.client.post("/api/jobs", json=tiny)
    assert r.status_code == 403 and "VDFP_TOKEN" in r.json()["detail"][0]["msg"]
    assert srv.client.get("/api/jobs").status_code == 200
    assert srv.client.get("/api/health").json()["mutations_allowed"] is False

