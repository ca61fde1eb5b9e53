"""``python -m vdfp`` as a user runs it: real subprocesses, real training, exit status 2 on bad input."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from vdfp.checkpoint import list_checkpoints
from vdfp.run_folder import read_metrics

TINY = ["--env", "InvertedPendulum-v5", "--collect-steps", "100", "--pretrain-steps", "100", "--max-length", "64",
        "--batch-size", "16", "--eval-every", "0", "--log-every", "100", "--buffer-size", "5000"]


def vdfp(*args, timeout=240, **kw):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "vdfp", *args], capture_output=True, text=True, timeout=timeout,
                          env=env, **kw)


@pytest.mark.parametrize("algo", ["vd-ddpg", "ddpg"])
def test_cli_train_then_evaluate(algo, tmp_path):
    out = tmp_path / "run"
    done = vdfp("train", "--algo", algo, "--steps", "300", *TINY, "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "completed at step 300" in done.stderr
    assert "step/s" in done.stderr  # the progress bar
    records = read_metrics(out)
    assert records[-1]["status"] == "completed"
    assert any(r["kind"] == "episode" for r in records)
    ckpt = list_checkpoints(out)[-1]
    assert ckpt.step == 300
    ev = vdfp("evaluate", str(ckpt.path), "--episodes", "2")
    assert ev.returncode == 0, ev.stderr
    result = json.loads(ev.stdout)
    assert result["algo"] == algo and len(result["returns"]) == 2 and "rmse" in result["probe"]


BAD = [
    (["--env", "CartPole-v1"], "--env"),
    (["--env", "gymnasium.envs.mujoco.half_cheetah_v5:HalfCheetahEnv"], "--env"),
    (["--algo", "td3"], "--algo"),
    (["--beta", "0"], "--beta"),
    (["--beta", "-1"], "--beta"),
    (["--clip", "-0.1"], "--clip"),
    (["--delay", "-1"], "--delay"),
    (["--max-length", "100"], "--max-length"),
    (["--beta", "nan"], "--beta"),
    (["--lr-actor", "inf"], "--lr-actor"),
    (["--steps", "0"], "--steps"),
    (["--steps", "-5"], "--steps"),
    (["--steps", "ten"], "--steps"),
    (["--delay-mode", "later"], "--delay-mode"),
]


@pytest.mark.parametrize("args,flag", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_exits_2_naming_the_flag(args, flag, tmp_path, capsys):
    # In-process (the same parser and validation as the subprocess below, without a 3 s import per case).
    from vdfp.cli import main

    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--steps", "100", *args, "--out", str(out)])
    assert exit_info.value.code == 2
    assert flag in capsys.readouterr().err
    assert not out.exists()  # nothing ran, nothing was written


def test_bad_input_exit_status_of_the_real_command(tmp_path):
    done = vdfp("train", "--env", "os:system", "--out", str(tmp_path / "r"), timeout=60)
    assert done.returncode == 2 and "--env" in done.stderr and "unknown env" in done.stderr
    assert not (tmp_path / "r").exists()


def test_clip_inf_means_no_clip():
    import argparse

    from vdfp.cli import _parser, build_config

    parser = _parser()
    args = parser.parse_args(["train", "--clip", "inf"])
    assert build_config(args, argparse.ArgumentParser()).clip is None


def test_bad_config_file_and_resume_without_checkpoint(tmp_path):
    bad = tmp_path / "c.json"
    bad.write_text(json.dumps({"algo": "vd-ddpg", "beta": -3}))
    done = vdfp("train", "--config", str(bad), "--out", str(tmp_path / "r"), timeout=60)
    assert done.returncode == 2 and "--beta" in done.stderr
    bad.write_text(json.dumps({"algo": "vd-ddpg", "unknown_field": 1}))
    done = vdfp("train", "--config", str(bad), "--out", str(tmp_path / "r"), timeout=60)
    assert done.returncode == 2 and "--unknown-field" in done.stderr
    done = vdfp("train", "--resume", "--out", str(tmp_path / "empty"), timeout=60)
    assert done.returncode == 2 and "--resume" in done.stderr


def test_evaluate_refuses_a_corrupt_checkpoint(tmp_path):
    (tmp_path / "meta.json").write_text("[]")
    done = vdfp("evaluate", str(tmp_path), timeout=60)
    assert done.returncode == 2 and "checkpoint" in done.stderr


def test_sigterm_stops_with_a_final_checkpoint_and_resume_continues(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "vdfp", "train", "--algo", "vd-ddpg", "--steps", "100000", *TINY,
                             "--checkpoint-every", "0", "--out", str(out), "--no-progress"],
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    deadline = time.time() + 120
    while time.time() < deadline:
        if any(r["kind"] == "train" and r["step"] >= 300 for r in read_metrics(out)):
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
    records = read_metrics(out)
    assert records[-1]["status"] == "stopped"
    stopped_at = records[-1]["step"]
    ckpts = list_checkpoints(out)
    assert ckpts and ckpts[-1].step == stopped_at and ckpts[-1].resumable
    assert not [p for p in (out / "ckpt").iterdir() if p.name.startswith(".tmp")]
    done = vdfp("train", "--config", str(out / "config.json"), "--steps", str(stopped_at + 100), "--out", str(out),
                "--resume", "--no-progress")
    assert done.returncode == 0, done.stderr
    after = read_metrics(out, after=records[-1]["seq"])
    assert after[-1]["status"] == "completed" and after[-1]["step"] == stopped_at + 100
