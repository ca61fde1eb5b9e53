"""``python -m vdfp bench``: speed and memory figures on one torch thread (HalfCheetah-v5 unless noted).

Prints: raw env steps/s; DDPG and VD-DDPG training steps/s in the phase where every update runs (DDPG after its
collection, VD-DDPG in the actor phase) at L=64 and L=256; the time of each part of a VD-DDPG update; replay
bytes per 100k steps at L=256; value-probe latency for a 1000-step episode with K=32.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable

import numpy as np
import torch

from .config import TrainConfig
from .envs import make_env
from .training import Trainer

ENV = "HalfCheetah-v5"


def _best_of(fn: Callable[[], None], repeats: int, number: int) -> float:
    """Seconds per call, the best of ``repeats`` timings of ``number`` calls (the least disturbed one)."""
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t) / number)
    return best


def bench_env(steps: int) -> float:
    env = make_env(ENV, time_feature=True, seed=0)
    rng = np.random.default_rng(0)
    low, high = env.action_space.low, env.action_space.high
    env.reset(seed=0)
    t = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(rng.uniform(low, high))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t)


def _trainer(algo: str, max_length: int, warm: int, measured: int, folder: str) -> Trainer:
    config = TrainConfig(algo=algo, env=ENV, steps=warm + measured, collect_steps=warm, pretrain_steps=0,
                         max_length=max_length, eval_every=0, checkpoint_every=0, log_every=10**6)
    return Trainer(config, folder)


def bench_training(algo: str, max_length: int, warm: int, measured: int) -> tuple[float, Trainer]:
    """Steps/s over ``measured`` steps after ``warm`` collection steps (every update running)."""
    with tempfile.TemporaryDirectory() as folder:
        trainer = _trainer(algo, max_length, warm, measured, folder)
        marks: dict[str, float] = {}

        def on_step(tr: Trainer) -> None:
            if tr.step == warm + 50:  # past the first updates (allocator warm-up)
                marks["start"] = time.perf_counter()
            elif tr.step == tr.config.steps:
                marks["end"] = time.perf_counter()

        trainer.train(on_step=on_step)
        trainer.close()
        return (measured - 50) / (marks["end"] - marks["start"]), trainer


def bench_parts(trainer: Trainer, repeats: int) -> dict[str, float]:
    """Milliseconds of each VD-DDPG part on the trainer's filled replay."""
    agent, replay, rng = trainer.agent, trainer.replay, trainer.rng
    c = agent.config
    starts = replay.sample_segment_starts(rng, c.batch_size)
    segments, conditions, _ = replay.segments(starts, c.max_length, c.gamma)
    cond, targets = torch.from_numpy(conditions), agent.represent(torch.from_numpy(segments))
    obs = torch.from_numpy(replay.obs[starts % replay.capacity])
    parts = {
        "segment gather (B=64)": lambda: replay.segments(replay.sample_segment_starts(rng, 64), c.max_length, c.gamma),
        "return-model update (Eq. 10)": lambda: agent.update_return_model(replay, rng),
        "targets for 50 VAE batches": lambda: agent._prepare_targets(replay, rng, 50),
        "VAE update (Eq. 11)": lambda: agent.update_vae(cond, targets),
        "actor update (Eq. 7)": lambda: agent.update_actor(obs),
        "act (one state)": lambda: agent.act(replay.obs[0]),
    }
    return {name: 1e3 * _best_of(fn, repeats, 20) for name, fn in parts.items()}


def bench_replay_bytes() -> int:
    """Bytes of a 100k-step replay; segments are gathered at sampling time, so L does not enter."""
    from .replay import Replay

    obs_dim, action_dim = 18, 6  # HalfCheetah / Walker2d with the time feature
    return Replay(obs_dim, action_dim, 100_000).nbytes()


def bench_probe(trainer: Trainer, repeats: int) -> tuple[float, float, int]:
    from .probe import ValueProbe

    probe = ValueProbe(trainer.agent, trainer.config, trainer.step)
    t = time.perf_counter()
    episode = probe.episode(0)
    rollout = time.perf_counter() - t
    clips = iter(np.linspace(0.05, 1.0, 1000))
    latency = _best_of(lambda: probe.evaluate(episode, clip=float(next(clips)), samples=32), repeats, 1)
    return latency, rollout, episode.length


def run_bench(quick: bool = False, only: list[str] | None = None) -> int:
    torch.set_num_threads(1)
    want = set(only or ["env", "ddpg", "vd64", "vd256", "replay", "probe"])
    warm, measured, repeats = (1500, 300, 2) if quick else (3000, 1500, 5)
    print(f"VDFP bench on {ENV}, torch {torch.__version__}, {torch.get_num_threads()} thread")
    if "env" in want:
        print(f"env steps/s (raw, uniform actions):          {bench_env(5000 if quick else 20000):9.0f}")
    if "ddpg" in want:
        sps, _ = bench_training("ddpg", 64, warm, measured * 2)
        print(f"DDPG training steps/s:                       {sps:9.1f}")
    trainer64 = None
    if "vd64" in want or "probe" in want:
        sps, trainer64 = bench_training("vd-ddpg", 64, warm, measured)
        print(f"VD-DDPG training steps/s, L=64 (actor phase): {sps:8.1f}")
    if "vd256" in want:
        sps, trainer256 = bench_training("vd-ddpg", 256, warm, measured)
        print(f"VD-DDPG training steps/s, L=256 (actor phase):{sps:8.1f}")
        for name, ms in bench_parts(trainer256, repeats).items():
            print(f"  L=256 {name:32s} {ms:8.3f} ms")
    if "vd64" in want and trainer64 is not None:
        for name, ms in bench_parts(trainer64, repeats).items():
            print(f"  L=64  {name:32s} {ms:8.3f} ms")
    if "replay" in want:
        print(f"replay bytes per 100k steps (any L; L=256):  {bench_replay_bytes() / 1e6:9.1f} MB")
    if "probe" in want and trainer64 is not None:
        latency, rollout, length = bench_probe(trainer64, repeats)
        print(f"probe, {length}-step episode, K=32: {1e3 * latency:.1f} ms (predictions; the rollout took "
              f"{1e3 * rollout:.0f} ms once, then cached)")
    return 0
