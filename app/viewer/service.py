"""The viewer service: one viser server, its views (playback states) and a scene and GUI per browser.

Usable without FastAPI::

    service = ViewerService()
    service.start("127.0.0.1", 8081)
    service.load_episode("HalfCheetah-v5", qpos, reward=rewards)
    service.set_cursor("tab-1", 120)
    service.stop()

Threads: viser runs its own event loop thread; this service adds one clock thread that advances the views
that are playing and pushes the body poses of the frame to each browser, at ``fps``. One lock guards all
state; viser's GUI callbacks (on viser's threads) take it too.
"""

from __future__ import annotations

import logging
import re
import socket
import threading
import time
import warnings
from collections import OrderedDict, deque
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import parse_qs, urlsplit

import numpy as np

from app.viewer.fastpath import camera_writer, connection_path
from app.viewer.models import env_model
from app.viewer.playback import MAX_SPEED, MIN_SPEED, Playback, Track
from app.viewer.scene import ModelScene

log = logging.getLogger("vdfp.viewer")
VIEW_KEY = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
SCENE_PREFIX = "/vdfp"
# Where the camera starts relative to the followed body: beside the robot (-y), a little above, a little behind.
CAMERA_OFFSET = np.array([-0.6, -3.0, 0.9])


# A browser that leaves between two frames: the clock may queue its last frame before viser's disconnect
# callback has run; viser warns and drops it, which is what should happen.
warnings.filterwarnings("ignore", message=r"Queued a \w+ on a closed connection", category=UserWarning)


class UnknownViewError(KeyError):
    pass


def _refuse_share_url(verbose: bool = True) -> None:
    log.warning("3D view: a browser asked for a public share URL; refused (the view stays on this machine)")
    return None


def check_host_bindable(host: str) -> None:
    """``OSError`` if no socket can be bound on ``host`` (an address this machine does not have).

    viser treats every bind error as a port in use and tries the next port, one after another, so an
    unbindable host would hang start-up for minutes; a port in use is left to viser (it takes the next one).
    """
    infos = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as probe:
        probe.bind(address)


def check_view_key(key: str) -> str:
    """``key`` if it is a valid view key (``[A-Za-z0-9_-]{1,64}``), else ``ValueError``."""
    if not isinstance(key, str) or not VIEW_KEY.match(key):
        raise ValueError(f"view key must match {VIEW_KEY.pattern}, got {key!r}")
    return key


def parse_connection_path(path: str, client_id: int) -> tuple[str, float | None]:
    """(view key, initial t) from the websocket URL path a browser opened, e.g. ``/view/tab-1?t=40``.

    Any other path gives the browser a view of its own, ``client-<id>``.
    """
    parts = urlsplit(path or "/")
    match = re.match(r"^/view/([A-Za-z0-9_-]{1,64})/?$", parts.path)
    key = match.group(1) if match else f"client-{client_id}"
    t = None
    values = parse_qs(parts.query).get("t")
    if values:
        try:
            t = float(values[0])
        except ValueError:
            t = None
        if t is not None and not np.isfinite(t):
            t = None
    return key, t


def same_episode(old: Track | None, new: Track) -> bool:
    """Whether ``new`` is the episode ``old`` shows (the same run of the same checkpoint and seed)."""
    if old is None or old.env_id != new.env_id or old.length != new.length:
        return False
    keys = ("job", "step", "seed")
    return all(k in new.label for k in keys) and all(old.label.get(k) == new.label[k] for k in keys)


@dataclass(eq=False)
class ViewState:
    """One playback state and the browsers that show it."""

    key: str
    playback: Playback
    sessions: set[int] = field(default_factory=set)
    version: int = 0  # bumped whenever the integer t, playing, speed, loop or the episode changes

    def snapshot(self) -> dict[str, Any]:
        pb = self.playback
        return {
            "view": self.key,
            "t": pb.frame,
            "length": pb.length,
            "playing": pb.playing,
            "speed": pb.speed,
            "loop": pb.loop,
            "episode": dict(pb.track.label, env=pb.track.env_id) if pb.track is not None else None,
            "clients": len(self.sessions),
            "version": self.version,
        }


@dataclass(eq=False)
class ClientSession:
    """What one browser connection has: its scene nodes, its GUI, what it last rendered."""

    client: Any  # viser.ClientHandle
    view: ViewState
    scene: ModelScene | None = None
    env_id: str | None = None
    track: Track | None = None
    rendered_t: float | None = None
    rendered_frame: int = -1
    follow: bool = True
    look_height: float | None = None  # the camera looks at the followed body's x, y at this height
    camera: Any = None  # fastpath.CameraWriter
    gui: dict[str, Any] = field(default_factory=dict)
    shown: dict[str, Any] = field(default_factory=dict)  # GUI values last sent
    errors: int = 0


