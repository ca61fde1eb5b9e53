"""The viewer service over viser's own websocket protocol: scenes, per-browser playback, cursors, reuse."""

from __future__ import annotations

import gc
import time
import tracemalloc

import numpy as np
import pytest

from app.viewer.models import env_model
from app.viewer.playback import Playback, Track
from app.viewer.service import check_view_key, parse_connection_path
from app.viewer.wire_client import WireClient

NEW_NODE_TYPES = {"MeshMessage", "GridMessage", "FrameMessage", "IcosphereMessage", "BoxMessage",
                  "CylinderMessage"}


def ws_url(viewer, key: str, query: str = "") -> str:
    return f"ws://127.0.0.1:{viewer.port}/view/{key}{query}"


def wait_for(predicate, timeout: float = 5.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def test_a_viser_client_sees_the_scene_and_the_poses_move(viewer, cheetah_episode) -> None:
    qpos, rewards = cheetah_episode
    viewer.load_episode("HalfCheetah-v5", qpos, reward=rewards, label={"job": "j"}, view="k1")
    with WireClient(ws_url(viewer, "k1")) as client:
        assert client.receive_until(lambda r: len(r.of_type("SetPositionMessage")) >= 7 * 10)
        got = client.received
        model = env_model("HalfCheetah-v5").model
        meshes = {m["name"] for m in got.of_type("MeshMessage")}  # the capsules
        assert meshes == {f"/vdfp/b{model.geom_bodyid[g]}/g{g}" for g in range(1, model.ngeom)}
        assert [m["name"] for m in got.of_type("GridMessage")] == ["/vdfp/b0/g0"]
        theme = got.of_type("ThemeConfigurationMessage")
        assert theme and theme[-1]["show_share_button"] is False
        torso = [m["position"] for m in got.of_type("SetPositionMessage") if m["name"] == "/vdfp/b1"]
        assert len({tuple(p) for p in torso}) > 5  # it plays
    assert wait_for(lambda: viewer.view_state("k1")["clients"] == 0)


def test_each_browser_has_its_own_cursor(viewer, cheetah_episode) -> None:
    qpos, _ = cheetah_episode
    viewer.load_episode("HalfCheetah-v5", qpos)  # every view, and the default of new ones
    with WireClient(ws_url(viewer, "a")) as a, WireClient(f"ws://127.0.0.1:{viewer.port}/") as b:
        a.receive_for(0.3)
        b.receive_for(0.3)
        views = {v["view"]: v for v in viewer.views()}
        assert "a" in views and any(k.startswith("client-") for k in views)
        viewer.set_cursor("a", 150, playing=False)
        own = next(k for k in views if k.startswith("client-"))
        viewer.set_cursor(own, 10, playing=False)
        a.receive_for(0.3)
        b.receive_for(0.3)
        assert viewer.view_state("a")["t"] == 150 and viewer.view_state(own)["t"] == 10
        # each browser was sent its own frame
        last_a = [m for m in a.received.of_type("SetPositionMessage") if m["name"] == "/vdfp/b1"][-1]
        last_b = [m for m in b.received.of_type("SetPositionMessage") if m["name"] == "/vdfp/b1"][-1]
        np.testing.assert_allclose(last_a["position"][0], viewer_frame_x(qpos, 150), atol=1e-5)
        np.testing.assert_allclose(last_b["position"][0], viewer_frame_x(qpos, 10), atol=1e-5)
        # a paused view sends nothing more
        a.received.messages.clear()
        a.receive_for(0.3)
        assert not a.received.of_type("SetPositionMessage")


def viewer_frame_x(qpos: np.ndarray, t: int) -> float:
    track = Track.from_qpos("HalfCheetah-v5", qpos)
    return float(track.positions[t, 1, 0])


def test_the_websocket_url_can_carry_the_initial_cursor(viewer, cheetah_episode) -> None:
    viewer.load_episode("HalfCheetah-v5", cheetah_episode[0], view="k2")
    with WireClient(ws_url(viewer, "k2", "?t=42")) as client:
        client.receive_for(0.3)
        state = viewer.view_state("k2")
        assert (state["t"], state["playing"], state["clients"]) == (42, False, 1)


def test_loading_episodes_reuses_the_nodes_and_frees_memory(viewer, random_qpos, cheetah_episode) -> None:
    cheetah, _ = cheetah_episode
    hopper, _ = random_qpos("Hopper-v5", steps=40)
    with WireClient(ws_url(viewer, "k3")) as client:
        client.received.keep_all = True
        viewer.load_episode("HalfCheetah-v5", cheetah, view="k3")
        assert client.receive_until(lambda r: len(r.of_type("MeshMessage")) == 8)
        client.received.messages.clear()
        for _ in range(5):  # same env: the same nodes move
            viewer.load_episode("HalfCheetah-v5", cheetah, view="k3")
            client.receive_for(0.1)
        assert not [m for m in client.received.messages if m["type"] in NEW_NODE_TYPES]
        viewer.load_episode("Hopper-v5", hopper, view="k3")  # another env: removed, rebuilt under the prefix
        assert client.receive_until(lambda r: len(r.of_type("MeshMessage")) == 4)
        assert scene_nodes(client.received.all_messages) == {"/vdfp"} | {
            f"/vdfp/b{b}" for b in range(5)} | {f"/vdfp/b{g}/g{g}" for g in range(5)}
        assert {m["name"] for m in client.received.of_type("MeshMessage")} == {
            "/vdfp/b1/g1", "/vdfp/b2/g2", "/vdfp/b3/g3", "/vdfp/b4/g4"}

        def load_many(n: int) -> None:
            for i in range(n):
                viewer.load_episode("Hopper-v5" if i % 2 else "HalfCheetah-v5", hopper if i % 2 else cheetah,
                                    view="k3")
                client.receive_for(0.05)

        client.received.keep_all = False
        client.received.all_messages.clear()
        load_many(10)
        client.received.messages.clear()
        tracemalloc.start()
        gc.collect()
        before = tracemalloc.take_snapshot()
        load_many(30)
        client.received.messages.clear()
        gc.collect()
        after = tracemalloc.take_snapshot()
        tracemalloc.stop()
        diff = after.compare_to(before, "lineno")
        growth = sum(s.size_diff for s in diff)
        # One leaked HalfCheetah track alone would be ~100 kB; what is left is buffer noise (+-300 kB).
        assert growth < 1024 * 1024, f"{growth} bytes kept after 30 episodes: {diff[:5]}"
        # The scene itself does not grow: this browser's node registry holds exactly the model's nodes, and
        # viser's persistent (replayed-to-newcomers) buffer holds no scene messages of ours.
        session = next(iter(viewer._sessions.values()))
        assert wait_for(lambda: len(session.client.scene._handle_from_node_name) == 1 + 5 + 5)  # Hopper's
        persistent = viewer._server._websock_server._broadcast_buffer.message_from_id.values()
        assert not [m for m in persistent if str(getattr(m, "name", "")).startswith("/vdfp")]


def scene_nodes(messages: list[dict]) -> set[str]:
    """The scene nodes a browser has after applying ``messages`` in order."""
    nodes: set[str] = set()
    for m in messages:
        if m["type"] in NEW_NODE_TYPES:
            nodes.add(m["name"])
        elif m["type"] == "RemoveSceneNodeMessage":
            nodes.discard(m["name"])
    return {n for n in nodes if n.startswith("/vdfp")}


def test_cursor_of_every_view_and_bad_keys(viewer, cheetah_episode) -> None:
    viewer.load_episode("HalfCheetah-v5", cheetah_episode[0], view="x")
    viewer.open_view("y")
    states = viewer.set_cursor(None, 1e6, playing=False)
    assert {s["view"]: s["t"] for s in states} == {"x": 200, "y": 0 if states[1]["length"] == 0 else 200}
    for bad in ["", "a/b", "x" * 65, "../x", "a b"]:
        with pytest.raises(ValueError):
            check_view_key(bad)
    with pytest.raises(ValueError, match="qpos must have shape"):
        viewer.load_episode("HalfCheetah-v5", np.zeros((10, 3)), view="x")
    with pytest.raises(ValueError, match="one value per step"):
        viewer.load_episode("HalfCheetah-v5", cheetah_episode[0], reward=[1.0, 2.0], view="x")


def test_no_share_tunnel_even_when_a_client_asks(viewer) -> None:
    with WireClient(ws_url(viewer, "k5")) as client:
        client.receive_for(0.2)
        client.send({"type": "ShareUrlRequest"})
        client.receive_for(0.5)
    assert viewer._server._share_tunnel is None
    assert not client.received.of_type("ShareUrlUpdated")


def test_connection_paths() -> None:
    assert parse_connection_path("/view/tab-1", 3) == ("tab-1", None)
    assert parse_connection_path("/view/tab-1?t=12", 3) == ("tab-1", 12.0)
    assert parse_connection_path("/", 3) == ("client-3", None)
    assert parse_connection_path("/view/../etc?t=nan", 4) == ("client-4", None)


def test_playback_advances_loops_and_stops(random_qpos) -> None:
    qpos, _ = random_qpos("HalfCheetah-v5", steps=20)
    track = Track.from_qpos("HalfCheetah-v5", qpos)
    pb = Playback(track)
    pb.advance(track.dt * 5)
    assert pb.frame == 5
    pb.set_speed(100)
    assert pb.speed == 4.0
    pb.advance(track.dt * 5)  # 20 frames at 4x: past the end, wraps
    assert pb.playing and pb.frame < 20
    pb.loop, pb.speed = False, 1.0
    pb.seek(19)
    pb.advance(track.dt * 3)
    assert (pb.frame, pb.playing) == (20, False)
    pb.seek(-5)
    assert pb.t == 0.0
