"""Safe checkpoints: safetensors for every tensor, JSON for the rest, written atomically, verified on load.

``ckpt/step_<N>/`` holds ``model.safetensors`` (the networks) and ``meta.json`` (step, algorithm, env, versions,
sha256 of every file); a resumable checkpoint also has ``state.safetensors`` (optimiser moments, the replay, the
torch RNG) and ``state.json`` (optimiser settings, loop counters, the numpy RNG). A checkpoint is written into a
temporary folder and renamed into place, so a crash or SIGTERM never leaves half of one. Nothing is unpickled.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file as load_torch
from safetensors.torch import save_file as save_torch

from . import __version__
from .agents import Agent, make_agent
from .config import TrainConfig
from .envs import env_dims

CKPT_DIR = "ckpt"
MODEL, META, STATE, STATE_JSON = "model.safetensors", "meta.json", "state.safetensors", "state.json"
FORMAT = 1


class CheckpointError(ValueError):
    """A checkpoint that is missing, corrupt, truncated, or of another algorithm or env."""


@dataclass(frozen=True)
class CheckpointInfo:
    step: int
    path: Path
    meta: dict[str, Any]

    @property
    def resumable(self) -> bool:
        return STATE in self.meta.get("files", {})


def versions() -> dict[str, str]:
    import gymnasium
    import mujoco

    return {"vdfp": __version__, "torch": torch.__version__, "numpy": np.__version__,
            "gymnasium": gymnasium.__version__, "mujoco": mujoco.__version__}


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


# ---- flattening optimiser state into tensors + JSON ----
def _optimizer_state(name: str, optim: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    sd = optim.state_dict()
    tensors, scalars = {}, {}
    for index, state in sd["state"].items():
        for key, value in state.items():
            if torch.is_tensor(value):
                tensors[f"optim.{name}.{index}.{key}"] = value.detach().clone().contiguous()
            else:
                scalars[f"{index}.{key}"] = value
    return tensors, {"param_groups": sd["param_groups"], "scalars": scalars}


def _load_optimizer(name: str, optim: torch.optim.Optimizer, tensors: dict[str, torch.Tensor],
                    info: dict[str, Any]) -> None:
    state: dict[int, dict[str, Any]] = {}
    prefix = f"optim.{name}."
    for key, value in tensors.items():
        if key.startswith(prefix):
            index, field = key[len(prefix):].split(".", 1)
            state.setdefault(int(index), {})[field] = value
    for key, value in info["scalars"].items():
        index, field = key.split(".", 1)
        state.setdefault(int(index), {})[field] = value
    optim.load_state_dict({"state": state, "param_groups": info["param_groups"]})


def save_checkpoint(run_dir: Path | str, step: int, agent: Agent, config: TrainConfig, *,
                    replay=None, loop_state: dict[str, Any] | None = None) -> CheckpointInfo:
    """Write ``ckpt/step_<step>``; with ``replay`` and ``loop_state`` it can be resumed from."""
    root = Path(run_dir, CKPT_DIR)
    root.mkdir(parents=True, exist_ok=True)
    final = root / f"step_{step}"
    tmp = root / f".tmp_step_{step}_{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    weights = {f"{net}.{key}": value.detach().contiguous()
               for net, module in agent.networks().items() for key, value in module.state_dict().items()}
    save_torch(weights, str(tmp / MODEL))
    if replay is not None:
        tensors: dict[str, torch.Tensor] = {"torch_rng": torch.get_rng_state()}
        optim_info = {}
        for name, optim in agent.optimizers().items():
            t, info = _optimizer_state(name, optim)
            tensors.update(t)
            optim_info[name] = info
        tensors.update({f"replay.{k}": torch.from_numpy(np.ascontiguousarray(v))
                        for k, v in replay.state_arrays().items()})
        save_torch(tensors, str(tmp / STATE))
        (tmp / STATE_JSON).write_text(json.dumps({"optimizers": optim_info, "loop": loop_state or {}}))
    files = {p.name: _sha256(p) for p in sorted(tmp.iterdir())}
    obs_dim, action_dim = agent.obs_dim, agent.action_dim
    meta = {"format": FORMAT, "step": step, "algo": agent.algo, "env": config.env, "obs_dim": obs_dim,
            "action_dim": action_dim, "versions": versions(), "files": files,
            "config": config.resolved().model_dump(mode="json")}
    (tmp / META).write_text(json.dumps(meta, indent=1))
    for p in tmp.iterdir():
        with open(p, "rb") as f:
            os.fsync(f.fileno())
    if final.exists():  # a re-save of the same step (resume at a checkpoint, then stop at once)
        shutil.rmtree(final)
    os.rename(tmp, final)
    _fsync_dir(root)
    return CheckpointInfo(step, final, meta)


def drop_training_state(info: CheckpointInfo) -> None:
    """Keep only the weights of an older checkpoint (the replay is large); the newest stays resumable."""
    if not info.resumable:
        return
    meta = dict(info.meta)
    meta["files"] = {k: v for k, v in meta["files"].items() if k not in (STATE, STATE_JSON)}
    tmp = info.path / f".{META}.tmp"
    tmp.write_text(json.dumps(meta, indent=1))
    os.replace(tmp, info.path / META)
    for name in (STATE, STATE_JSON):
        (info.path / name).unlink(missing_ok=True)


def read_meta(ckpt_dir: Path | str, verify: bool = True) -> dict[str, Any]:
    path = Path(ckpt_dir)
    try:
        meta = json.loads((path / META).read_text())
    except FileNotFoundError as e:
        raise CheckpointError(f"{path}: not a checkpoint (no {META})") from e
    except ValueError as e:
        raise CheckpointError(f"{path}: {META} is corrupt") from e
    if not isinstance(meta, dict) or meta.get("format") != FORMAT or not isinstance(meta.get("files"), dict):
        raise CheckpointError(f"{path}: {META} is not a VDFP checkpoint of format {FORMAT}")
    if MODEL not in meta["files"]:
        raise CheckpointError(f"{path}: {META} lists no {MODEL}")
    if verify:
        for name, digest in meta["files"].items():
            file = path / name
            if not file.is_file():
                raise CheckpointError(f"{path}: {name} is missing")
            if _sha256(file) != digest:
                raise CheckpointError(f"{path}: {name} is corrupt or truncated (sha256 mismatch)")
    return meta


def list_checkpoints(run_dir: Path | str) -> list[CheckpointInfo]:
    """The run's complete checkpoints, oldest first (temporary folders and unreadable ones are skipped)."""
    root = Path(run_dir, CKPT_DIR)
    found = []
    if root.is_dir():
        for d in root.iterdir():
            if d.name.startswith("step_") and d.name[5:].isdigit():
                try:
                    meta = read_meta(d, verify=False)
                except CheckpointError:
                    continue
                found.append(CheckpointInfo(int(d.name[5:]), d, meta))
    return sorted(found, key=lambda c: c.step)


