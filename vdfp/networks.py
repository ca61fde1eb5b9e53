"""The networks of the appendix (Tables 5 and 7): actor, f_CNN, U, the conditional VAE and DDPG's critic.

All layers start as in the official code: weights ~ N(0, 1/fan_in), biases 0.

Layouts: a trajectory segment is ``[B, L, D]`` with ``D = obs_dim + action_dim``; f_CNN works on the contiguous
``[B, D, T]`` layout so that each kernel height ``h`` is one ``conv1d`` with ``D`` input channels, which is the
same operator as the paper's ``h x D`` 2-D filter with valid padding and about twice as fast on a CPU.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

KERNEL_HEIGHTS = (1, 2, 4, 8, 16, 32, 64)
KERNEL_COUNTS = (20, 20, 10, 10, 5, 5, 5)  # 75 filters in all
LOG_STD_MIN, LOG_STD_MAX = -4.0, 15.0


def lecun_normal_(layer: nn.Module) -> nn.Module:
    """The official code's initialiser: weights ~ N(0, 1/fan_in), biases 0."""
    weight = layer.weight
    fan_in = weight[0].numel()
    nn.init.normal_(weight, 0.0, math.sqrt(1.0 / fan_in))
    if layer.bias is not None:
        nn.init.zeros_(layer.bias)
    return layer


class Actor(nn.Module):
    """pi(s): FC(o,200) ReLU, FC(200,100) ReLU, FC(100,a) tanh, in normalised action units [-1, 1]."""

    def __init__(self, obs_dim: int, action_dim: int):
        super().__init__()
        self.fc1 = lecun_normal_(nn.Linear(obs_dim, 200))
        self.fc2 = lecun_normal_(nn.Linear(200, 100))
        self.fc3 = lecun_normal_(nn.Linear(100, action_dim))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.fc3(F.relu(self.fc2(F.relu(self.fc1(obs))))))


class Critic(nn.Module):
    """DDPG's Q(s,a) as in the official repository: s -> 200 ReLU, concat a -> 100 ReLU -> 1."""

    def __init__(self, obs_dim: int, action_dim: int):
        super().__init__()
        self.fc1 = lecun_normal_(nn.Linear(obs_dim, 200))
        self.fc2 = lecun_normal_(nn.Linear(200 + action_dim, 100))
        self.fc3 = lecun_normal_(nn.Linear(100, 1))

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        h = F.relu(self.fc1(obs))
        h = F.relu(self.fc2(torch.cat([h, action], dim=-1)))
        return self.fc3(h).squeeze(-1)


class TrajectoryRepresentation(nn.Module):
    """f_CNN (Eqs. 8-9): m = FC(dropout(highway(maxpool(ReLU(conv_h(tau)))))).

    For ``L > 64`` an aggregation layer FC(kD, D) ReLU first maps each group of ``k = L / 64`` consecutive
    pairs to one row, so the convolutions always see 64 rows.
    """

    def __init__(self, pair_dim: int, max_length: int, m_dim: int = 100, dropout: float = 0.0):
        super().__init__()
        self.pair_dim = pair_dim
        self.max_length = max_length
        self.rows = min(max_length, 64)
        self.group = max_length // self.rows
        self.aggregate = lecun_normal_(nn.Linear(self.group * pair_dim, pair_dim)) if self.group > 1 else None
        heights = [h for h in KERNEL_HEIGHTS if h <= self.rows]
        counts = KERNEL_COUNTS[: len(heights)]
        self.convs = nn.ModuleList(lecun_normal_(nn.Conv1d(pair_dim, n, h)) for h, n in zip(heights, counts))
        width = sum(counts)
        self.highway = lecun_normal_(nn.Linear(width, width))
        self.dropout = nn.Dropout(dropout)
        self.out = lecun_normal_(nn.Linear(width, m_dim))

    def forward(self, segments: torch.Tensor) -> torch.Tensor:
        """``segments``: [B, L, D] zero-padded state-action pairs -> m: [B, m_dim]."""
        batch = segments.shape[0]
        if self.aggregate is not None:
            rows = F.relu(self.aggregate(segments.reshape(batch, self.rows, self.group * self.pair_dim)))
        else:
            rows = segments
        x = rows.transpose(1, 2).contiguous()  # [B, D, 64]
        concat = torch.cat([F.relu(conv(x)).amax(dim=2) for conv in self.convs], dim=1)
        h = self.highway(concat)
        gate = torch.sigmoid(h)
        joint = gate * F.relu(h) + (1.0 - gate) * concat
        return self.out(self.dropout(joint))


