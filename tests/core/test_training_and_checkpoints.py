"""The training loop, its run folder, checkpoints (round trip, refusal of bad ones), resume, the value probe."""

import json

import numpy as np
import pytest
import torch

from vdfp.checkpoint import (
    CheckpointError,
    latest_checkpoint,
    list_checkpoints,
    load_agent,
    save_checkpoint,
)
from vdfp.config import TrainConfig
from vdfp.control import write_control
from vdfp.probe import ValueProbe, discounted_returns
from vdfp.run_folder import read_metrics
from vdfp.training import Trainer, train


def tiny(algo="vd-ddpg", **kw):
    base = dict(algo=algo, env="InvertedPendulum-v5", steps=400, collect_steps=100, pretrain_steps=100,
                max_length=64, batch_size=16, eval_every=200, eval_episodes=1, checkpoint_every=200,
                log_every=100, buffer_size=5000)
    return TrainConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def vd_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("vd")
    assert train(tiny(), folder) == "completed"
    return folder


def test_run_folder_records_and_checkpoints(vd_run):
    records = read_metrics(vd_run)
    seqs = [r["seq"] for r in records]
    assert seqs == list(range(1, len(seqs) + 1))
    kinds = {r["kind"] for r in records}
    assert {"status", "episode", "train", "eval", "checkpoint", "value"} <= kinds
    train_records = [r for r in records if r["kind"] == "train"]
    assert [r["phase"] for r in train_records] == ["collect", "pretrain", "train", "train"]
    assert {"return_loss", "vae_recon", "vae_kl", "actor_objective"} <= set(train_records[-1])
    assert records[-1] == {**records[-1], "kind": "status", "status": "completed", "step": 400}
    episodes = [r for r in records if r["kind"] == "episode"]
    assert all(r["return"] == pytest.approx(r["delivered_return"]) for r in episodes)
    assert json.loads((vd_run / "config.json").read_text())["collect_steps"] == 100
    ckpts = list_checkpoints(vd_run)
    assert [c.step for c in ckpts] == [200, 400]
    assert not ckpts[0].resumable and ckpts[1].resumable  # only the newest keeps the replay


def test_checkpoint_round_trip_gives_identical_predictions(vd_run, tmp_path):
    agent, config, meta = load_agent(latest_checkpoint(vd_run).path)
    assert meta["algo"] == "vd-ddpg" and meta["env"] == "InvertedPendulum-v5" and meta["step"] == 400
    assert set(meta["versions"]) >= {"torch", "gymnasium", "mujoco", "vdfp"}
    save_checkpoint(tmp_path, 400, agent, config)
    again, _, _ = load_agent(tmp_path / "ckpt" / "step_400")
    cond, eps = torch.randn(50, 6), torch.randn(50, 50)
    with torch.no_grad():
        assert torch.equal(agent.predict_return(cond, eps), again.predict_return(cond, eps))
        obs = torch.randn(7, 5)
        assert torch.equal(agent.actor(obs), again.actor(obs))


def copy_ckpt(src, dst):
    import shutil

    shutil.copytree(src, dst)
    return dst


