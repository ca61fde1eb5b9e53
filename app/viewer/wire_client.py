"""A minimal client of viser's websocket protocol, for tests and benchmarks (no browser needed).

It connects as viser's web client does (subprotocol ``viser-v<version>``), reports a camera (viser counts a
browser as connected from its first camera message), and decodes what the server sends: each websocket
message is ``[u64 msgpack size][u64 zstd size][zstd msgpack][binary buffers]`` holding a window of messages.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import msgspec
import zstandard


@dataclass
class Received:
    """What the client has seen so far."""

    windows: int = 0
    bytes: int = 0
    messages: list[dict[str, Any]] = field(default_factory=list)  # may be cleared by the caller
    all_messages: list[dict[str, Any]] = field(default_factory=list)  # kept only with keep_all
    keep_all: bool = False

    def of_type(self, name: str) -> list[dict[str, Any]]:
        return [m for m in self.messages if m.get("type") == name]


def decode_window(payload: bytes) -> list[dict[str, Any]]:
    """The messages of one websocket message from viser (binary buffers left as placeholders)."""
    inner_size = int.from_bytes(payload[0:8], "little")
    compressed_size = int.from_bytes(payload[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(payload[16 : 16 + compressed_size], inner_size)
    return list(msgspec.msgpack.decode(inner)["messages"])


def camera_message() -> bytes:
    return msgspec.msgpack.encode(
        {
            "type": "ViewerCameraMessage",
            "wxyz": (1.0, 0.0, 0.0, 0.0),
            "position": (0.0, -4.0, 1.0),
            "fov": 1.0,
            "near": 0.01,
            "far": 1000.0,
            "image_height": 480,
            "image_width": 640,
            "look_at": (0.0, 0.0, 0.0),
            "up_direction": (0.0, 0.0, 1.0),
        }
    )


class WireClient:
    """``with WireClient("ws://127.0.0.1:PORT/view/KEY") as c: c.receive_for(1.0)``."""

    def __init__(self, url: str) -> None:
        import viser
        from websockets.sync.client import connect

        self._ws = connect(url, subprotocols=[f"viser-v{viser.__version__}"], max_size=None,
                           open_timeout=10)
        self._ws.send(camera_message())
        self.received = Received()

    def send(self, message: dict[str, Any]) -> None:
        """Sends one client -> server message, e.g. ``{"type": "ShareUrlRequest"}``."""
        self._ws.send(msgspec.msgpack.encode(message))

    def __enter__(self) -> WireClient:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        self._ws.close()

    def windows(self, seconds: float) -> Iterator[list[dict[str, Any]]]:
        """Yields each window received during ``seconds`` (and records it)."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                payload = self._ws.recv(timeout=left)
            except TimeoutError:
                return
            if not isinstance(payload, bytes):
                continue
            messages = decode_window(payload)
            self.received.windows += 1
            self.received.bytes += len(payload)
            self.received.messages.extend(messages)
            if self.received.keep_all:
                self.received.all_messages.extend(messages)
            yield messages

    def receive_for(self, seconds: float) -> Received:
        for _ in self.windows(seconds):
            pass
        return self.received

    def receive_until(self, predicate: Any, timeout: float = 10.0) -> bool:
        """Receives until ``predicate(self.received)`` holds; False on timeout."""
        if predicate(self.received):
            return True
        for _ in self.windows(timeout):
            if predicate(self.received):
                return True
        return False
