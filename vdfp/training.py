"""The training loop shared by the CLI and the job worker: act, store, update, and write the run folder.

Read top to bottom: set-up (or resume), then per step: live control changes, act with exploration noise, step
the env, store the step, the agent's scheduled updates, and the bookkeeping (episode, train, eval, checkpoint
and value records). It stops at ``config.steps`` or when ``should_stop()`` turns true (SIGTERM in the CLI), in both
cases after a final checkpoint.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .agents import Agent, make_agent
from .checkpoint import (
    drop_training_state,
    latest_checkpoint,
    list_checkpoints,
    load_agent,
    load_training_state,
    save_checkpoint,
)
from .config import TrainConfig
from .control import ControlWatcher
from .envs import make_env, to_env_action
from .probe import ValueProbe
from .replay import Replay
from .run_folder import RunFolder

Record = dict[str, Any]


def evaluate_policy(agent: Agent, config: TrainConfig, episodes: int, seed: int) -> list[float]:
    """Returns (original reward) of ``episodes`` deterministic episodes on a separate env."""
    env = make_env(config.env, config.delay_mode, config.delay, config.time_feature)
    low, high = env.action_space.low, env.action_space.high
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        total, done = 0.0, False
        while not done:
            obs, _, terminated, truncated, info = env.step(to_env_action(agent.act(obs), low, high))
            total += info["original_reward"]
            done = terminated or truncated
        returns.append(total)
    env.close()
    return returns


class Trainer:
    """One run: its env, agent, replay and run folder."""

    def __init__(self, config: TrainConfig, run_dir: Path | str, *, resume: bool = False,
                 on_record: Callable[[Record], None] | None = None):
        self.config = config.resolved()
        c = self.config
        torch.set_num_threads(c.threads)
        self.run = RunFolder(run_dir, on_record)
        self.env = make_env(c.env, c.delay_mode, c.delay, c.time_feature)
        self.obs_dim = self.env.observation_space.shape[0]
        self.action_dim = self.env.action_space.shape[0]
        self.low, self.high = self.env.action_space.low, self.env.action_space.high
        self.replay = Replay(self.obs_dim, self.action_dim, c.buffer_size)
        self.step = 0
        self.episode = 0
        self.rng = np.random.default_rng(c.seed)
        for stale in Path(self.run.path, "ckpt").glob(".tmp_step_*"):  # left by a worker killed mid-write
            shutil.rmtree(stale, ignore_errors=True)
        if resume:
            self._resume()
        else:
            torch.manual_seed(c.seed)
            self.agent = make_agent(c, self.obs_dim, self.action_dim)
            self.run.write_config(c)
            self.run.log(f"start {c.algo} on {c.env} for {c.steps} steps (seed {c.seed})")
        self.control = ControlWatcher(self.run.path)

    def _resume(self) -> None:
        info = latest_checkpoint(self.run.path, resumable=True)
        if info is None:
            raise FileNotFoundError(f"{self.run.path}: no resumable checkpoint to resume from")
        self.agent, _, _ = load_agent(info.path, algo=self.config.algo, env=self.config.env)
        loop = load_training_state(info.path, self.agent, self.replay)
        self.step, self.episode = loop["step"], loop["episode"]
        self.rng.bit_generator.state = loop["rng"]
        self.agent.beta, self.agent.clip = loop.get("beta", self.agent.beta), loop.get("clip", self.agent.clip)
        # The interrupted episode cannot be continued (the simulator state is not saved); its steps stay in the
        # replay as a truncated episode and training goes on with a fresh one.
        if self.replay.size_total > self.replay.closed:
            self.replay.close_episode()
        self.run.log(f"resume from {info.path.name} at step {self.step}")

    # ---- records ----
    def emit(self, kind: str, **fields: Any) -> Record:
        return self.run.emit(kind, self.step, **fields)

    def checkpoint(self) -> None:
        previous = list_checkpoints(self.run.path)
        loop = {"step": self.step, "episode": self.episode, "rng": self.rng.bit_generator.state,
                "beta": self.agent.beta, "clip": self.agent.clip}
        info = save_checkpoint(self.run.path, self.step, self.agent, self.config, replay=self.replay,
                               loop_state=loop)
        for old in previous:
            if old.step != info.step:
                drop_training_state(old)
        self.emit("checkpoint", path=str(info.path.relative_to(self.run.path)))
        if self.config.probe_every == 0:
            self.value_record()

    def value_record(self) -> None:
        probe = ValueProbe(self.agent, self.config, self.step)
        result = probe.evaluate(probe.episode(self.config.seed + 10_000), clip=self.agent.clip,
                                samples=self.config.probe_samples)
        self.emit("value", clip=result["clip"], samples=result["samples"], **result["summary"])

    def apply_control(self) -> None:
        changed = {}
        for key, value in self.control.poll().items():
            if getattr(self.agent, key) != value:
                setattr(self.agent, key, value)
                changed[key] = value
        if changed:
            self.emit("control", **changed)
            self.run.log(f"control {changed}")

    # ---- the loop ----
    def train(self, should_stop: Callable[[], bool] = lambda: False,
              on_step: Callable[[Trainer], None] | None = None) -> str:
        c = self.config
        self.emit("status", status="running", total=c.steps)
        obs, _ = self.env.reset(seed=c.seed + self.episode)
        episode_return = episode_delivered = 0.0
        episode_length = 0
        last_time, last_step = time.perf_counter(), self.step
        stopped = False
        while self.step < c.steps:
            if should_stop():
                stopped = True
                break
            self.apply_control()
            action = self.agent.act(obs)
            if c.exploration_noise > 0:
                action = np.clip(action + self.rng.normal(0.0, c.exploration_noise, self.action_dim), -1.0, 1.0)
            next_obs, delivered, terminated, truncated, info = self.env.step(to_env_action(action, self.low, self.high))
            over = terminated or truncated
            self.replay.add(obs, action, delivered, next_obs, terminated, over)
            self.agent.update(self.replay, self.step, self.rng)
            self.step += 1
            episode_return += info["original_reward"]
            episode_delivered += delivered
            episode_length += 1
            obs = next_obs
            if over:
                self.episode += 1
                self.emit("episode", episode=self.episode, length=episode_length,
                          delivered_return=episode_delivered, **{"return": episode_return})
                obs, _ = self.env.reset(seed=c.seed + self.episode)
                episode_return = episode_delivered = 0.0
                episode_length = 0
            if self.step % c.log_every == 0:
                now = time.perf_counter()
                sps = (self.step - last_step) / max(now - last_time, 1e-9)
                last_time, last_step = now, self.step
                self.emit("train", phase=self.agent.phase(self.step - 1), sps=round(sps, 2),
                          **self.agent.losses.pop_means())
            if c.eval_every and self.step % c.eval_every == 0:
                returns = evaluate_policy(self.agent, c, c.eval_episodes, c.seed + 100_000 + self.step)
                self.emit("eval", returns=returns, **{"return": float(np.mean(returns))})
            if c.checkpoint_every and self.step % c.checkpoint_every == 0 and self.step < c.steps:
                self.checkpoint()
            elif c.probe_every and self.step % c.probe_every == 0:
                self.value_record()
            if on_step is not None:
                on_step(self)
        self.checkpoint()
        status = "stopped" if stopped else "completed"
        self.emit("status", status=status, total=c.steps)
        self.run.log(f"{status} at step {self.step}")
        return status

    def close(self) -> None:
        self.env.close()
        self.run.close()


def train(config: TrainConfig, run_dir: Path | str, *, resume: bool = False,
          on_record: Callable[[Record], None] | None = None,
          should_stop: Callable[[], bool] = lambda: False,
          on_step: Callable[[Trainer], None] | None = None) -> str:
    """Train into ``run_dir``; returns ``"completed"`` or ``"stopped"``."""
    trainer = Trainer(config, run_dir, resume=resume, on_record=on_record)
    try:
        return trainer.train(should_stop, on_step)
    finally:
        trainer.close()