class ViewerService:
    """One viser server with a playback per view and a scene per browser. See the module docstring."""

    def __init__(self, fps: float = 40.0, max_views: int = 64) -> None:
        self.fps = float(fps)
        self.max_views = int(max_views)
        self._lock = threading.RLock()
        self._server: Any = None
        self._views: OrderedDict[str, ViewState] = OrderedDict()
        self._sessions: dict[int, ClientSession] = {}
        self._default_track: Track | None = None
        self._clock: threading.Thread | None = None
        self._stop = threading.Event()
        self.render_seconds: deque[float] = deque(maxlen=600)  # server cost of the last frames, per browser
        self.frames_sent = 0

    # ---- lifecycle -------------------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        return self._server is not None

    def start(self, host: str = "127.0.0.1", port: int = 8081) -> None:
        """Starts viser on ``host:port`` (port 0: any free port; a port in use: the next free one) and the
        clock thread. ``OSError`` if ``host`` cannot be bound."""
        import viser

        with self._lock:
            if self._server is not None:
                return
            check_host_bindable(host)
            server = viser.ViserServer(host=host, port=port, verbose=False)
            # The share button asks a public relay for a URL; the view is meant to stay on this machine.
            server.gui.configure_theme(show_share_button=False, control_width="small")
            # Hiding the button is not enough: any websocket client could still send ShareUrlRequest, and
            # viser would open a tunnel to its public relay. The view stays on this machine.
            server.request_share_url = _refuse_share_url
            server.gui.set_panel_label("VDFP Lab")
            server.on_client_connect(self._on_connect)
            server.on_client_disconnect(self._on_disconnect)
            self._server = server
            self._stop.clear()
            self._clock = threading.Thread(target=self._run_clock, name="vdfp-viewer-clock", daemon=True)
            self._clock.start()

    def stop(self) -> None:
        """Stops the clock and the viser server; the views are forgotten."""
        with self._lock:
            server, self._server = self._server, None
            clock, self._clock = self._clock, None
            self._stop.set()
        if clock is not None:
            clock.join(timeout=5.0)
        if server is not None:
            server.stop()
        with self._lock:
            self._sessions.clear()
            self._views.clear()
            self._default_track = None

    @property
    def host(self) -> str | None:
        return self._server.get_host() if self._server is not None else None

    @property
    def port(self) -> int | None:
        return self._server.get_port() if self._server is not None else None

    def address(self, view: str | None = None, host: str | None = None) -> dict[str, Any]:
        """Where browsers find the view: ``url`` (a view of its own) and ``view_url`` (for view key ``view``).

        ``host`` overrides the host written into the URLs (the app passes the host the browser used when
        viser listens on every interface).
        """
        if view is not None:
            check_view_key(view)
        if self._server is None:
            return {"running": False, "available": False, "host": None, "port": None, "url": None,
                    "view": view, "view_url": None, "fps": self.fps}
        shown = host or self.host
        if shown in ("0.0.0.0", "::", ""):
            shown = "127.0.0.1"
        if ":" in shown and not shown.startswith("["):
            shown = f"[{shown}]"
        base = f"http://{shown}:{self.port}/"
        view_url = f"{base}?websocket=ws://{shown}:{self.port}/view/{view}" if view else None
        return {"running": True, "available": True, "host": self.host, "port": self.port, "url": base,
                "view": view, "view_url": view_url, "fps": self.fps}

    # ---- views -----------------------------------------------------------------------------------------
    def _view(self, key: str) -> ViewState:
        """The view ``key``, created (with the default episode) if new; the oldest idle views are dropped."""
        view = self._views.get(key)
        if view is None:
            view = ViewState(key, Playback(track=self._default_track))
            self._views[key] = view
            idle = [k for k, v in self._views.items() if not v.sessions and k != key]
            for k in idle[: max(0, len(self._views) - self.max_views)]:
                del self._views[k]
        else:
            self._views.move_to_end(key)
        return view

    def open_view(self, key: str) -> dict[str, Any]:
        """The state of view ``key``, created (with the default episode) if new."""
        check_view_key(key)
        with self._lock:
            return self._view(key).snapshot()

    def view_state(self, key: str) -> dict[str, Any]:
        """The state of view ``key`` (``UnknownViewError`` if there is none)."""
        check_view_key(key)
        with self._lock:
            view = self._views.get(key)
            if view is None:
                raise UnknownViewError(key)
            return view.snapshot()

    def view_version(self, key: str) -> int | None:
        with self._lock:
            view = self._views.get(key)
            return view.version if view is not None else None

    def views(self) -> list[dict[str, Any]]:
        with self._lock:
            return [v.snapshot() for v in self._views.values()]

    def load_episode(
        self,
        env_id: str,
        qpos: np.ndarray,
        *,
        reward: Any = None,
        predicted: Any = None,
        mc_return: Any = None,
        label: dict[str, Any] | None = None,
        view: str | None = None,
    ) -> dict[str, Any]:
        """Shows an episode (``qpos`` [T+1, nq] and per-step series of T values) in view ``view``.

        ``view=None``: in every view, and in the views created later. It plays from frame 0, unless the view
        already shows the same episode (same env, length and ``label`` job, step, seed): then only the series
        change and the cursor stays. Returns the state of the view (for ``None``: the episode and its length).
        """
        if view is not None:
            check_view_key(view)
        track = Track.from_qpos(
            env_id, qpos, reward=reward, predicted=predicted, mc_return=mc_return, label=label
        )
        with self._lock:
            targets = [self._view(view)] if view is not None else list(self._views.values())
            if view is None:
                self._default_track = track
            for state in targets:
                if same_episode(state.playback.track, track):
                    state.playback.track = track  # new predictions (clip, K) of the same run: keep the cursor
                else:
                    state.playback.load(track)
                state.version += 1
            if view is not None:
                return targets[0].snapshot()
            return {"view": None, "length": track.length, "episode": dict(track.label, env=track.env_id)}

    def set_cursor(self, view: str | None, t: float, playing: bool | None = None) -> list[dict[str, Any]]:
        """Moves the cursor of view ``view`` (``None``: of every view) to frame ``t``; optionally play/pause."""
        if view is not None:
            check_view_key(view)
        with self._lock:
            targets = [self._view(view)] if view is not None else list(self._views.values())
            for state in targets:
                state.playback.seek(t)
                if playing is not None:
                    state.playback.playing = bool(playing)
                state.version += 1
            return [s.snapshot() for s in targets]

    # ---- browsers ----------------------------------------------------------------------------------------
    def _on_connect(self, client: Any) -> None:
        key, t = parse_connection_path(connection_path(self._server, client), client.client_id)
        with self._lock:
            if self._server is None:
                return
            view = self._view(key)
            view.sessions.add(client.client_id)
            if t is not None:
                view.playback.seek(t)
                view.playback.playing = False
            view.version += 1
            session = ClientSession(client=client, view=view, camera=camera_writer(client))
            self._sessions[client.client_id] = session
            self._build_gui(session)
            self._render(session)

    def _on_disconnect(self, client: Any) -> None:
        with self._lock:
            session = self._sessions.pop(client.client_id, None)
            if session is not None:
                session.view.sessions.discard(client.client_id)
                session.view.version += 1

    def _build_gui(self, session: ClientSession) -> None:
        gui = session.client.gui
        pb = session.view.playback
        g = session.gui
        with gui.add_folder("Playback"):
            g["play"] = gui.add_button("Pause" if pb.playing else "Play")
            g["t"] = gui.add_slider("t", min=0, max=max(pb.length, 1), step=1, initial_value=pb.frame)
            g["speed"] = gui.add_slider("Speed", min=MIN_SPEED, max=MAX_SPEED, step=0.1,
                                        initial_value=pb.speed)
            g["loop"] = gui.add_checkbox("Loop", initial_value=pb.loop)
            g["follow"] = gui.add_checkbox("Follow torso", initial_value=session.follow)
        with gui.add_folder("Now"):
            g["readout"] = gui.add_markdown(self._readout(pb))
        g["episode"] = gui.add_markdown(self._episode_label(pb))
        session.shown.update(playing=pb.playing, speed=pb.speed, loop=pb.loop, length=pb.length)

        def user(event: Any) -> bool:
            return event.client is not None  # assignments from this side fire callbacks too

        @g["play"].on_click
        def _(event: Any) -> None:
            with self._lock:
                state = session.view.playback
                if not state.playing and state.frame >= state.length and not state.loop:
                    state.seek(0)
                state.playing = not state.playing
                session.view.version += 1

        @g["t"].on_update
        def _(event: Any) -> None:
            if user(event):
                with self._lock:
                    session.view.playback.seek(g["t"].value)
                    session.view.playback.playing = False
                    session.view.version += 1

        @g["speed"].on_update
        def _(event: Any) -> None:
            if user(event):
                with self._lock:
                    session.view.playback.set_speed(g["speed"].value)
                    session.view.version += 1

        @g["loop"].on_update
        def _(event: Any) -> None:
            if user(event):
                with self._lock:
                    session.view.playback.loop = bool(g["loop"].value)
                    session.view.version += 1

        @g["follow"].on_update
        def _(event: Any) -> None:
            if user(event):
                with self._lock:
                    session.follow = bool(g["follow"].value)

    @staticmethod
    def _readout(pb: Playback) -> str:
        if pb.track is None:
            return "No episode loaded."
        values = pb.track.readout(pb.frame)

        def fmt(v: float | None) -> str:
            return "–" if v is None else f"{v:.3f}"

        return (
            f"**t** {pb.frame} / {pb.length}  \n**reward** {fmt(values['reward'])}  \n"
            f"**predicted value** {fmt(values['predicted'])}  \n**MC return** {fmt(values['mc_return'])}"
        )

    @staticmethod
    def _episode_label(pb: Playback) -> str:
        if pb.track is None:
            return ""
        label = pb.track.label
        parts = [pb.track.env_id] + [f"{k} {label[k]}" for k in ("job", "step", "seed") if k in label]
        return " · ".join(str(p) for p in parts)

    # ---- rendering ---------------------------------------------------------------------------------------
    def _place_camera(self, session: ClientSession, target: np.ndarray) -> None:
        camera = session.client.camera
        camera.position = target + CAMERA_OFFSET
        camera.look_at = target
        session.look_height = float(target[2])

    def _follow(self, session: ClientSession, target: np.ndarray) -> None:
        # Absolute, not incremental: the browser's reports of its camera lag the frames sent, so adding
        # each frame's displacement to the reported camera would lose some and drift behind the robot.
        # The user's orbit (position - look_at, as last reported) is kept.
        camera = session.client.camera
        look_at = np.array([target[0], target[1], session.look_height])
        session.camera(look_at + (camera.position - camera.look_at), look_at)

    def _render(self, session: ClientSession) -> None:
        """Brings one browser up to date with its view; cheap when nothing changed."""
        pb = session.view.playback
        track = pb.track
        client = session.client
        started = time.perf_counter()
        with client.atomic():
            if track is not session.track:
                if track is None or session.env_id != track.env_id:
                    if session.scene is not None:
                        session.scene.remove()
                        session.scene = None
                    if track is not None:
                        session.scene = ModelScene(client.scene, env_model(track.env_id).geoms, SCENE_PREFIX)
                    session.env_id = track.env_id if track is not None else None
                session.track = track
                session.rendered_t = None
                session.rendered_frame = -1
                session.look_height = None
                g = session.gui
                g["t"].max = max(pb.length, 1)
                g["episode"].content = self._episode_label(pb)
            if track is None:
                if session.rendered_frame != -2:
                    session.gui["readout"].content = self._readout(pb)
                    session.rendered_frame = -2
                return
            self._sync_controls(session)
            if session.rendered_t == pb.t:
                return
            assert session.scene is not None
            positions, quats = track.poses(pb.t)
            session.scene.set_poses(positions, quats)
            follow = positions[env_model(track.env_id).follow_body]
            if session.look_height is None:
                self._place_camera(session, follow)
            elif session.follow:
                self._follow(session, follow)
            if pb.frame != session.rendered_frame:
                session.gui["t"].value = pb.frame
                session.gui["readout"].content = self._readout(pb)
                session.rendered_frame = pb.frame
            session.rendered_t = pb.t
        self.frames_sent += 1
        self.render_seconds.append(time.perf_counter() - started)

    def _sync_controls(self, session: ClientSession) -> None:
        pb, shown, g = session.view.playback, session.shown, session.gui
        if shown.get("playing") != pb.playing:
            g["play"].label = "Pause" if pb.playing else "Play"
            shown["playing"] = pb.playing
        if shown.get("speed") != pb.speed:
            g["speed"].value = pb.speed
            shown["speed"] = pb.speed
        if shown.get("loop") != pb.loop:
            g["loop"].value = pb.loop
            shown["loop"] = pb.loop

    def tick(self, seconds: float) -> None:
        """Advances every playing view by ``seconds`` and renders every browser (the clock calls this)."""
        with self._lock:
            for view in self._views.values():
                before = (view.playback.frame, view.playback.playing)
                view.playback.advance(seconds)
                if (view.playback.frame, view.playback.playing) != before:
                    view.version += 1
            for session in list(self._sessions.values()):
                try:
                    self._render(session)
                except Exception:  # e.g. a browser that went away mid-frame; its disconnect follows
                    session.rendered_t = None
                    session.errors += 1
                    if session.errors == 1:
                        log.exception("3D view: rendering for browser %s failed", session.client.client_id)

    def _run_clock(self) -> None:
        period = 1.0 / self.fps
        last = next_at = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            self.tick(now - last)
            last = now
            next_at += period
            delay = next_at - time.monotonic()
            if delay < -period:  # fell behind (a busy machine): do not try to catch up in a burst
                next_at = time.monotonic()
                delay = 0.0
            self._stop.wait(max(delay, 0.0))
