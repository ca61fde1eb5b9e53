"""Network shapes and gating, and which parameters each of the paper's losses moves."""

import numpy as np
import pytest
import torch

from vdfp.agents import DDPG, VDDDPG
from vdfp.config import TrainConfig
from vdfp.networks import KERNEL_COUNTS, GatedCondition, TrajectoryRepresentation
from vdfp.replay import Replay

OBS, ACT = 18, 6


def small_config(**kw):
    base = dict(env="HalfCheetah-v5", collect_steps=0, pretrain_steps=0, batch_size=8, max_length=64)
    return TrainConfig(**{**base, **kw})


def filled_replay(length=64, episodes=3, steps=120, seed=0):
    rng = np.random.default_rng(seed)
    replay = Replay(OBS, ACT, 10_000)
    for _ in range(episodes):
        for t in range(steps):
            replay.add(rng.normal(size=OBS), rng.uniform(-1, 1, ACT), rng.normal(), rng.normal(size=OBS),
                       False, t == steps - 1)
    return replay, rng


@pytest.mark.parametrize("length,group", [(64, 1), (128, 2), (256, 4)])
def test_representation_shapes_and_aggregation(length, group):
    f = TrajectoryRepresentation(OBS + ACT, length, m_dim=100)
    assert f.rows == 64 and f.group == group
    assert (f.aggregate is None) == (group == 1)
    if group > 1:
        assert f.aggregate.in_features == group * (OBS + ACT) and f.aggregate.out_features == OBS + ACT
    assert [c.kernel_size[0] for c in f.convs] == [1, 2, 4, 8, 16, 32, 64]
    assert [c.out_channels for c in f.convs] == list(KERNEL_COUNTS)
    assert all(c.in_channels == OBS + ACT for c in f.convs)
    assert f.highway.in_features == f.highway.out_features == 75
    assert f(torch.randn(5, length, OBS + ACT)).shape == (5, 100)


def test_aggregation_maps_each_group_of_k_consecutive_pairs_to_one_row():
    f = TrajectoryRepresentation(OBS + ACT, 256)
    x = torch.randn(2, 256, OBS + ACT)
    captured = {}
    f.convs[0].register_forward_pre_hook(lambda module, inputs: captured.update(rows=inputs[0]))
    f(x)
    rows = captured["rows"]  # [B, D, 64] as the convolutions see it
    for r in (0, 17, 63):
        group = x[:, 4 * r: 4 * r + 4, :].reshape(2, -1)  # pairs 4r .. 4r+3, concatenated
        torch.testing.assert_close(rows[:, :, r], torch.relu(f.aggregate(group)))


def test_highway_joint_is_a_sigmoid_gate_between_transform_and_carry():
    f = TrajectoryRepresentation(OBS + ACT, 64)
    x = torch.randn(3, 64, OBS + ACT)
    rows = x.transpose(1, 2)
    concat = torch.cat([torch.relu(c(rows)).amax(2) for c in f.convs], 1)
    h = f.highway(concat)
    gate = torch.sigmoid(h)
    expected = f.out(gate * torch.relu(h) + (1 - gate) * concat)
    torch.testing.assert_close(f(x), expected)


def test_condition_gating_is_an_elementwise_product_of_sigmoid_and_relu():
    g = GatedCondition(4, 3, 7)
    c, m = torch.randn(2, 4), torch.randn(2, 3)
    torch.testing.assert_close(g(c, m), torch.sigmoid(g.condition(c)) * torch.relu(g.main(m)))
    with torch.no_grad():
        g.condition.weight.fill_(0)
        g.condition.bias.fill_(-100)  # a closed gate shuts the main stream
    assert g(c, m).abs().max() < 1e-30


def test_vae_and_actor_shapes():
    agent = VDDDPG(OBS, ACT, small_config())
    mean, log_std = agent.vae.encoder(torch.randn(4, OBS + ACT), torch.randn(4, 100))
    assert mean.shape == log_std.shape == (4, 50)
    assert agent.vae.decoder(torch.randn(4, OBS + ACT), torch.randn(4, 50)).shape == (4, 100)
    assert agent.actor(torch.randn(4, OBS)).abs().max() <= 1
    assert agent.return_model(torch.randn(4, 100)).shape == (4,)


