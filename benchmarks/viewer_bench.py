"""The 3D view's targets (issue 5), measured and printed.

    .venv/bin/python benchmarks/viewer_bench.py [--seconds 8] [--no-browser] [--no-jobs] [--episodes 100]

1. server cost per frame for HalfCheetah (target <= 1 ms): the time the clock spends bringing one browser up
   to date (poses, camera, GUI), from the service's own timings, with 1 and 4 browsers;
2. frames per second to a browser while two jobs train (target >= 30): two `python -m vdfp train` workers on
   HalfCheetah run meanwhile; a headless Chromium (Debian's, software WebGL) shows the view and the frames
   carrying a new pose are counted as they arrive on its websocket; a protocol-level client is counted too;
3. bytes per second per browser, while playing;
4. memory after loading N episodes (1000 steps, alternating HalfCheetah and Ant) in a row: RSS and Python
   allocations before and after (target: no growth).
"""

from __future__ import annotations

import argparse
import gc
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.viewer import ViewerService  # noqa: E402
from app.viewer.wire_client import WireClient, decode_window  # noqa: E402

CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--disable-quic", "--no-first-run",
                 "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def random_episode(env_id: str, steps: int = 1000, seed: int = 0) -> np.ndarray:
    import gymnasium as gym

    env = gym.make(env_id)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    data = env.unwrapped.data
    qpos = [data.qpos.copy()]
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(rng.uniform(env.action_space.low, env.action_space.high))
        qpos.append(data.qpos.copy())
        if terminated or truncated:
            break
    env.close()
    return np.array(qpos)


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def start_jobs(folder: Path, count: int = 2) -> list[subprocess.Popen]:
    jobs = []
    for i in range(count):
        cmd = [sys.executable, "-m", "vdfp", "train", "--algo", "vd-ddpg", "--env", "HalfCheetah-v5",
               "--steps", "1000000", "--seed", str(i), "--collect-steps", "500", "--pretrain-steps", "500",
               "--no-progress", "--threads", "1", "--checkpoint-every", "1000000", "--eval-every", "1000000",
               "--out", str(folder / f"job{i}")]
        jobs.append(subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                     start_new_session=True, env={**os.environ, "OMP_NUM_THREADS": "1"}))
    return jobs


def stop_jobs(jobs: list[subprocess.Popen]) -> None:
    for job in jobs:
        if job.poll() is None:
            os.killpg(job.pid, signal.SIGKILL)
        job.wait()


def pose_frames(messages: list[dict]) -> int:
    return sum(1 for m in messages if m.get("type") == "SetPositionMessage" and m.get("name") == "/vdfp/b1")


def per_frame_cost(service: ViewerService, qpos: np.ndarray, browsers: int, seconds: float) -> tuple[float, float]:
    service.load_episode("HalfCheetah-v5", qpos)
    clients = [WireClient(f"ws://127.0.0.1:{service.port}/view/cost{i}") for i in range(browsers)]
    try:
        for c in clients:
            c.receive_for(0.2)
        service.render_seconds.clear()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            for c in clients:
                c.receive_for(0.05)
                c.received.messages.clear()
        ms = np.array(service.render_seconds) * 1e3
        return float(np.median(ms)), float(np.percentile(ms, 95))
    finally:
        for c in clients:
            c.close()


def browser_fps(service: ViewerService, seconds: float) -> dict[str, float]:
    """Pose frames/s and bytes/s arriving at Chromium's websocket, and the page's own animation frames/s."""
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    arrivals: list[tuple[float, int, int]] = []  # (time, pose frames, bytes)

    def on_frame(payload: bytes | str) -> None:
        if isinstance(payload, bytes):
            arrivals.append((time.monotonic(), pose_frames(decode_window(payload)), len(payload)))

    with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        browser = p.chromium.launch_persistent_context(profile, executable_path=chromium, headless=True,
                                                       args=CHROMIUM_ARGS, viewport={"width": 960, "height": 600})
        try:
            page = browser.new_page()
            page.on("websocket", lambda ws: ws.on("framereceived", on_frame))
            page.goto(service.address("bench-browser")["view_url"])
            page.wait_for_timeout(3000)  # connect, scene, shaders
            arrivals.clear()
            start = time.monotonic()
            raf = page.evaluate(
                """(ms) => new Promise((done) => { let n = 0; const t0 = performance.now();
                     const step = () => { n++; if (performance.now() - t0 < ms) requestAnimationFrame(step);
                                          else done(n * 1000 / (performance.now() - t0)); };
                     requestAnimationFrame(step); })""", seconds * 1000)
            elapsed = time.monotonic() - start
        finally:
            browser.close()
    frames = sum(a[1] for a in arrivals)
    return {"pose_fps": frames / elapsed, "bytes_per_s": sum(a[2] for a in arrivals) / elapsed,
            "raf_fps": float(raf)}


