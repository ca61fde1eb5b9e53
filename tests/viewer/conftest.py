"""Fixtures of the 3D view's tests: trajectories from random actions, a running viewer, the app with a demo job."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from live_server import start_uvicorn, stop_uvicorn

from app.viewer import ViewerService


def random_qpos(env_id: str, steps: int = 60, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(qpos [T+1, nq], rewards [T]) of random actions; the episode may end early."""
    env = gym.make(env_id)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    data = env.unwrapped.data
    qpos, rewards = [data.qpos.copy()], []
    low, high = env.action_space.low, env.action_space.high
    for _ in range(steps):
        _, reward, terminated, truncated, _ = env.step(rng.uniform(low, high))
        qpos.append(data.qpos.copy())
        rewards.append(float(reward))
        if terminated or truncated:
            break
    env.close()
    return np.array(qpos), np.array(rewards)


@pytest.fixture(name="random_qpos")
def random_qpos_fixture():
    """``random_qpos(env_id, steps, seed)``: a trajectory of random actions."""
    return random_qpos


@pytest.fixture(scope="session")
def cheetah_episode() -> tuple[np.ndarray, np.ndarray]:
    return random_qpos("HalfCheetah-v5", steps=200)


@pytest.fixture
def viewer():
    service = ViewerService(fps=30)
    service.start("127.0.0.1", 0)
    try:
        yield service
    finally:
        service.stop()


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory) -> Path:
    """A demo run folder with one untrained InvertedPendulum VD-DDPG checkpoint at step 0 (job id demo-pend)."""
    from vdfp.agents import make_agent
    from vdfp.checkpoint import save_checkpoint
    from vdfp.config import TrainConfig
    from vdfp.envs import env_dims

    root = tmp_path_factory.mktemp("demos")
    run_dir = root / "pend"
    run_dir.mkdir()
    config = TrainConfig(algo="vd-ddpg", env="InvertedPendulum-v5", steps=1000).resolved()
    (run_dir / "config.json").write_text(json.dumps(config.model_dump(mode="json")))
    save_checkpoint(run_dir, 0, make_agent(config, *env_dims(config.env, config.time_feature)), config)
    return root


@pytest.fixture(scope="module")
def api(demo_dir, tmp_path_factory):
    """A real uvicorn server (job service + viewer on a free port) with the demo job ``demo-pend``; an httpx
    client on it."""
    import shutil

    import httpx

    data_dir = tmp_path_factory.mktemp("data")
    shutil.copytree(demo_dir, data_dir / "demo")
    env = {"VDFP_VIEWER_PORT": "0", "VDFP_MAX_JOBS": "1", "VDFP_REPO_DEMOS": "0"}
    proc, url = start_uvicorn(data_dir, data_dir.parent / f"server-{data_dir.name}.log", env)
    try:
        with httpx.Client(base_url=url, timeout=60) as client:
            yield client
    finally:
        stop_uvicorn(proc)
