"""Turn finished run folders into the shipped, read-only demo runs under ``checkpoints/demo/``.

Usage: .venv/bin/python scripts/make_demo.py RUN_DIR [RUN_DIR ...]

Each demo keeps the run's config.json, metrics.jsonl and log.txt, and one checkpoint, weights only: the saved
checkpoint with the best deterministic evaluation (the replay and optimiser state stay behind: a demo is for
looking at, not for resuming). ``manifest.json`` lists for each demo the exact command that trained it, steps,
seed, returns and versions.
"""

from __future__ import annotations

import json
import shlex
import shutil
import sys
from pathlib import Path

import numpy as np

from vdfp.checkpoint import META, MODEL, list_checkpoints, read_meta
from vdfp.config import TrainConfig
from vdfp.run_folder import read_metrics

DEMO = Path(__file__).resolve().parent.parent / "checkpoints" / "demo"
FLAGS = ("algo", "env", "delay_mode", "delay", "steps", "seed", "checkpoint_every")


def command(config: TrainConfig, out: str) -> str:
    args = ["python", "-m", "vdfp", "train"]
    defaults = TrainConfig(algo=config.algo, env=config.env).resolved()
    for name in TrainConfig.model_fields:
        value = getattr(config, name)
        if name in FLAGS or value != getattr(defaults, name):
            args += ["--" + name.replace("_", "-"), "none" if value is None else str(value)]
    return shlex.join([*args, "--out", out])


def make_demo(run_dir: Path) -> dict:
    config = TrainConfig.model_validate_json((run_dir / "config.json").read_text())
    records = read_metrics(run_dir)
    if not records or records[-1].get("status") != "completed":
        raise SystemExit(f"{run_dir}: not a completed run")
    evals = {r["step"]: r["return"] for r in records if r["kind"] == "eval"}
    # The saved checkpoint whose deterministic evaluation was best (the newest when none was evaluated).
    ckpt = max(list_checkpoints(run_dir), key=lambda c: (evals.get(c.step, float("-inf")), c.step))
    meta = read_meta(ckpt.path)
    name = run_dir.name
    target = DEMO / name
    shutil.rmtree(target, ignore_errors=True)
    (target / "ckpt" / ckpt.path.name).mkdir(parents=True)
    for file in ("config.json", "metrics.jsonl", "log.txt"):
        shutil.copy2(run_dir / file, target / file)
    shutil.copy2(ckpt.path / MODEL, target / "ckpt" / ckpt.path.name / MODEL)
    meta["files"] = {MODEL: meta["files"][MODEL]}
    (target / "ckpt" / ckpt.path.name / META).write_text(json.dumps(meta, indent=1))
    read_meta(target / "ckpt" / ckpt.path.name)  # verifies the copy
    episodes = [r["return"] for r in records if r["kind"] == "episode"]
    return {
        "name": name, "algo": config.algo, "env": config.env, "delay_mode": config.delay_mode,
        "delay": config.delay, "trained_steps": config.steps, "checkpoint_step": ckpt.step, "seed": config.seed,
        "command": command(config, f"runs/{name}"),
        "last_10_training_returns_mean": float(np.mean(episodes[-10:])) if episodes else None,
        "checkpoint_eval_return": evals.get(ckpt.step), "eval_returns": sorted(evals.items()),
        "versions": meta["versions"],
    }


def main(argv: list[str]) -> int:
    DEMO.mkdir(parents=True, exist_ok=True)
    manifest_path = DEMO / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {"demos": []}
    by_name = {d["name"]: d for d in manifest["demos"]}
    for arg in argv:
        entry = make_demo(Path(arg))
        by_name[entry["name"]] = entry
        print(f"{entry['name']}: checkpoint {entry['checkpoint_step']}, eval {entry['checkpoint_eval_return']}")
    manifest["demos"] = sorted(by_name.values(), key=lambda d: d["name"])
    manifest["note"] = ("Trained by the project's own CLI (commands below) on a 2-core CPU machine, one torch thread; "
                        "each demo keeps the saved checkpoint with the best deterministic evaluation, weights only. "
                        "Returns are of the original reward (eval: mean of 5 deterministic episodes).")
    manifest_path.write_text(json.dumps(manifest, indent=1))
    total = sum(p.stat().st_size for p in DEMO.rglob("*") if p.is_file())
    print(f"checkpoints/demo: {total / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