def _check_expected(meta: dict[str, Any], path: Path, algo: str | None, env: str | None) -> None:
    if algo is not None and meta.get("algo") != algo:
        raise CheckpointError(f"{path}: checkpoint is of algorithm {meta.get('algo')!r}, expected {algo!r}")
    if env is not None and meta.get("env") != env:
        raise CheckpointError(f"{path}: checkpoint is of env {meta.get('env')!r}, expected {env!r}")


def load_agent(ckpt_dir: Path | str, *, algo: str | None = None, env: str | None = None
               ) -> tuple[Agent, TrainConfig, dict[str, Any]]:
    """The agent with the checkpoint's weights, its configuration and its meta."""
    path = Path(ckpt_dir)
    meta = read_meta(path)
    _check_expected(meta, path, algo, env)
    try:
        config = TrainConfig.model_validate(meta["config"]).resolved()
    except Exception as e:
        raise CheckpointError(f"{path}: its configuration is invalid: {e}") from e
    obs_dim, action_dim = env_dims(config.env, config.time_feature)
    agent = make_agent(config, obs_dim, action_dim)
    try:
        weights = load_torch(str(path / MODEL))
        for net, module in agent.networks().items():
            prefix = f"{net}."
            module.load_state_dict({k[len(prefix):]: v for k, v in weights.items() if k.startswith(prefix)})
    except (SafetensorError, RuntimeError, OSError) as e:
        raise CheckpointError(f"{path}: weights do not load: {e}") from e
    return agent, config, meta


def load_training_state(ckpt_dir: Path | str, agent: Agent, replay) -> dict[str, Any]:
    """Restore optimisers, replay and RNGs into ``agent`` and ``replay``; returns the loop state."""
    path = Path(ckpt_dir)
    meta = read_meta(path)
    if STATE not in meta["files"]:
        raise CheckpointError(f"{path}: this checkpoint holds weights only and cannot be resumed")
    try:
        tensors = load_torch(str(path / STATE))
        info = json.loads((path / STATE_JSON).read_text())
        for name, optim in agent.optimizers().items():
            _load_optimizer(name, optim, tensors, info["optimizers"][name])
        replay.load_state_arrays({k[len("replay."):]: v.numpy() for k, v in tensors.items()
                                  if k.startswith("replay.")})
        torch.set_rng_state(tensors["torch_rng"])
    except (SafetensorError, RuntimeError, OSError, KeyError, ValueError) as e:
        raise CheckpointError(f"{path}: training state does not load: {e}") from e
    return info["loop"]


def latest_checkpoint(run_dir: Path | str, resumable: bool = False) -> CheckpointInfo | None:
    found = [c for c in list_checkpoints(run_dir) if c.resumable or not resumable]
    return found[-1] if found else None


__all__ = ["CheckpointError", "CheckpointInfo", "list_checkpoints", "latest_checkpoint", "load_agent",
           "load_training_state", "save_checkpoint", "read_meta",
           "drop_training_state"]
