"""The dashboard in a real browser against a real server: launch a comparison, watch it, stop a run, change
beta live, and see the value probe answer the clip slider. Tiny training configurations keep it to a minute."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest
from live_server import wait_for

# A comparison that trains fast on two shared cores; long enough (5000 steps) that the VD-DDPG job is still
# running when beta is changed, even on a quiet machine; the test stops both jobs.
TINY = {"steps": "5000", "collect_steps": "200", "pretrain_steps": "300", "max_length": "64",
        "batch_size": "16", "eval_every": "0", "checkpoint_every": "500", "log_every": "100"}

pytestmark = pytest.mark.timeout(240)


def curve_points(pg) -> dict[str, int]:
    """Points of each legend trace of the learning-curve chart, by name."""
    return pg.evaluate("""() => Object.fromEntries((document.getElementById('curves-plot').data || [])
        .filter(t => t.showlegend !== false).map(t => [t.name, t.x.length]))""")


def probe_band(pg) -> dict[str, list[float]]:
    return pg.evaluate("""() => {
        const d = document.getElementById('decomp-plot').data;
        const band = d.find(t => t.name.includes('10–90%'));
        const mean = d.find(t => t.name === 'U(P(s,a)) mean');
        const n = mean.y.length;
        return {mean: mean.y, hi: band.y.slice(0, n), lo: band.y.slice(n).reverse()};
    }""")


def fill_form(pg, fields: dict[str, str]) -> None:
    pg.evaluate("document.getElementById('launch-panel').open = true")
    pg.locator(".advanced > summary").click()
    for name, value in fields.items():
        pg.fill(f"#f-{name}", value)


def test_comparison_grows_live_stops_and_probe_follows_clip(server, page, artifacts):
    pg, watch = page
    pg.goto(server.url + "/")
    pg.wait_for_selector("body[data-form-ready]")

    # Launch VD-DDPG and DDPG side by side.
    pg.select_option("#f-env", "InvertedPendulum-v5")
    pg.select_option("#f-delay_mode", "sparse")
    pg.fill("#f-delay", "")
    pg.locator("[data-field=delay] input.num").fill("16")
    pg.check("#f-algo-vd-ddpg")
    pg.check("#f-algo-ddpg")
    pg.fill("#f-seeds", "0")
    fill_form(pg, TINY)
    pg.click("#launch-submit")
    rows = pg.locator("#job-list li[data-job]")
    wait_for(lambda: rows.count() == 2, 20, "two jobs in the list")
    jobs = json.loads(server.get("/api/jobs"))
    assert {j["config"]["algo"] for j in jobs} == {"vd-ddpg", "ddpg"}
    assert len({j["group"] for j in jobs}) == 1 and jobs[0]["group"]
    assert all(j["config"]["delay"] == 16 and j["config"]["steps"] == 5000 for j in jobs)
    assert pg.locator("#job-list .badge.group").count() == 2
    by_algo = {j["config"]["algo"]: j["id"] for j in jobs}

    # Both curves gain points from the live stream.
    first = wait_for(lambda: (p := curve_points(pg)) and len(p) == 2 and min(p.values()) >= 2 and p,
                     90, "both learning curves to have points")
    # A zoom set by the reader survives the live updates.
    pg.evaluate("Plotly.relayout('curves-plot', {'xaxis.range': [0, 150]})")
    wait_for(lambda: (p := curve_points(pg)) and all(p.get(k, 0) > v for k, v in first.items()),
             90, f"both curves to grow beyond {first}")
    assert pg.evaluate("document.getElementById('curves-plot').layout.xaxis.range") == [0, 150]
    assert any("VD-DDPG" in k for k in first) and any(k.startswith("DDPG") for k in first)

    # Explore the VD-DDPG job and change beta while it runs.
    vd_row = pg.locator(f"#job-list li[data-job='{by_algo['vd-ddpg']}']")
    vd_row.locator(".job-name").click()
    pg.wait_for_selector("#live-beta-apply:not([disabled])", timeout=30_000)
    pg.fill("#live-beta", "2")  # log10: beta = 100
    pg.click("#live-beta-apply")
    pg.wait_for_function("Number(document.getElementById('diag-plot').dataset.controls || 0) >= 1",
                         timeout=60_000)
    patched = json.loads(server.get(f"/api/jobs/{by_algo['vd-ddpg']}/metrics"))
    assert any(r["kind"] == "control" and r.get("beta") == 100 for r in patched)

    # Stop the DDPG run and see its status change.
    dd_row = pg.locator(f"#job-list li[data-job='{by_algo['ddpg']}']")
    dd_row.locator(".act-stop").click()
    dd_row.locator(".badge.status", has_text="stopped").wait_for(timeout=60_000)
    assert dd_row.locator(".act-resume").is_visible()
    assert json.loads(server.get(f"/api/jobs/{by_algo['ddpg']}"))["status"] == "stopped"

    # The decomposition view: c = 0 gives one deterministic value per step, a wide c a band.
    pg.wait_for_function("Number(document.getElementById('decomp-plot').dataset.revision || 0) >= 1",
                         timeout=90_000)

    def set_clip(value: str) -> dict[str, list[float]]:
        before = pg.evaluate("Number(document.getElementById('decomp-plot').dataset.revision)")
        pg.fill("#probe-clip", value)
        pg.wait_for_function(
            f"Number(document.getElementById('decomp-plot').dataset.revision) > {before}"
            f" && document.querySelector('#probe-summary dd[data-key=c]')?.textContent === '{value}'",
            timeout=30_000)
        return probe_band(pg)

    flat = set_clip("0")
    wide = set_clip("1.5")
    assert max(h - lo for h, lo in zip(flat["hi"], flat["lo"])) < 1e-6
    assert max(h - lo for h, lo in zip(wide["hi"], wide["lo"])) > 1e-4
    assert wide["mean"] != flat["mean"]
    assert pg.locator("#probe-summary dd[data-key=RMSE]").text_content() not in ("", "–")

    pg.locator(".decomposition").scroll_into_view_if_needed()
    pg.screenshot(path=str(artifacts / "dashboard-1280x800-decomposition.png"))
    for width, height in ((1280, 800), (1920, 1080)):
        pg.set_viewport_size({"width": width, "height": height})
        pg.evaluate("document.querySelector('.main').scrollTo(0, 0)")
        pg.wait_for_timeout(700)
        pg.screenshot(path=str(artifacts / f"dashboard-{width}x{height}.png"))

    assert watch.external_requests() == []
    assert watch.errors() == []
    server.post(f"/api/jobs/{by_algo['vd-ddpg']}/stop")  # free the cores for the next tests


def test_invalid_value_is_named_beside_its_field(server, page):
    pg, watch = page
    before = len(json.loads(server.get("/api/jobs")))
    pg.goto(server.url + "/")
    pg.wait_for_selector("body[data-form-ready]")
    pg.evaluate("document.getElementById('launch-panel').open = true")
    pg.check("#f-algo-vd-ddpg")
    pg.uncheck("#f-algo-ddpg")
    pg.fill("#f-steps", "-5")
    pg.click("#launch-submit")
    error = pg.locator("#err-steps")
    error.wait_for(state="visible", timeout=10_000)
    assert "greater than 0" in error.text_content()
    assert pg.get_attribute("#f-steps", "aria-invalid") == "true"
    assert len(json.loads(server.get("/api/jobs"))) == before
    # The only console error is the browser's own note of the 422 it was meant to get.
    assert watch.errors(allowed=("status of 422",)) == []
    assert watch.external_requests() == []


def best_average_return(steps: list[int], returns: list[float]) -> float:
    """Table 1's number for one seed, as the page computes it: the mean of the last 10 episodes, on a grid of
    200 steps, at its best point."""
    r = np.asarray(returns, dtype=float)
    csum = np.cumsum(r)
    window = np.minimum(np.arange(1, len(r) + 1), 10)
    shifted = np.concatenate([np.zeros(10), csum])[: len(r)]
    running = (csum - shifted) / window
    grid = np.linspace(steps[0], steps[-1], 200)
    return float(np.interp(grid, steps, running).max())


def test_finished_comparison_fills_the_delay_table(server, page, artifacts):
    pg, watch = page
    base = {"env": "InvertedPendulum-v5", "delay_mode": "sparse", "steps": 400, "collect_steps": 100,
            "pretrain_steps": 100, "max_length": 64, "batch_size": 16, "eval_every": 0, "checkpoint_every": 0,
            "log_every": 100}
    created = json.loads(server.post("/api/comparisons", {"base": base, "algos": ["vd-ddpg", "ddpg"],
                                                          "seeds": [0], "delays": [0, 16]}))
    group = created["group"]
    pg.goto(server.url + "/")
    table = pg.locator(f"#delay-table figure[data-group='{group}'] table")
    table.wait_for(timeout=150_000)
    assert re.sub(r"\s+", " ", table.locator("thead").inner_text()).split() == \
        ["Algorithm", "InvertedPendulum-v5", "d", "=", "0", "d", "=", "16"]
    shown = {}
    for row in table.locator("tbody tr").all():
        cells = [c.inner_text() for c in row.locator("th, td").all()]
        shown[cells[0]] = cells[1:]
    assert set(shown) == {"VD-DDPG", "DDPG"}
    for job in json.loads(server.get(f"/api/jobs?group={group}")):
        records = json.loads(server.get(f"/api/jobs/{job['id']}/metrics"))
        episodes = [r for r in records if r["kind"] == "episode"]
        expected = best_average_return([r["step"] for r in episodes], [r["return"] for r in episodes])
        label = "VD-DDPG" if job["config"]["algo"] == "vd-ddpg" else "DDPG"
        column = 0 if job["config"]["delay"] == 0 else 1
        value = float(shown[label][column].split("(")[0].replace(",", ""))
        assert abs(value - round(expected)) <= 1, (label, column, value, expected)
    for label, (ref, delayed) in shown.items():
        r0 = float(ref.split("(")[0].replace(",", ""))
        rd = float(delayed.split("(")[0].replace(",", ""))
        pct = round(abs(r0 - rd) / abs(r0) * 100)
        arrow = "↓" if rd <= r0 else "↑"
        assert f"({pct}%{arrow})" in delayed.replace(" ", ""), (label, delayed)
    assert watch.errors() == []
    assert watch.external_requests() == []
    table.screenshot(path=str(artifacts / "delay-table.png"))


def completed_vd_ddpg_job(server) -> dict:
    """A finished VD-DDPG job of this session's server (the tests above leave some), else a new tiny one."""
    done = [j for j in json.loads(server.get("/api/jobs"))
            if j["status"] == "completed" and j["config"]["algo"] == "vd-ddpg"]
    if done:
        return done[0]
    job = json.loads(server.post("/api/jobs", {"algo": "vd-ddpg", "env": "InvertedPendulum-v5", "steps": 300,
                                               "collect_steps": 100, "pretrain_steps": 100, "max_length": 64,
                                               "batch_size": 16, "eval_every": 0, "checkpoint_every": 0,
                                               "log_every": 100}))
    return wait_for(lambda: (j := json.loads(server.get(f"/api/jobs/{job['id']}")))["status"] == "completed" and j,
                    120, "a tiny job to complete")


