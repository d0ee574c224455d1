"""Twin Q critics Q_k(s, a), k = 1..E, evaluated together.

The E critics are one "ensemble MLP": each layer holds E weight matrices and runs as one
batched matmul (baddbmm), which costs about the same as a single critic on a CPU; that is
where most of the speed of our gradient step comes from. The critics are still independent
networks (own initialisation, own parameters), exactly as two nn.Sequential would be.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from hpc_drake.rl.networks import ObservationNormalizer


class EnsembleLinear(nn.Module):
    """E independent linear layers: (E, B, in) -> (E, B, out)."""

    def __init__(self, ensemble: int, in_dim: int, out_dim: int):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(ensemble, in_dim, out_dim))
        self.bias = nn.Parameter(torch.empty(ensemble, 1, out_dim))
        # nn.Linear's default initialisation, per member
        bound = 1.0 / math.sqrt(in_dim)
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


class TwinQ(nn.Module):
    """(obs, action) -> Q values of shape (E, B); obs normalised by its own buffers."""

    def __init__(self, obs_dim: int, act_dim: int, hidden=(256, 256), ensemble: int = 2):
        super().__init__()
        self.obs_dim, self.act_dim, self.hidden, self.ensemble = obs_dim, act_dim, tuple(hidden), ensemble
        self.normalizer = ObservationNormalizer(obs_dim)
        layers: list[nn.Module] = []
        in_dim = obs_dim + act_dim
        for width in hidden:
            layers += [EnsembleLinear(ensemble, in_dim, width), nn.ReLU(inplace=True)]
            in_dim = width
        layers.append(EnsembleLinear(ensemble, in_dim, 1))
        self.body = nn.Sequential(*layers)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        x = torch.cat([self.normalizer(obs), action], dim=-1)
        x = x.unsqueeze(0).expand(self.ensemble, *x.shape)
        return self.body(x).squeeze(-1)
