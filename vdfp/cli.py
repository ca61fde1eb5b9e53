"""``python -m vdfp train | evaluate | bench``.

Every field of :class:`vdfp.config.TrainConfig` is a ``train`` flag (``max_length`` is ``--max-length``).
Bad input exits with status 2 and a message naming the flag.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
import types
import typing
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from .config import TrainConfig

EXIT_BAD_INPUT = 2


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _none_or(cast, words=("none", "null")):
    def parse(text: str):
        if text.lower() in words:
            return None
        return cast(text)

    parse.__name__ = cast.__name__
    return parse


def _add_config_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per configuration field, with no default: only the flags given override the config."""
    for name, field in TrainConfig.model_fields.items():
        annotation = field.annotation
        args = typing.get_args(annotation)
        optional = type(None) in args
        base = next((a for a in args if a is not type(None)), annotation) if optional else annotation
        kwargs: dict[str, Any] = {"default": argparse.SUPPRESS, "dest": name,
                                  "help": f"{field.description} (default: {field.default})"}
        if base is bool:
            kwargs["action"] = argparse.BooleanOptionalAction
        elif typing.get_origin(base) is typing.Literal:
            kwargs["choices"] = list(typing.get_args(base))
        else:
            cast = base if base in (int, float, str) else str
            words = ("none", "null", "inf", "off") if name == "clip" else ("none", "null")  # c = inf: no clip
            kwargs["type"] = _none_or(cast, words) if optional else cast
            kwargs["metavar"] = "N" if cast is int else "X" if cast is float else "S"
        parser.add_argument(_flag(name), **kwargs)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m vdfp", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)

    train = sub.add_parser("train", help="train VD-DDPG or DDPG into a run folder")
    train.add_argument("--config", type=Path, help="a JSON configuration (e.g. a run's config.json); flags override it")
    train.add_argument("--out", type=Path, help="run folder (default: runs/<algo>-<env>-s<seed>-<time>)")
    train.add_argument("--resume", action="store_true", help="continue from the run folder's latest checkpoint")
    train.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_config_flags(train)

    evaluate = sub.add_parser("evaluate", help="returns and value-probe summary of a checkpoint")
    evaluate.add_argument("checkpoint", type=Path, help="a ckpt/step_<N> folder")
    evaluate.add_argument("--episodes", type=int, default=5)
    evaluate.add_argument("--seed", type=int, default=0)
    evaluate.add_argument("--clip", type=_none_or(float, ("none", "null", "inf", "off")), default=argparse.SUPPRESS,
                          help="clip c of the probe (default: the run's)")
    evaluate.add_argument("--samples", type=int, default=32, help="latent draws K of the probe")

    bench = sub.add_parser("bench", help="speed and memory figures on one torch thread")
    bench.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    bench.add_argument("--only", nargs="*", default=None, help="parts to run (env, ddpg, vd64, vd256, replay, probe)")
    return parser


def _fail(parser: argparse.ArgumentParser, message: str) -> typing.NoReturn:
    parser.print_usage(sys.stderr)
    print(f"{parser.prog}: error: {message}", file=sys.stderr)
    raise SystemExit(EXIT_BAD_INPUT)


def _validation_message(error: ValidationError) -> str:
    parts = []
    for e in error.errors():
        loc = [str(x) for x in e["loc"] if not isinstance(x, int)]
        where = _flag(loc[0]) if loc else "configuration"
        parts.append(f"{where}: {e['msg']}")
    return "; ".join(parts)


def build_config(args: argparse.Namespace, parser: argparse.ArgumentParser) -> TrainConfig:
    values: dict[str, Any] = {}
    if args.config is not None:
        try:
            values = json.loads(args.config.read_text())
        except (OSError, ValueError) as e:
            _fail(parser, f"--config: cannot read {args.config}: {e}")
        if not isinstance(values, dict):
            _fail(parser, "--config: not a JSON object")
    values.update({k: getattr(args, k) for k in TrainConfig.model_fields if hasattr(args, k)})
    try:
        return TrainConfig.model_validate(values).resolved()
    except ValidationError as e:
        _fail(parser, _validation_message(e))


class _Progress:
    """A tqdm bar: steps, steps/s, last episode return, ETA."""

    def __init__(self, total: int):
        from tqdm import tqdm

        self.bar = tqdm(total=total, unit="step", dynamic_ncols=True, mininterval=0.5)
        self.last_return: float | None = None

    def on_record(self, record: dict[str, Any]) -> None:
        if record["kind"] == "episode":
            self.last_return = record["return"]
            self.bar.set_postfix_str(f"return {self.last_return:,.1f}")

    def on_step(self, trainer) -> None:
        self.bar.update(trainer.step - self.bar.n)

    def close(self) -> None:
        self.bar.close()


def cmd_train(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    from .training import Trainer

    config = build_config(args, parser)
    out = args.out or Path("runs", f"{config.algo}-{config.env}-s{config.seed}-{time.strftime('%Y%m%d-%H%M%S')}")
    if args.resume:
        from .checkpoint import latest_checkpoint

        if latest_checkpoint(out, resumable=True) is None:
            _fail(parser, f"--resume: {out} has no resumable checkpoint")
    elif Path(out, "metrics.jsonl").exists():
        _fail(parser, f"--out: {out} already holds a run; use --resume or another folder")

    stop = types.SimpleNamespace(requested=False)

    def request_stop(signum, frame):
        stop.requested = True

    signal.signal(signal.SIGTERM, request_stop)
    signal.signal(signal.SIGINT, request_stop)
    progress = None
    from .checkpoint import CheckpointError

    try:
        if args.no_progress:
            trainer = Trainer(config, out, resume=args.resume)
        else:
            progress = _Progress(config.steps)
            trainer = Trainer(config, out, resume=args.resume, on_record=progress.on_record)
            progress.bar.update(trainer.step)
    except CheckpointError as e:
        _fail(parser, f"--resume: {e}")
    try:
        status = trainer.train(lambda: stop.requested, progress.on_step if progress else None)
    finally:
        trainer.close()
        if progress:
            progress.close()
    print(f"{status} at step {trainer.step}: {out}", file=sys.stderr)
    return 0


def cmd_evaluate(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    import numpy as np

    from .checkpoint import CheckpointError, load_agent
    from .probe import ValueProbe
    from .training import evaluate_policy

    if args.episodes <= 0:
        _fail(parser, "--episodes: must be > 0")
    if args.samples <= 0:
        _fail(parser, "--samples: must be > 0")
    try:
        agent, config, meta = load_agent(args.checkpoint)
    except CheckpointError as e:
        _fail(parser, f"checkpoint: {e}")
    returns = evaluate_policy(agent, config, args.episodes, args.seed)
    probe = ValueProbe(agent, config, meta["step"])
    clip = getattr(args, "clip", agent.clip)
    result = probe.evaluate(probe.episode(args.seed), clip=clip, samples=args.samples)
    print(json.dumps({"algo": config.algo, "env": config.env, "step": meta["step"], "returns": returns,
                      "mean_return": float(np.mean(returns)), "probe": result["summary"],
                      "probe_clip": result["clip"]}, indent=1))
    return 0


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    parser = _parser()
    args = parser.parse_args(argv)
    sub = {a.dest: a for a in parser._actions if isinstance(a, argparse._SubParsersAction)}["command"]
    subparser = sub.choices[args.command]
    if args.command == "train":
        return cmd_train(args, subparser)
    if args.command == "evaluate":
        return cmd_evaluate(args, subparser)
    from .bench import run_bench

    return run_bench(quick=args.quick, only=args.only)
