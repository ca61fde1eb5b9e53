"""A bounded LRU of value probes, one per (job, checkpoint step), so a new clip or K re-runs only the predictions.

Each ``vdfp.probe.ValueProbe`` keeps the episodes it ran (per seed); this cache keeps the probes. Calls run in a
worker thread (the routes use ``run_in_threadpool``); one lock per probe keeps two requests from using the same
networks at once, and the server's torch uses a single thread, like the workers.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any


class ProbeCache:
    def __init__(self, size: int = 8):
        self.size = size
        self._entries: OrderedDict[tuple[str, int, str], tuple[Any, threading.Lock]] = OrderedDict()
        self._lock = threading.Lock()
        self._torch_ready = False

    def _entry(self, key: tuple[str, int, str], ckpt_dir: Path) -> tuple[Any, threading.Lock]:
        with self._lock:
            entry = self._entries.get(key)
            if entry is not None:
                self._entries.move_to_end(key)
                return entry
        if not self._torch_ready:
            import torch

            torch.set_num_threads(1)
            self._torch_ready = True
        from vdfp.probe import ValueProbe

        probe = ValueProbe.from_checkpoint(ckpt_dir)  # may raise CheckpointError: nothing cached then
        with self._lock:
            entry = self._entries.setdefault(key, (probe, threading.Lock()))
            self._entries.move_to_end(key)
            while len(self._entries) > self.size:
                self._entries.popitem(last=False)
        return entry

    def evaluate(self, job_id: str, step: int, ckpt_dir: Path, *, seed: int, clip: float | None, samples: int,
                 noise_seed: int) -> tuple[dict[str, Any], float, float]:
        """The probe's dict for that episode and settings, the seconds it took and the CPU seconds it used."""
        start, cpu_start = time.perf_counter(), time.thread_time()
        probe, lock = self._entry((job_id, step, str(ckpt_dir)), ckpt_dir)
        with lock:
            episode = probe.episode(seed)
            result = probe.evaluate(episode, clip=clip, samples=samples, noise_seed=noise_seed)
        return result, time.perf_counter() - start, time.thread_time() - cpu_start

    def drop_job(self, job_id: str) -> None:
        with self._lock:
            for key in [k for k in self._entries if k[0] == job_id]:
                del self._entries[key]
