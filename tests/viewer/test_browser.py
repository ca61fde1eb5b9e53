"""The view in a real browser (Debian's Chromium, software WebGL): it draws the robot, follows the cursor and
loads nothing from outside 127.0.0.1. Screenshots go to test-artifacts/."""

from __future__ import annotations

import shutil
import tempfile
import threading
import time
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import pytest

sync_api = pytest.importorskip("playwright.sync_api")
Image = pytest.importorskip("PIL.Image")

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--disable-quic", "--no-first-run",
                 "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]

pytestmark = pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="needs Chromium")


def brown_pixels(png: Path) -> int:
    """Pixels of the HalfCheetah's colours (rgba 0.8 0.6 0.4 / 0.9 0.6 0.6, shaded) left of the GUI panel."""
    image = np.asarray(Image.open(png).convert("RGB")).astype(int)[:, :600]
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return int(np.sum((r > g + 25) & (g >= b - 10) & (r > 80)))


def host_of(url: str) -> str | None:
    """The host a request goes to; None for data: URLs (nothing leaves the page)."""
    if url.startswith("data:"):
        return None
    if url.startswith("blob:"):  # an object URL names the page's origin
        url = url[5:]
    return urlsplit(url).hostname or url[:40]


def test_the_view_draws_the_robot_and_follows_the_cursor(viewer, cheetah_episode) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    viewer.load_episode("HalfCheetah-v5", cheetah_episode[0], reward=cheetah_episode[1], view="pw")
    viewer.set_cursor("pw", 0, playing=False)
    hosts: set[str | None] = set()
    first, second = ARTIFACTS / "viewer_t0.png", ARTIFACTS / "viewer_t150.png"
    in_thread(lambda: run_browser(viewer, hosts, first, second))
    a = np.asarray(Image.open(first).convert("L"), dtype=float)
    b = np.asarray(Image.open(second).convert("L"), dtype=float)
    assert a.std() > 10, "blank screenshot"
    assert brown_pixels(first) > 300 and brown_pixels(second) > 300, "no robot in view"
    assert np.abs(a - b).mean() > 0.5, "the view did not change with the cursor"
    assert hosts - {None} == {"127.0.0.1"}, hosts


def in_thread(fn) -> None:
    """Runs ``fn`` in a thread of its own: Playwright's sync API refuses to start in a thread whose asyncio loop
    already runs (another suite's session-wide Playwright does that to the main thread)."""
    errors: list[BaseException] = []

    def run() -> None:
        try:
            fn()
        except BaseException as exc:  # re-raised in the test's thread
            errors.append(exc)

    thread = threading.Thread(target=run, name="viewer-browser-test")
    thread.start()
    thread.join(timeout=120)
    assert not thread.is_alive(), "the browser session hung"
    if errors:
        raise errors[0]


def run_browser(viewer, hosts: set[str | None], first: Path, second: Path) -> None:
    """Opens the view, screenshots frame 0, moves the cursor to 150, screenshots again."""
    with sync_api.sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        browser = p.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
            viewport={"width": 960, "height": 600})
        try:
            page = browser.new_page()
            page.on("request", lambda request: hosts.add(host_of(request.url)))
            page.on("websocket", lambda ws: hosts.add(host_of(ws.url)))
            page.goto(viewer.address("pw")["view_url"])
            deadline = time.monotonic() + 30
            while viewer.view_state("pw")["clients"] < 1 and time.monotonic() < deadline:
                page.wait_for_timeout(200)
            assert viewer.view_state("pw")["clients"] == 1
            page.wait_for_timeout(2500)  # first frames, shader compilation in SwiftShader
            page.screenshot(path=str(first))
            viewer.set_cursor("pw", 150)
            page.wait_for_timeout(1500)
            page.screenshot(path=str(second))
        finally:
            browser.close()
