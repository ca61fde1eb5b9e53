"""The MuJoCo model of an allow-listed env, built once per env id."""

from __future__ import annotations

import functools
import threading
from dataclasses import dataclass

import mujoco

from app.viewer.geometry import GeomSpec, model_geoms
from vdfp.envs import check_env_id

_lock = threading.Lock()


@dataclass(frozen=True, eq=False)
class EnvModel:
    """An env's compiled model with what the view needs of it."""

    env_id: str
    model: mujoco.MjModel
    geoms: list[GeomSpec]
    dt: float  # seconds of simulated time per env step (timestep x frame_skip)
    follow_body: int  # the body the camera follows ("torso" where there is one)


@functools.cache
def _build(env_id: str) -> EnvModel:
    import gymnasium as gym

    env = gym.make(env_id)
    try:
        base = env.unwrapped
        model = base.model
        dt = float(getattr(base, "dt", model.opt.timestep))
    finally:
        env.close()
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    follow = torso if torso >= 0 else min(1, model.nbody - 1)
    return EnvModel(env_id, model, model_geoms(model), dt, follow)


def env_model(env_id: str) -> EnvModel:
    """The :class:`EnvModel` of ``env_id``; only ids of :data:`vdfp.envs.ENVS` (``UnknownEnvError`` else)."""
    spec = check_env_id(env_id)
    with _lock:
        return _build(spec.id)
