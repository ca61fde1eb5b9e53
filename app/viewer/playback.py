"""Playback state of a view: the episode's track, the time cursor, play / pause, speed, loop.

Pure state, no viser: the service advances it on its clock and the scenes render it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.viewer.geometry import body_poses, interpolate_poses
from app.viewer.models import env_model

MIN_SPEED, MAX_SPEED = 0.1, 4.0


def _optional_series(values: Any, length: int, name: str) -> np.ndarray | None:
    if values is None:
        return None
    array = np.asarray(values, dtype=np.float64).reshape(-1)
    if len(array) != length:
        raise ValueError(f"{name} must have one value per step ({length}), got {len(array)}")
    return array


@dataclass(eq=False)
class Track:
    """An episode ready to play: body poses of every frame and the per-step series shown beside it.

    Frame ``t`` (0..``length``) is ``qpos[t]``, the state before action ``t``; the series have one value
    per step (``length`` values), shown at frame ``t`` for step ``t``.
    """

    env_id: str
    qpos: np.ndarray  # [length + 1, nq]
    positions: np.ndarray  # [length + 1, nbody, 3]
    quats: np.ndarray  # [length + 1, nbody, 4]
    dt: float
    reward: np.ndarray | None = None
    predicted: np.ndarray | None = None
    mc_return: np.ndarray | None = None
    label: dict[str, Any] = field(default_factory=dict)

    @property
    def length(self) -> int:
        return len(self.qpos) - 1

    @classmethod
    def from_qpos(
        cls,
        env_id: str,
        qpos: np.ndarray,
        *,
        reward: Any = None,
        predicted: Any = None,
        mc_return: Any = None,
        label: dict[str, Any] | None = None,
    ) -> Track:
        """Builds the track of ``qpos`` [T+1, nq] of an allow-listed env; series of T values (or None)."""
        env = env_model(env_id)
        qpos = np.array(qpos, dtype=np.float64)
        if qpos.ndim != 2 or len(qpos) < 1:
            raise ValueError(f"qpos must have shape [T+1, nq], got {list(qpos.shape)}")
        if not np.all(np.isfinite(qpos)):
            raise ValueError("qpos must be finite")
        positions, quats = body_poses(env.model, qpos)
        steps = len(qpos) - 1
        return cls(
            env_id=env.env_id,
            qpos=qpos,
            positions=positions,
            quats=quats,
            dt=env.dt,
            reward=_optional_series(reward, steps, "reward"),
            predicted=_optional_series(predicted, steps, "predicted"),
            mc_return=_optional_series(mc_return, steps, "mc_return"),
            label=dict(label or {}),
        )

    def poses(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Body poses at the fractional frame ``t``."""
        return interpolate_poses(self.positions, self.quats, t)

    def readout(self, frame: int) -> dict[str, float | None]:
        """Reward, predicted value and MC return of step ``frame`` (None past the last step or if unknown)."""

        def at(series: np.ndarray | None) -> float | None:
            return float(series[frame]) if series is not None and 0 <= frame < len(series) else None

        return {"reward": at(self.reward), "predicted": at(self.predicted), "mc_return": at(self.mc_return)}


@dataclass(eq=False)
class Playback:
    """The cursor over a :class:`Track`. ``t`` is a fractional frame; the frame shown is ``floor(t)``."""

    track: Track | None = None
    t: float = 0.0
    playing: bool = True
    speed: float = 1.0
    loop: bool = True

    @property
    def frame(self) -> int:
        return int(math.floor(self.t))

    @property
    def length(self) -> int:
        return self.track.length if self.track is not None else 0

    def load(self, track: Track) -> None:
        """Shows ``track`` from its first frame, playing."""
        self.track = track
        self.t = 0.0
        self.playing = True

    def seek(self, t: float) -> None:
        """Moves the cursor to frame ``t``, clamped to the episode."""
        self.t = min(max(float(t), 0.0), float(self.length))

    def set_speed(self, speed: float) -> None:
        self.speed = min(max(float(speed), MIN_SPEED), MAX_SPEED)

    def advance(self, seconds: float) -> None:
        """Moves the cursor by ``seconds`` of wall time at ``speed`` x real time (one frame per ``dt``)."""
        if not self.playing or self.track is None or self.length == 0:
            return
        t = self.t + seconds * self.speed / self.track.dt
        if t >= self.length:
            if self.loop:
                t = t % (self.length + 1)  # dwell one frame on the last state, then start again
            else:
                t = float(self.length)
                self.playing = False
        self.t = t
