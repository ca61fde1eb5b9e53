"""The dashboard's targets, measured in a real browser (Debian's Chromium via Playwright) against a real server.

    .venv/bin/python benchmarks/dashboard_bench.py [--runs 5]

Prints, in milliseconds:
- first paint with 20 jobs listed: from navigation start to the frame after the job list holds 20 rows
  (target <= 1000 on localhost), cold (fresh profile) and warm (cached plotly.js), with first-contentful-paint;
- c-slider move -> value-probe plot redrawn and painted, on a 1000-step HalfCheetah episode with K = 32
  (target <= 200);
- a learning-curve chart with 10 runs x 2,000 points (smoothing on: 20 traces): time of a zoom / pan relayout
  (Plotly.relayout until the next frame) and of a live-update redraw (Plotly.react with new data).

The server runs in a temporary data directory; 20 tiny HalfCheetah jobs are created as one comparison (one runs
at a time; the rest wait in the queue), the first is trained to its first checkpoint, then every job is stopped so
the measurements run on a quiet server. Nothing outside 127.0.0.1 is contacted.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("VDFP_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--disable-quic", "--no-first-run"]
TINY = {"env": "HalfCheetah-v5", "steps": 1000, "collect_steps": 200, "pretrain_steps": 200, "max_length": 64,
        "batch_size": 16, "eval_every": 0, "checkpoint_every": 500, "log_every": 100}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def call(base: str, method: str, path: str, body: object | None = None) -> object:
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(base + path, data=data, method=method,
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=30) as r:
        text = r.read()
    return json.loads(text) if text else None


def start_server(data_dir: Path) -> tuple[subprocess.Popen, str]:
    port = free_port()
    env = {**os.environ, "VDFP_DATA_DIR": str(data_dir), "VDFP_MAX_JOBS": "1", "VDFP_REPO_DEMOS": "0",
           "VDFP_VIEWER_PORT": str(free_port()), "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    log = open(data_dir / "server.log", "wb")  # noqa: SIM115 - lives as long as the server
    proc = subprocess.Popen([sys.executable, "-m", "uvicorn", "app.main:app", "--host", "127.0.0.1",
                             "--port", str(port), "--log-level", "warning"],
                            cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        try:
            call(base, "GET", "/api/health")
            return proc, base
        except OSError:
            if proc.poll() is not None or time.monotonic() > deadline:
                stop_server(proc)
                raise SystemExit("server did not start: " + (data_dir / "server.log").read_text()[-2000:]) from None
            time.sleep(0.2)


def stop_server(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=10)


def prepare_jobs(base: str) -> str:
    """20 jobs; the first VD-DDPG one trained to a checkpoint; then all stopped. Returns that job's id."""
    created = call(base, "POST", "/api/comparisons",
                   {"base": TINY, "algos": ["vd-ddpg", "ddpg"], "seeds": list(range(10)), "delays": [0]})
    jobs = created["jobs"]
    first = next(j["id"] for j in jobs if j["config"]["algo"] == "vd-ddpg")
    deadline = time.monotonic() + 300
    while not call(base, "GET", f"/api/jobs/{first}/checkpoints"):
        if time.monotonic() > deadline:
            raise SystemExit("no checkpoint after 300 s")
        time.sleep(1)
    for j in call(base, "GET", "/api/jobs"):
        if j["status"] in ("queued", "running"):
            call(base, "POST", f"/api/jobs/{j['id']}/stop")
    while any(j["status"] in ("running", "stopping") for j in call(base, "GET", "/api/jobs")):
        time.sleep(0.5)
    return first


def summary(xs: list[float]) -> str:
    xs = sorted(xs)
    p90 = xs[min(len(xs) - 1, int(round(0.9 * (len(xs) - 1))))]
    return f"median {statistics.median(xs):7.1f}  p90 {p90:7.1f}  max {xs[-1]:7.1f}  (n={len(xs)})"


def first_paint(p, base: str, runs: int) -> None:
    cold: list[float] = []
    warm: list[float] = []
    fcp: list[float] = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory(prefix="vdfp-bench-") as profile:
            ctx = p.chromium.launch_persistent_context(profile, executable_path=CHROMIUM, headless=True,
                                                       args=CHROMIUM_ARGS, viewport={"width": 1280, "height": 800})
            for target in (cold, warm):
                page = ctx.new_page()
                page.goto(base + "/")
                page.wait_for_function("performance.getEntriesByName('vdfp:jobs-painted').length > 0")
                rows = page.locator("#job-list li[data-job]").count()
                assert rows == 20, rows
                target.append(page.evaluate("performance.getEntriesByName('vdfp:jobs-painted')[0].startTime"))
                fcp.append(page.evaluate(
                    "performance.getEntriesByName('first-contentful-paint')[0]?.startTime ?? NaN"))
                page.wait_for_selector("body[data-form-ready]")
                page.close()
            ctx.close()
    print("first paint, 20 jobs listed (ms from navigation start; target <= 1000)")
    print(f"  cold profile  {summary(cold)}")
    print(f"  warm cache    {summary(warm)}")
    print(f"  first-contentful-paint {summary([x for x in fcp if x == x])}")


SLIDE = """(v) => {
    const el = document.getElementById('probe-clip');
    el.value = v;
    el.dispatchEvent(new Event('input', { bubbles: true }));
}"""