def wire_fps(service: ViewerService, seconds: float) -> dict[str, float]:
    with WireClient(f"ws://127.0.0.1:{service.port}/view/bench-wire") as client:
        client.receive_for(1.0)
        client.received.messages.clear()
        client.received.bytes = 0
        start = time.monotonic()
        frames = 0
        for window in client.windows(seconds):
            frames += pose_frames(window)
            client.received.messages.clear()
        elapsed = time.monotonic() - start
        return {"pose_fps": frames / elapsed, "bytes_per_s": client.received.bytes / elapsed}


def memory_after_loads(service: ViewerService, episodes: int) -> dict[str, float]:
    cheetah, ant = random_episode("HalfCheetah-v5"), random_episode("Ant-v5")
    with WireClient(f"ws://127.0.0.1:{service.port}/view/bench-mem") as client:
        def load(n: int) -> None:
            for i in range(n):
                env, qpos = ("Ant-v5", ant) if i % 2 else ("HalfCheetah-v5", cheetah)
                service.load_episode(env, qpos, view="bench-mem", reward=np.zeros(len(qpos) - 1))
                client.receive_for(0.03)
                client.received.messages.clear()

        tracemalloc.start()  # before the warm-up, so that what is alive before is counted too
        load(10)  # warm: models built, buffers sized
        gc.collect()
        before_py, before_rss = tracemalloc.get_traced_memory()[0], rss_mb()
        load(episodes // 2)
        gc.collect()
        half_rss = rss_mb()
        load(episodes - episodes // 2)
        gc.collect()
        after_py, after_rss = tracemalloc.get_traced_memory()[0], rss_mb()
        tracemalloc.stop()
    return {"rss_before_mb": before_rss, "rss_half_mb": half_rss, "rss_after_mb": after_rss,
            "python_growth_kb": (after_py - before_py) / 1024}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=8.0, help="length of each rate measurement")
    parser.add_argument("--episodes", type=int, default=100, help="episodes loaded in a row for the memory check")
    parser.add_argument("--no-browser", action="store_true", help="skip Chromium (protocol client only)")
    parser.add_argument("--no-jobs", action="store_true", help="do not start the two training jobs")
    args = parser.parse_args()

    service = ViewerService()
    service.start("127.0.0.1", 0)
    try:
        qpos = random_episode("HalfCheetah-v5")
        print(f"viewer on 127.0.0.1:{service.port}, clock {service.fps:.0f} frames/s, {os.cpu_count()} cores")
        for browsers in (1, 4):
            median, p95 = per_frame_cost(service, qpos, browsers, seconds=min(args.seconds, 4.0))
            print(f"server cost per frame, HalfCheetah, {browsers} browser(s): median {median:.3f} ms, "
                  f"p95 {p95:.3f} ms per browser (target <= 1 ms)")

        with tempfile.TemporaryDirectory() as folder:
            jobs = [] if args.no_jobs else start_jobs(Path(folder))
            try:
                if jobs:
                    time.sleep(3.0)  # past start-up, into the updates
                    running = sum(j.poll() is None for j in jobs)
                    print(f"training jobs running meanwhile: {running} (vd-ddpg, HalfCheetah-v5, one thread each)")
                service.load_episode("HalfCheetah-v5", qpos)
                service.render_seconds.clear()
                wire = wire_fps(service, args.seconds)
                print(f"protocol client: {wire['pose_fps']:.1f} pose frames/s, "
                      f"{wire['bytes_per_s'] / 1024:.1f} KiB/s")
                if not args.no_browser:
                    chrome = browser_fps(service, args.seconds)
                    print(f"Chromium: {chrome['pose_fps']:.1f} pose frames/s received (target >= 30), "
                          f"{chrome['bytes_per_s'] / 1024:.1f} KiB/s received, page animation "
                          f"{chrome['raf_fps']:.1f} frames/s (software WebGL)")
                ms = np.array(service.render_seconds) * 1e3
                if len(ms):
                    print(f"server cost per frame while training: median {np.median(ms):.3f} ms, "
                          f"p95 {np.percentile(ms, 95):.3f} ms")
            finally:
                stop_jobs(jobs)

        mem = memory_after_loads(service, args.episodes)
        print(f"memory over {args.episodes} episodes loaded in a row (1000 steps, HalfCheetah/Ant): RSS "
              f"{mem['rss_before_mb']:.1f} -> {mem['rss_half_mb']:.1f} (half way) -> {mem['rss_after_mb']:.1f} MB, "
              f"Python allocations "
              f"{mem['python_growth_kb']:+.1f} KiB")
    finally:
        service.stop()


if __name__ == "__main__":
    main()
