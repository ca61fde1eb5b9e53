"""The direct message paths past viser's setters are in use, and their public fallbacks work."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from app.viewer.fastpath import camera_writer, connection_path, pose_writer
from app.viewer.wire_client import WireClient


def test_the_fast_paths_are_the_ones_in_use(viewer, cheetah_episode) -> None:
    viewer.load_episode("HalfCheetah-v5", cheetah_episode[0], view="fp")
    with WireClient(f"ws://127.0.0.1:{viewer.port}/view/fp") as client:
        client.receive_for(0.3)
        session = next(iter(viewer._sessions.values()))
        # A viser upgrade that moved these internals would silently fall back to the 10x slower setters.
        assert pose_writer(session.scene.bodies[1]).__name__ == "direct"
        assert camera_writer(session.client).__name__ == "direct"
        assert connection_path(viewer._server, session.client) == "/view/fp"
        write = pose_writer(session.scene.bodies[1])
        write([1.0, 2.0, 3.0], [1.0, 0.0, 0.0, 0.0])
        np.testing.assert_allclose(session.scene.bodies[1].position, [1.0, 2.0, 3.0])


def test_the_public_fallbacks() -> None:
    node = SimpleNamespace(position=None, wxyz=None)
    pose_writer(node)([1.0, 2.0, 3.0], [0.0, 1.0, 0.0, 0.0])
    assert node.position == [1.0, 2.0, 3.0] and node.wxyz == [0.0, 1.0, 0.0, 0.0]
    client = SimpleNamespace(camera=SimpleNamespace(position=None, look_at=None))
    camera_writer(client)(np.ones(3), np.zeros(3))
    assert list(client.camera.position) == [1, 1, 1] and list(client.camera.look_at) == [0, 0, 0]
    assert connection_path(object(), SimpleNamespace(client_id=0)) == "/"
