"""Plain MLP actor and critic (the baselines, and the targets of `export`)."""
from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from symslip.nets.norm import hidden_norm

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


def mlp(sizes: Sequence[int], norm: str = "none") -> nn.Sequential:
    """Linear layers of the given sizes with ReLU between them (none after the last); every hidden
    layer is Linear → `hidden_norm` ``norm`` → ReLU."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        if i:
            layers += hidden_norm(norm, a)
            layers.append(nn.ReLU())
        layers.append(nn.Linear(a, b))
    return nn.Sequential(*layers)


class GaussianActor(nn.Module):
    """obs -> (mean, log_std) of a diagonal Gaussian; `net` outputs [mean, log_std]."""

    def __init__(self, net: nn.Sequential, obs_dim: int, act_dim: int,
                 hidden: Sequence[int]) -> None:
        super().__init__()
        self.net, self.obs_dim, self.act_dim, self.hidden = net, obs_dim, act_dim, tuple(hidden)

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        mean, log_std = self.net(obs).split(self.act_dim, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)


class QCritic(nn.Module):
    """(obs, act) -> Q of shape batch; `net` maps [obs, act] to one value."""

    def __init__(self, net: nn.Sequential, obs_dim: int, act_dim: int,
                 hidden: Sequence[int]) -> None:
        super().__init__()
        self.net, self.obs_dim, self.act_dim, self.hidden = net, obs_dim, act_dim, tuple(hidden)

    def forward(self, obs: Tensor, act: Tensor) -> Tensor:
        return self.net(torch.cat([obs, act], dim=-1)).squeeze(-1)


class MLPActor(GaussianActor):
    """Plain MLP actor: obs -> (mean, log_std), log_std clamped to [-20, 2]."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (256, 256)) -> None:
        super().__init__(mlp([obs_dim, *hidden, 2 * act_dim]), obs_dim, act_dim, hidden)


class MLPCritic(QCritic):
    """Plain MLP critic: (obs, act) -> Q (batch,); ``norm``: the hidden layers' normalisation (`NORMS`)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (256, 256),
                 norm: str = "none") -> None:
        super().__init__(mlp([obs_dim + act_dim, *hidden, 1], norm), obs_dim, act_dim, hidden)
