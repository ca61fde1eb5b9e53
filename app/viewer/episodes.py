"""Job id, checkpoint step and seed -> the value probe's episode, as the arguments of ``load_episode``.

The probe (``vdfp.probe.ValueProbe``) runs the checkpoint's deterministic policy for one episode and gives its
``qpos`` and the series the view shows: reward (original), predicted value (VD-DDPG: the mean of U(P(s,a))
over the latent draws; DDPG: Q(s,a)) and the Monte Carlo return the prediction is compared with (the probe's
``summary.target``: G^L_t for VD-DDPG, G_t for DDPG).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def probe_episode(cache: Any, job_id: str, step: int, ckpt_dir: Path, *, seed: int, clip: float | None,
                  samples: int, noise_seed: int = 0) -> tuple[Any, dict[str, Any]]:
    """(``vdfp.probe.Episode``, the probe's evaluate() dict) for one seed of a checkpoint.

    Uses the app's probe cache (``app.probe_cache.ProbeCache``) when given, so the dashboard's value plot and
    the view share one probe and one run of the episode; else builds a probe.
    """
    entry = getattr(cache, "_entry", None) if cache is not None else None
    if entry is not None:
        probe, lock = entry((job_id, step, str(ckpt_dir)), ckpt_dir)
        with lock:
            episode = probe.episode(seed)
            result = probe.evaluate(episode, clip=clip, samples=samples, noise_seed=noise_seed)
        return episode, result
    from vdfp.probe import ValueProbe

    probe = ValueProbe.from_checkpoint(ckpt_dir)
    episode = probe.episode(seed)
    return episode, probe.evaluate(episode, clip=clip, samples=samples, noise_seed=noise_seed)


def episode_series(result: dict[str, Any]) -> dict[str, Any]:
    """The per-step series of a probe result, as ``load_episode``'s keyword arguments."""
    predicted = result.get("predicted")
    predicted = predicted["mean"] if isinstance(predicted, dict) else result.get("q")
    target = (result.get("summary") or {}).get("target") or "mc_full"
    return {"reward": result.get("reward"), "predicted": predicted, "mc_return": result.get(target)}
