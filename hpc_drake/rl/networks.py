"""Networks shared by training and by the Drake systems that run the trained policies.

Each actor carries its observation normaliser as buffers, so a checkpoint (state_dict)
holds everything needed to run it.
"""

from __future__ import annotations

import torch
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
# The smallest std an observation normaliser divides by, in the features' own units (m, rad,
# rotation-matrix entries, 0/1 touch): about the spread of the positions that do vary in a
# warm-up (box and hand positions over the table). A feature that stays constant through the
# warm-up (no touch yet, the box at rest) has a measured std near 0; dividing by it put the
# first touch and lift 1e6 standard deviations outside everything the critic had seen, and
# picking's critic diverged there (its Q jumped to 3.5e3 where no return exceeded 208). With
# this floor a touch is 10 and a 7 cm lift 0.7 normalised units away from the warm-up's value.
MIN_OBSERVATION_STD = 0.1


def mlp(in_dim: int, out_dim: int, hidden: tuple[int, ...] | list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(in_dim, width), nn.ReLU()]
        in_dim = width
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


class ObservationNormalizer(nn.Module):
    """(obs - mean) / std with fixed buffers; identity until set_statistics is called.

    set_statistics floors the std at MIN_OBSERVATION_STD. Checkpoints carry the buffers as
    they were set, so a policy trained with an earlier floor runs as it was trained."""

    def __init__(self, obs_dim: int):
        super().__init__()
        self.register_buffer("mean", torch.zeros(obs_dim))
        self.register_buffer("std", torch.ones(obs_dim))

    def set_statistics(self, mean, std) -> None:
        self.mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.std.copy_(torch.as_tensor(std, dtype=torch.float32).clamp_min(MIN_OBSERVATION_STD))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs - self.mean) / self.std


class GaussianActor(nn.Module):
    """obs -> (mean, log_std) of the pre-tanh Gaussian of a SAC policy."""

    def __init__(self, obs_dim: int, act_dim: int, hidden=(256, 256)):
        super().__init__()
        self.obs_dim, self.act_dim, self.hidden = obs_dim, act_dim, tuple(hidden)
        self.normalizer = ObservationNormalizer(obs_dim)
        self.body = mlp(obs_dim, 2 * act_dim, hidden)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_std = self.body(self.normalizer(obs)).chunk(2, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)


class WeightActor(nn.Module):
    """obs -> weights on the simplex (softmax): the deterministic meta-policy of HPC."""

    def __init__(self, obs_dim: int, num_primitives: int, hidden=(256, 256)):
        super().__init__()
        self.obs_dim, self.num_primitives, self.hidden = obs_dim, num_primitives, tuple(hidden)
        self.normalizer = ObservationNormalizer(obs_dim)
        self.body = mlp(obs_dim, num_primitives, hidden)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.body(self.normalizer(obs)), dim=-1)
