"""Returns of run folders at chosen steps: the deterministic evaluation there and the mean of the training
episodes (with exploration noise, original reward) that ended in the 5k steps before it.

Usage: .venv/bin/python benchmarks/summarize_runs.py RUNS_DIR [--at 25000 50000 100000]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from vdfp.run_folder import read_config, read_metrics


def fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.0f}"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("runs", type=Path)
    parser.add_argument("--at", type=int, nargs="*", default=[25_000, 50_000, 100_000])
    args = parser.parse_args()
    print(f"{'run':44s} " + " ".join(f"{'eval@' + str(s // 1000) + 'k':>9s} {'train@' + str(s // 1000) + 'k':>9s}"
                                     for s in args.at) + f" {'best eval':>9s}")
    for run in sorted(p for p in args.runs.iterdir() if (p / "config.json").exists()):
        config, records = read_config(run), read_metrics(run)
        evals = {r["step"]: r["return"] for r in records if r["kind"] == "eval"}
        episodes = [(r["step"], r["return"]) for r in records if r["kind"] == "episode"]
        cells = []
        for step in args.at:
            if step > config.steps:
                cells.append(f"{'-':>9s} {'-':>9s}")
                continue
            ev = evals.get(step)
            window = [ret for s, ret in episodes if step - 5000 < s <= step]
            tr = np.mean(window) if window else None
            cells.append(f"{fmt(ev):>9} {fmt(tr):>9}")
        best = max(evals.values()) if evals else None
        done = records[-1].get("status") if records else None
        print(f"{run.name:44s} " + " ".join(cells) + f" {fmt(best):>9}"
              + ("" if done == "completed" else f"  (at step {records[-1]['step'] if records else 0})"))


if __name__ == "__main__":
    main()