def test_demo_run_is_read_only_and_shown_first_without_a_viewer(server, make_server, page, tmp_path):
    pg, watch = page
    job = completed_vd_ddpg_job(server)
    run_dir = server.data_dir / "jobs" / job["id"]
    assert (run_dir / "config.json").is_file()
    shutil.copytree(run_dir, tmp_path / "demo" / "pendulum")
    demo_server = make_server(tmp_path, extra_env={"VDFP_VIEWER": "0"})
    pg.goto(demo_server.url + "/")
    row = pg.locator("#job-list li[data-job='demo-pendulum']")
    row.wait_for(timeout=15_000)
    assert row.locator(".badge.demo").inner_text() == "read-only demo"
    assert row.locator(".badge.group").count() == 0
    assert row.locator(".job-actions button:visible").count() == 0
    # A first visit plots the demo, explores it and probes its checkpoint.
    assert row.locator(".job-plot").is_checked()
    assert "focused" in row.get_attribute("class")
    pg.wait_for_function("Number(document.getElementById('decomp-plot').dataset.revision || 0) >= 1",
                         timeout=60_000)
    wait_for(lambda: sum(curve_points(pg).values()) > 0, 15, "the demo's learning curve")
    assert pg.locator("#live-beta-apply").is_disabled()
    assert pg.locator("#probe-apply-clip").is_disabled()
    assert pg.locator("#viewer-panel").is_hidden()  # no 3D view on this server
    assert watch.errors() == []
    assert watch.external_requests() == []