def test_corrupt_truncated_or_foreign_checkpoints_are_refused(vd_run, tmp_path):
    src = latest_checkpoint(vd_run).path
    truncated = copy_ckpt(src, tmp_path / "truncated")
    data = (truncated / "model.safetensors").read_bytes()
    (truncated / "model.safetensors").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        load_agent(truncated)
    flipped = copy_ckpt(src, tmp_path / "flipped")
    raw = bytearray((flipped / "model.safetensors").read_bytes())
    raw[-10] ^= 0xFF
    (flipped / "model.safetensors").write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match="sha256"):
        load_agent(flipped)
    bad_meta = copy_ckpt(src, tmp_path / "bad_meta")
    (bad_meta / "meta.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="corrupt"):
        load_agent(bad_meta)
    with pytest.raises(CheckpointError, match="algorithm"):
        load_agent(src, algo="ddpg")
    with pytest.raises(CheckpointError, match="env"):
        load_agent(src, env="HalfCheetah-v5")
    with pytest.raises(CheckpointError, match="not a checkpoint"):
        load_agent(tmp_path)


def test_a_pickle_in_place_of_the_weights_is_refused(vd_run, tmp_path):
    import hashlib
    import pickle

    evil = copy_ckpt(latest_checkpoint(vd_run).path, tmp_path / "evil")
    payload = pickle.dumps({"actor.fc1.weight": [1, 2, 3]})
    (evil / "model.safetensors").write_bytes(payload)
    meta = json.loads((evil / "meta.json").read_text())
    meta["files"]["model.safetensors"] = hashlib.sha256(payload).hexdigest()  # a consistent forgery
    (evil / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="weights do not load"):
        load_agent(evil)


def test_no_half_written_checkpoint_is_listed(vd_run, tmp_path):
    folder = copy_ckpt(vd_run, tmp_path / "run")
    (folder / "ckpt" / ".tmp_step_600_123").mkdir()
    (folder / "ckpt" / ".tmp_step_600_123" / "model.safetensors").write_bytes(b"half")
    assert [c.step for c in list_checkpoints(folder)] == [200, 400]


def test_resume_continues_step_count_replay_and_seq(tmp_path):
    config = tiny(steps=300, checkpoint_every=0, eval_every=0)
    trainer = Trainer(config, tmp_path)
    status = trainer.train(should_stop=lambda: trainer.step >= 150)
    trainer.close()
    assert status == "stopped"
    records = read_metrics(tmp_path)
    assert records[-1]["status"] == "stopped" and records[-1]["step"] == 150
    assert latest_checkpoint(tmp_path, resumable=True).step == 150
    last_seq = records[-1]["seq"]

    resumed = Trainer(config, tmp_path, resume=True)
    assert resumed.step == 150 and resumed.replay.size_total == 150
    np.testing.assert_array_equal(resumed.replay.obs[:150], saved_replay_obs(tmp_path)[:150])
    assert resumed.train() == "completed"
    resumed.close()
    after = read_metrics(tmp_path, after=last_seq)
    assert after[0]["seq"] == last_seq + 1 and after[-1]["status"] == "completed" and after[-1]["step"] == 300
    steps = [r["step"] for r in after if r["kind"] == "train"]
    assert steps == [200, 300]


def saved_replay_obs(folder):
    from safetensors.torch import load_file

    return load_file(str(latest_checkpoint(folder, resumable=True).path / "state.safetensors"))["replay.obs"].numpy()


def test_resume_restores_optimizer_moments(vd_run):
    from vdfp.checkpoint import load_training_state
    from vdfp.replay import Replay

    info = latest_checkpoint(vd_run, resumable=True)
    agent, _, _ = load_agent(info.path)
    replay = Replay(5, 1, 5000)
    loop = load_training_state(info.path, agent, replay)
    state = agent.vae_optim.state_dict()["state"]
    assert state and all(float(s["step"]) > 0 for s in state.values())
    assert replay.size_total == 400 and loop["step"] == 400


def test_live_control_change_is_applied_and_recorded(tmp_path):
    config = tiny(steps=250, eval_every=0, checkpoint_every=0)
    trainer = Trainer(config, tmp_path)

    def change(tr):
        if tr.step == 120:
            write_control(tmp_path, beta=5.0, clip=None)

    trainer.train(on_step=change)
    trainer.close()
    controls = [r for r in read_metrics(tmp_path) if r["kind"] == "control"]
    assert len(controls) == 1 and controls[0]["beta"] == 5.0 and controls[0]["clip"] is None
    assert controls[0]["step"] == 120
    assert trainer.agent.beta == 5.0 and trainer.agent.clip is None


def test_value_probe_arrays_and_recompute_for_new_clip(vd_run):
    probe = ValueProbe.from_checkpoint(latest_checkpoint(vd_run).path)
    episode = probe.episode(seed=3)
    assert probe.episode(seed=3) is episode  # cached
    assert episode.qpos.shape == (episode.length + 1, 2)
    a = probe.evaluate(episode, clip=0.2, samples=16)
    b = probe.evaluate(episode, clip=1.5, samples=16)
    c0 = probe.evaluate(episode, clip=0.0, samples=16)
    assert a["length"] == len(a["t"]) == len(a["predicted"]["mean"]) == len(a["mc_truncated"]) == episode.length
    p10, mean, p90 = (np.array(a["predicted"][k]) for k in ("p10", "mean", "p90"))
    assert np.all(p10 <= mean + 1e-6) and np.all(mean <= p90 + 1e-6)
    assert a["predicted"]["mean"] != b["predicted"]["mean"]
    assert c0["samples"] == 1 and c0["predicted"]["p10"] == c0["predicted"]["p90"]
    assert set(a["summary"]) == {"rmse", "bias", "corr", "target"}
    np.testing.assert_allclose(a["mc_truncated"], discounted_returns(episode.delivered, 0.99, 64))


def test_discounted_returns_match_brute_force():
    rng = np.random.default_rng(0)
    r = rng.normal(size=70)
    for horizon in (None, 1, 16, 64, 100):
        got = discounted_returns(r, 0.9, horizon)
        for t in range(70):
            n = 70 - t if horizon is None else min(horizon, 70 - t)
            assert got[t] == pytest.approx(sum(0.9**j * r[t + j] for j in range(n)))


def test_ddpg_run_and_probe(tmp_path):
    assert train(tiny("ddpg", steps=300, eval_every=0, checkpoint_every=0), tmp_path) == "completed"
    records = read_metrics(tmp_path)
    assert {"critic_loss", "actor_objective"} <= set([r for r in records if r["kind"] == "train"][-1])
    probe = ValueProbe.from_checkpoint(latest_checkpoint(tmp_path).path)
    out = probe.evaluate(probe.episode(0))
    assert len(out["q"]) == out["length"] and out["summary"]["target"] == "mc_full"
