"""Job service benchmark: prints the issue's four figures against a real server and real training workers.

    .venv/bin/python benchmarks/api_bench.py [--sse-seconds 60] [--latency-seconds 20] [--clients 100]

1. metric written by a worker -> received by an SSE client (the record's ``time`` against the arrival), p95
   (target <= 500 ms);
2. with two jobs training, ``--clients`` concurrent clients on ``GET /api/jobs``: p99 and errors (<= 50 ms, 0);
3. value probe with a new clip on a cached 1000-step HalfCheetah episode, server time (``Server-Timing``,
   <= 100 ms);
4. 50 SSE clients on one running job for ``--sse-seconds``: the server's RSS growth (bound: 25 MB).
The server runs on 127.0.0.1 with a temporary data directory; everything it started is stopped at the end.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parent.parent
SMALL = {"collect_steps": 50, "pretrain_steps": 50, "max_length": 64, "batch_size": 16, "eval_every": 0}
TRAINING = {**SMALL, "env": "InvertedPendulum-v5", "steps": 1_000_000, "checkpoint_every": 0, "log_every": 10}
PROBED = {**SMALL, "env": "HalfCheetah-v5", "steps": 200, "checkpoint_every": 0, "log_every": 100}
MEMORY_BOUND_MB = 25.0


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, round(q / 100 * (len(ordered) - 1))))]


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far."""
    stat = Path(f"/proc/{pid}/stat").read_text()
    fields = stat[stat.rfind(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


async def sse_events(url: str, on_event, stop: asyncio.Event, params: dict[str, str]) -> None:
    async with httpx.AsyncClient(timeout=None) as client:
        async with client.stream("GET", url, params=params) as response:
            response.raise_for_status()
            data = None
            async for line in response.aiter_lines():
                if stop.is_set():
                    return
                if line.startswith("data:"):
                    data = line[5:].strip()
                elif line == "" and data is not None:
                    on_event(json.loads(data))
                    data = None


async def sse_latency(base: str, job_id: str, seconds: float) -> list[float]:
    latencies: list[float] = []
    start = time.time()

    def on_event(event: dict) -> None:
        if "seq" in event and event["time"] >= start:  # live records only, not the replayed history
            latencies.append(time.time() - event["time"])

    stop = asyncio.Event()
    task = asyncio.create_task(sse_events(f"{base}/api/events", on_event, stop, {"jobs": job_id}))
    await asyncio.sleep(seconds)
    stop.set()
    task.cancel()
    await asyncio.gather(task, return_exceptions=True)
    return latencies


async def list_load(port: int, clients: int, requests: int) -> tuple[list[float], int]:
    """``clients`` keep-alive connections, each sending ``requests`` GETs one after another.

    A bare asyncio HTTP/1.1 client: on two shared cores a full client library's own CPU time would be most of
    what is measured."""
    request = f"GET /api/jobs HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode()
    latencies: list[float] = []
    errors = 0

    async def one_client() -> None:
        nonlocal errors
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        try:
            for _ in range(requests):
                t0 = time.perf_counter()
                writer.write(request)
                head = await reader.readuntil(b"\r\n\r\n")
                status = int(head.split(b" ", 2)[1])
                length = next(int(line.split(b":")[1]) for line in head.split(b"\r\n")
                              if line.lower().startswith(b"content-length:"))
                body = await reader.readexactly(length)
                latencies.append(time.perf_counter() - t0)
                if status != 200 or not body.startswith(b"["):
                    errors += 1
        except (OSError, asyncio.IncompleteReadError, ValueError, StopIteration):
            errors += 1
        finally:
            writer.close()

    await asyncio.gather(*(one_client() for _ in range(clients)))
    return latencies, errors


async def sse_memory(base: str, job_id: str, server_pid: int, clients: int, seconds: float
                     ) -> tuple[list[float], int]:
    counts = [0] * clients
    stop = asyncio.Event()

    def counter(i: int):
        def on_event(event: dict) -> None:
            counts[i] += 1
        return on_event

    tasks = [asyncio.create_task(sse_events(f"{base}/api/events", counter(i), stop, {"jobs": job_id}))
             for i in range(clients)]
    await asyncio.sleep(3)  # connected, history replayed
    samples = [rss_mb(server_pid)]
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        await asyncio.sleep(min(5.0, max(0.0, deadline - time.monotonic())))
        samples.append(rss_mb(server_pid))
    stop.set()
    for task in tasks:
        task.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    return samples, sum(counts)


def wait_for(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.2)
    raise SystemExit(f"timed out waiting for {what}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sse-seconds", type=float, default=60.0)
    parser.add_argument("--latency-seconds", type=float, default=20.0)
    parser.add_argument("--clients", type=int, default=100)
    parser.add_argument("--requests", type=int, default=20, help="GET /api/jobs per client")
    parser.add_argument("--probe-clips", type=int, default=20)
    parser.add_argument("--only", nargs="*", choices=("probe", "latency", "list", "memory"),
                        default=["probe", "latency", "list", "memory"], help="parts to run")
    args = parser.parse_args()

    data_dir = Path(tempfile.mkdtemp(prefix="vdfp-bench-")) / "data"
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    base = f"http://127.0.0.1:{port}"
    env = dict(os.environ, VDFP_DATA_DIR=str(data_dir), VDFP_MAX_JOBS="3", VDFP_VIEWER="0", VDFP_REPO_DEMOS="0")
    server = subprocess.Popen([sys.executable, "-m", "uvicorn", "app.main:app", "--host", "127.0.0.1", "--port",
                               str(port), "--log-level", "warning"], cwd=REPO, env=env)
    client = httpx.Client(base_url=base, timeout=60)
    results: list[tuple[str, str, bool]] = []
    try:
        def up() -> bool:
            try:
                return client.get("/api/health").status_code == 200
            except httpx.HTTPError:
                return False

        wait_for(up, 60, "the server")
        probed = client.post("/api/jobs", json=PROBED).json()["id"] if "probe" in args.only else None
        training = [client.post("/api/jobs", json={**TRAINING, "seed": s}).json()["id"] for s in (0, 1)]
        if probed:
            wait_for(lambda: client.get(f"/api/jobs/{probed}").json()["status"] == "completed", 180,
                     "the probed job")
        wait_for(lambda: all(client.get(f"/api/jobs/{j}").json()["progress"]["step"] > 100 for j in training),
                 60, "two jobs training")
        print(f"server pid {server.pid}, jobs training: {training}, probed: {probed}; "
              f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", flush=True)

        if "probe" in args.only:
            results.append(bench_probe(client, probed, args.probe_clips))
        if "latency" in args.only:
            results.append(bench_latency(base, training[0], args.latency_seconds))
        if "list" in args.only:
            results.append(bench_list(port, server.pid, args.clients, args.requests))
        if "memory" in args.only:
            results.append(bench_memory(base, training[0], server.pid, args.sse_seconds))
        for job_id in training:
            client.post(f"/api/jobs/{job_id}/stop")
    finally:
        client.close()
        server.send_signal(signal.SIGTERM)
        try:
            server.wait(30)
        except subprocess.TimeoutExpired:
            server.kill()
    print(f"\nload average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (other processes included)")
    print("\n".join(f"{'ok ' if ok else 'MISS'} {name}: {figure}" for name, figure, ok in results))
    return 0 if all(ok for _, _, ok in results) else 1


def bench_probe(client: httpx.Client, probed: str, clips: int) -> tuple[str, str, bool]:
    """Value probe: the first call runs the 1000-step episode, the next ones only the predictions."""
    url = f"/api/jobs/{probed}/value-probe"
    first = client.post(url, json={"clip": 0.2, "samples": 32})
    length = first.json()["length"]
    server_ms, cpu_ms = [], []
    for i in range(clips):
        r = client.post(url, json={"clip": round(0.05 + 0.05 * i, 3), "samples": 32})
        timing = dict(part.strip().split(";dur=") for part in r.headers["server-timing"].split(","))
        server_ms.append(float(timing["probe"]))
        cpu_ms.append(float(timing["probe-cpu"]))
    p95 = percentile(server_ms, 95)
    print(f"probe: episode length {length}; first call {first.headers['server-timing']}; new clip (K=32): "
          f"p50 {percentile(server_ms, 50):.1f} ms, p95 {p95:.1f} ms, max {max(server_ms):.1f} ms; its CPU "
          f"time p50 {percentile(cpu_ms, 50):.1f} ms", flush=True)
    return "probe, new clip, cached 1000-step episode (server p95)", f"{p95:.1f} ms <= 100 ms", p95 <= 100


def bench_latency(base: str, job_id: str, seconds: float) -> tuple[str, str, bool]:
    """Metric written by the worker -> received by an SSE client."""
    lat_ms = [x * 1000 for x in asyncio.run(sse_latency(base, job_id, seconds))]
    p95 = percentile(lat_ms, 95)
    print(f"SSE latency over {len(lat_ms)} live records: p50 {percentile(lat_ms, 50):.0f} ms, "
          f"p95 {p95:.0f} ms, max {max(lat_ms):.0f} ms", flush=True)
    return "metric written -> SSE client (p95)", f"{p95:.0f} ms <= 500 ms", p95 <= 500


def bench_list(port: int, server_pid: int, clients: int, requests: int) -> tuple[str, str, bool]:
    """``GET /api/jobs`` under ``clients`` concurrent clients while two jobs train."""
    cpu_before = cpu_seconds(server_pid)
    lat, errors = asyncio.run(list_load(port, clients, requests))
    cpu_per_request = (cpu_seconds(server_pid) - cpu_before) / max(1, len(lat)) * 1000
    lat_ms = [x * 1000 for x in lat]
    p99 = percentile(lat_ms, 99)
    print(f"GET /api/jobs, {clients} concurrent clients x {requests}: {len(lat_ms)} requests, {errors} errors, "
          f"p50 {percentile(lat_ms, 50):.1f} ms, p99 {p99:.1f} ms, max {max(lat_ms):.1f} ms; server CPU "
          f"{cpu_per_request:.2f} ms per request (SSE polling included)", flush=True)
    return (f"GET /api/jobs, {clients} clients, 2 jobs training (p99, errors)",
            f"{p99:.1f} ms <= 50 ms, {errors} errors", p99 <= 50 and errors == 0)


def bench_memory(base: str, job_id: str, server_pid: int, seconds: float) -> tuple[str, str, bool]:
    """50 SSE clients on one running job: the server's RSS."""
    samples, events = asyncio.run(sse_memory(base, job_id, server_pid, 50, seconds))
    growth = max(samples) - samples[0]
    print(f"50 SSE clients for {seconds:.0f} s: {events} events delivered; server RSS "
          f"{' '.join(f'{s:.1f}' for s in samples)} MB; growth {growth:.1f} MB", flush=True)
    return (f"50 SSE clients, {seconds:.0f} s (RSS growth)", f"{growth:.1f} MB <= {MEMORY_BOUND_MB:.0f} MB",
            growth <= MEMORY_BOUND_MB)


if __name__ == "__main__":
    raise SystemExit(main())