def snapshot(modules):
    return {name: [p.detach().clone() for p in m.parameters()] for name, m in modules.items()}


def moved(before, modules):
    return {name for name, m in modules.items()
            if any(not torch.equal(a, p) for a, p in zip(before[name], m.parameters()))}


def test_return_loss_moves_only_representation_and_return_model():
    agent = VDDDPG(OBS, ACT, small_config())
    replay, rng = filled_replay()
    nets = agent.networks()
    before = snapshot(nets)
    agent.update_return_model(replay, rng)
    assert moved(before, nets) == {"representation", "return_model"}


def test_vae_loss_moves_only_encoder_and_decoder():
    agent = VDDDPG(OBS, ACT, small_config())
    replay, rng = filled_replay()
    agent._prepare_targets(replay, rng, 1)
    nets = agent.networks()
    before = snapshot(nets)
    agent.update_vae(*agent._next_targets(replay, rng, 1))
    assert moved(before, nets) == {"vae"}


def test_actor_loss_moves_only_the_actor_and_leaves_no_stray_gradients():
    agent = VDDDPG(OBS, ACT, small_config())
    nets = agent.networks()
    before = snapshot(nets)
    agent.update_actor(torch.randn(8, OBS))
    assert moved(before, nets) == {"actor"}
    for name in ("vae", "representation", "return_model"):
        assert all(p.grad is None for p in nets[name].parameters())


def test_actor_gradient_ascends_the_decomposed_value():
    torch.manual_seed(0)
    agent = VDDDPG(OBS, ACT, small_config(lr_actor=1e-3, clip=1.0))
    obs = torch.randn(64, OBS)
    eps = torch.randn(64, 50).clamp(-1, 1)

    def value():
        with torch.no_grad():
            return agent.predict_return(torch.cat([obs, agent.actor(obs)], 1), eps).mean().item()

    start = value()
    for _ in range(20):
        agent.update_actor(obs)
    assert value() > start


def test_fast_probe_predictions_equal_the_plain_composition():
    for kind in ("linear", "leaky-relu"):
        agent = VDDDPG(OBS, ACT, small_config(return_model=kind))
        cond = torch.randn(30, OBS + ACT)
        eps = torch.randn(5, 50)
        fast = agent.predict_return_samples(cond, eps)
        with torch.no_grad():
            plain = torch.stack([agent.predict_return(cond, e.expand(30, 50)) for e in eps])
        torch.testing.assert_close(fast, plain, rtol=1e-4, atol=1e-4)


def test_schedule_collect_pretrain_train():
    agent = VDDDPG(OBS, ACT, small_config(collect_steps=10, pretrain_steps=20, return_every_pretrain=5))
    replay, rng = filled_replay()
    nets = agent.networks()
    before = snapshot(nets)
    for step in range(10):
        agent.update(replay, step, rng)
    assert moved(before, nets) == set()  # collection: no update
    for step in range(10, 30):
        agent.update(replay, step, rng)
    assert moved(before, nets) == {"representation", "return_model", "vae"}  # actor frozen
    before = snapshot(nets)
    agent.update(replay, 30, rng)
    assert "actor" in moved(before, nets)


def test_ddpg_critic_and_actor_updates_and_soft_targets():
    agent = DDPG(OBS, ACT, TrainConfig(algo="ddpg", env="HalfCheetah-v5", collect_steps=0, batch_size=8))
    replay, rng = filled_replay()
    nets = agent.networks()
    before = snapshot(nets)
    agent.update(replay, 0, rng)
    assert moved(before, nets) == {"actor", "critic", "actor_target", "critic_target"}
    # the targets move by tau of the difference
    t0 = before["critic_target"][0]
    w = agent.critic.fc1.weight.detach()
    torch.testing.assert_close(agent.critic_target.fc1.weight, t0 + 1e-3 * (w - t0))
