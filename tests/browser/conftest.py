"""A real server and a real browser for the dashboard's tests.

The server is ``uvicorn app.main:app`` in a subprocess on a free port, with its data directory in a temporary
folder; the browser is Debian's Chromium driven by Playwright, with a fresh profile and every background
service that would reach the internet switched off. Screenshots go to ``test-artifacts/`` (git-ignored).
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

import pytest
from live_server import free_port, start_uvicorn, stop_uvicorn

REPO = Path(__file__).resolve().parents[2]
ARTIFACTS = REPO / "test-artifacts"
CHROMIUM = os.environ.get("VDFP_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--disable-quic", "--no-first-run",
]
LOCAL_HOSTS = {"127.0.0.1"}


@dataclass
class Server:
    url: str
    data_dir: Path
    process: subprocess.Popen
    log: Path

    def get(self, path: str) -> bytes:
        with urllib.request.urlopen(self.url + path, timeout=10) as r:
            return r.read()

    def post(self, path: str, body: object | None = None) -> bytes:
        data = json.dumps(body if body is not None else {}).encode()
        req = urllib.request.Request(self.url + path, data=data, method="POST",
                                     headers={"Content-Type": "application/json"})
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.read()


def start_server(data_dir: Path, max_jobs: int = 2, extra_env: dict[str, str] | None = None) -> Server:
    log = data_dir / "server.log"
    env = {"VDFP_MAX_JOBS": str(max_jobs), "VDFP_VIEWER_PORT": str(free_port()), "VDFP_REPO_DEMOS": "0",
           "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO), **(extra_env or {})}
    proc, url = start_uvicorn(data_dir, log, env)
    return Server(url, data_dir, proc, log)


def stop_server(server: Server) -> None:
    """SIGTERM lets the app stop its workers (each writes a final checkpoint); then the whole group goes."""
    stop_uvicorn(server.process)


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    s = start_server(tmp_path_factory.mktemp("vdfp-data"))
    try:
        yield s
    finally:
        stop_server(s)


@pytest.fixture
def make_server() -> Iterator[object]:
    """Starts further servers (own data directory and settings) for one test; all stopped after it."""
    started: list[Server] = []

    def make(data_dir: Path, **kwargs: object) -> Server:
        s = start_server(data_dir, **kwargs)
        started.append(s)
        return s

    try:
        yield make
    finally:
        for s in started:
            stop_server(s)


@pytest.fixture(scope="session")
def browser_context() -> Iterator[object]:
    if not Path(CHROMIUM).exists():
        pytest.skip(f"no Chromium at {CHROMIUM} (scripts/setup.sh --with-browser installs it)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with tempfile.TemporaryDirectory(prefix="vdfp-chromium-") as profile, sync_api.sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
            viewport={"width": 1280, "height": 800})
        try:
            yield context
        finally:
            context.close()


@dataclass
class PageWatch:
    """What a page did: every request's URL, console errors, uncaught exceptions."""

    requests: list[str] = field(default_factory=list)
    console_errors: list[str] = field(default_factory=list)
    page_errors: list[str] = field(default_factory=list)

    def external_requests(self) -> list[str]:
        out = []
        for url in self.requests:
            parts = urlsplit(url)
            if parts.scheme in ("data", "blob", "about"):
                continue
            if parts.hostname not in LOCAL_HOSTS:
                out.append(url)
        return out

    def errors(self, allowed: tuple[str, ...] = ()) -> list[str]:
        return [e for e in self.console_errors + self.page_errors if not any(a in e for a in allowed)]


@pytest.fixture
def page(browser_context) -> Iterator[tuple[object, PageWatch]]:
    watch = PageWatch()
    pg = browser_context.new_page()
    pg.set_viewport_size({"width": 1280, "height": 800})
    pg.on("request", lambda r: watch.requests.append(r.url))
    pg.on("websocket", lambda ws: watch.requests.append(ws.url))
    pg.on("console", lambda m: watch.console_errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: watch.page_errors.append(str(e)))
    try:
        yield pg, watch
    finally:
        pg.close()


@pytest.fixture(scope="session")
def artifacts() -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS
