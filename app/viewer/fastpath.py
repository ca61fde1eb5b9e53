"""The few places that reach past viser's public API, each with a public fallback.

viser's handle setters validate and compare every value (``np.allclose``) before queueing a message: about
50 us a call, 0.7 ms a HalfCheetah frame. Queueing the same messages directly costs a tenth of that; it
is what keeps the server's cost per frame under a millisecond. If viser's internals change, these fall
back to the public setters (slower, same result).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

try:
    from viser import _messages
except ImportError:  # pragma: no cover - viser is a dependency
    _messages = None  # type: ignore[assignment]

PoseWriter = Callable[[list, list], None]  # (position xyz, orientation wxyz) as lists of floats
CameraWriter = Callable[[np.ndarray, np.ndarray], None]  # (position, look_at)


def pose_writer(handle: Any) -> PoseWriter:
    """A function that moves scene node ``handle`` to a pose, as ``handle.position = ...; handle.wxyz = ...``."""
    try:
        impl = handle._impl
        queue = impl.api._queue_scene_message
        name = impl.name
        stored_pos, stored_wxyz = impl.position, impl.wxyz
        set_position, set_orientation = _messages.SetPositionMessage, _messages.SetOrientationMessage
    except AttributeError:
        def public(position: list, wxyz: list) -> None:
            handle.position = position
            handle.wxyz = wxyz

        return public

    def direct(position: list, wxyz: list) -> None:
        stored_pos[:] = position
        stored_wxyz[:] = wxyz
        queue(set_position(name, tuple(position)))
        queue(set_orientation(name, tuple(wxyz)))

    return direct


def camera_writer(client: Any) -> CameraWriter:
    """A function that points ``client``'s camera: from ``position`` at ``look_at`` (both absolute)."""
    try:
        queue = client._websock_connection.queue_message
        set_position, set_look_at = _messages.SetCameraPositionMessage, _messages.SetCameraLookAtMessage
    except AttributeError:
        def public(position: np.ndarray, look_at: np.ndarray) -> None:
            client.camera.position = position
            client.camera.look_at = look_at

        return public

    def direct(position: np.ndarray, look_at: np.ndarray) -> None:
        # The camera state on this side is left as the browser last reported it: the browser reports the
        # camera it ends up with, and the follow reads the user's orbit (position - look_at) from there.
        queue(set_position(tuple(float(v) for v in position)))
        queue(set_look_at(tuple(float(v) for v in look_at)))

    return direct


def connection_path(server: Any, client: Any) -> str:
    """The path (with query) of the websocket URL ``client`` connected with; ``/`` if unknown."""
    try:
        return str(server._websock_server._live_connections[client.client_id].request.path)
    except Exception:
        return "/"