def clip_slider(page, job: str, moves: int) -> None:
    page.locator(f"#job-list li[data-job='{job}'] .job-name").click()
    page.wait_for_function("Number(document.getElementById('decomp-plot').dataset.revision || 0) >= 1",
                           timeout=120_000)
    length = page.evaluate("document.getElementById('decomp-plot').data[1].x.length")
    values = [f"{0.05 + 0.07 * (i % 25):.2f}" for i in range(moves)]
    parts: dict[str, list[float]] = {"ms": [], "request": [], "render": [], "paint": [], "withScatter": []}
    server: list[float] = []

    def on_response(r) -> None:
        timing = r.headers.get("server-timing", "")
        if "value-probe" in r.url and "dur=" in timing:
            server.append(float(timing.split("dur=")[1].split(";")[0].split(",")[0]))

    page.on("response", on_response)
    for v in values:
        n = page.evaluate("window.vdfp.timings.length")
        # One slider step as a drag or an arrow key makes it: the value changes and one input event fires.
        page.evaluate(SLIDE, v)
        answered = f"window.vdfp.timings.slice({n}).find(t => t.clip === {float(v)})"
        page.wait_for_function(f"Boolean({answered})", timeout=30_000)
        last = page.evaluate(answered)
        for k in parts:
            parts[k].append(last[k])
        page.wait_for_timeout(120)
    if os.environ.get("BENCH_DEBUG"):
        print(json.dumps(page.evaluate("window.vdfp.timings"))[:3000])
    print(f"c-slider move -> probe plot redrawn (ms; episode of {length} steps, K = 32; target <= 200)")
    print(f"  time plot painted       {summary(parts['ms'])}")
    print(f"  and the scatter too     {summary(parts['withScatter'])}")
    print(f"  of the first: request   {summary(parts['request'])}")
    print(f"    server (Server-Timing) {summary(server[-len(values):])}")
    print(f"    time-plot redraw      {summary(parts['render'])}")
    print(f"    paint                 {summary(parts['paint'])}")


def big_chart(page) -> None:
    page.evaluate("""async () => {
        window.vdfp.store.selected.clear();
        window.vdfp.store.emit('selection', {});
        await new Promise(r => setTimeout(r, 800));
        const settings = [];
        for (let k = 0; k < 10; k++) {
            const x = [], y = [];
            let v = 0;
            for (let i = 0; i < 2000; i++) {
                x.push(i * 500);
                v += Math.sin(i / 50 + k) * 20 + Math.random() * 40 - 19;
                y.push(v);
            }
            settings.push({ key: 's' + k, count: 1, runs: [{ x, y }],
                            config: { algo: k % 2 ? 'ddpg' : 'vd-ddpg', env: 'HalfCheetah-v5', seed: k,
                                      delay_mode: 'sparse', delay: 16 * (k >> 1), beta: 1000, clip: 0.2 } });
        }
        window.__settings = settings;
        await window.vdfp.curves.drawTraces(window.vdfp.curves.curveTraces(settings, 0.6));
    }""")
    npoints = page.evaluate("document.getElementById('curves-plot').data.reduce((n, t) => n + t.x.length, 0)")
    relayout = page.evaluate("""async () => {
        const gd = document.getElementById('curves-plot');
        const out = [];
        const frame = () => new Promise(r => requestAnimationFrame(() => r()));
        for (let i = 0; i < 30; i++) {
            const lo = (i % 10) * 50000, hi = lo + 200000 + (i % 3) * 150000;
            const t0 = performance.now();
            await Plotly.relayout(gd, { 'xaxis.range': [lo, hi], 'yaxis.autorange': true });
            await frame();
            out.push(performance.now() - t0);
        }
        const t0 = performance.now();
        await Plotly.relayout(gd, { 'xaxis.autorange': true, 'yaxis.autorange': true });
        await frame();
        out.push(performance.now() - t0);
        return out;
    }""")
    react = page.evaluate("""async () => {
        const out = [];
        const frame = () => new Promise(r => requestAnimationFrame(() => r()));
        for (let i = 0; i < 10; i++) {
            for (const s of window.__settings) {
                const r = s.runs[0];
                r.x.push(r.x[r.x.length - 1] + 500);
                r.y.push(r.y[r.y.length - 1]);
            }
            const t0 = performance.now();
            await window.vdfp.curves.drawTraces(window.vdfp.curves.curveTraces(window.__settings, 0.6));
            await frame();
            out.push(performance.now() - t0);
        }
        return out;
    }""")
    print(f"learning curves, 10 runs x 2,000 points ({npoints} points in 20 traces)")
    print(f"  zoom/pan relayout  {summary(relayout)}")
    print(f"  live redraw        {summary(react)}  (smoothing + Plotly.react, zoom kept)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="page loads for the first-paint figure (each cold + warm)")
    ap.add_argument("--moves", type=int, default=25, help="c-slider moves")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory(prefix="vdfp-bench-data-") as data:
        proc, base = start_server(Path(data))
        try:
            t0 = time.monotonic()
            job = prepare_jobs(base)
            print(f"(20 jobs prepared in {time.monotonic() - t0:.0f} s; server {base})")
            with sync_playwright() as p:
                first_paint(p, base, args.runs)
                with tempfile.TemporaryDirectory(prefix="vdfp-bench-") as profile:
                    ctx = p.chromium.launch_persistent_context(
                        profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
                        viewport={"width": 1280, "height": 800})
                    page = ctx.new_page()
                    outside: list[str] = []
                    page.on("request", lambda r: outside.append(r.url)
                            if not r.url.startswith(("http://127.0.0.1", "ws://127.0.0.1", "data:", "blob:http://127.0.0.1"))
                            else None)
                    page.goto(base + "/")
                    page.wait_for_selector("body[data-form-ready]")
                    clip_slider(page, job, args.moves)
                    big_chart(page)
                    ctx.close()
                    print(f"requests outside 127.0.0.1: {len(outside)} {outside[:5]}")
        finally:
            stop_server(proc)


if __name__ == "__main__":
    main()