class ReturnModel(nn.Module):
    """U(m): Linear(m_dim, 1) (Eq. 10); ``leaky-relu`` adds the ablation's 50-unit leaky-ReLU layer first."""

    def __init__(self, m_dim: int = 100, kind: str = "linear"):
        super().__init__()
        self.kind = kind
        if kind == "linear":
            self.hidden = None
            self.out = lecun_normal_(nn.Linear(m_dim, 1))
        elif kind == "leaky-relu":
            self.hidden = lecun_normal_(nn.Linear(m_dim, 50))
            self.out = lecun_normal_(nn.Linear(50, 1))
        else:
            raise ValueError(f"unknown return model {kind!r}")

    def forward(self, m: torch.Tensor) -> torch.Tensor:
        if self.hidden is not None:
            m = F.leaky_relu(self.hidden(m))
        return self.out(m).squeeze(-1)


class GatedCondition(nn.Module):
    """sigmoid(FC(s,a)) * ReLU(FC(x)): the element-wise product of a condition stream and a main stream."""

    def __init__(self, condition_dim: int, main_dim: int, width: int):
        super().__init__()
        self.condition = lecun_normal_(nn.Linear(condition_dim, width))
        self.main = lecun_normal_(nn.Linear(main_dim, width))

    def forward(self, condition: torch.Tensor, main: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.condition(condition)) * F.relu(self.main(main))


class Encoder(nn.Module):
    """q_phi(z | m, s, a): gated 400, FC(400,200) ReLU, heads mean and log_std (clipped to [-4, 15])."""

    def __init__(self, sa_dim: int, m_dim: int = 100, z_dim: int = 50):
        super().__init__()
        self.gate = GatedCondition(sa_dim, m_dim, 400)
        self.fc = lecun_normal_(nn.Linear(400, 200))
        self.mean = lecun_normal_(nn.Linear(200, z_dim))
        self.log_std = lecun_normal_(nn.Linear(200, z_dim))

    def forward(self, sa: torch.Tensor, m: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = F.relu(self.fc(self.gate(sa, m)))
        return self.mean(h), self.log_std(h).clamp(LOG_STD_MIN, LOG_STD_MAX)


class Decoder(nn.Module):
    """p_varphi(m | z, s, a): gated 200, FC(200,400) ReLU, FC(400, m_dim)."""

    def __init__(self, sa_dim: int, m_dim: int = 100, z_dim: int = 50):
        super().__init__()
        self.gate = GatedCondition(sa_dim, z_dim, 200)
        self.fc = lecun_normal_(nn.Linear(200, 400))
        self.out = lecun_normal_(nn.Linear(400, m_dim))

    def forward(self, sa: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        return self.out(F.relu(self.fc(self.gate(sa, z))))


class ConditionalVAE(nn.Module):
    """The conditional VAE of Section 4.3; its decoder with clipped noise is the predictor P (Eq. 12)."""

    def __init__(self, sa_dim: int, m_dim: int = 100, z_dim: int = 50):
        super().__init__()
        self.z_dim = z_dim
        self.encoder = Encoder(sa_dim, m_dim, z_dim)
        self.decoder = Decoder(sa_dim, m_dim, z_dim)
