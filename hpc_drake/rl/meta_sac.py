"""Meta-SAC: the paper's training of a meta-policy over fixed primitives (Sections III-IV).

The meta-MDP's action is the weight vector w on the simplex over P primitives; the
meta-policy is DETERMINISTIC, w = WeightActor(s) (softmax). Its "entropy" is that of the
categorical distribution with parameters w, H(w) = -sum_i w_i log w_i (the paper's
maximum-entropy meta objective, eq. 4). Everything else is SAC (see sac.py):
    y          = r + gamma^k (1 - d) (min_j Q'_j(s', w(s')) + alpha H(w(s')))
    actor loss = -(min_j Q_j(s, w(s)) + alpha H(w(s)))
    alpha loss = log_alpha (H(w(s)) - target_entropy)
Choices (the paper is silent):
  - target entropy = target_entropy_fraction * log(P), default 0.3 log P (H of one state's
    weights is at most log P, uniform). With P = 2 that average entropy is what (0.95, 0.05)
    weights have: decisive weights are allowed, collapse to one-hot is not (a saturated
    softmax has no gradient left to change its mind).
  - exploration comes from the env, which samples the composed Gaussian (mode="meta",
    deterministic=False); the agent only outputs a point on the simplex. During warm-up
    the weights are drawn uniformly on the simplex (Dirichlet(1, ..., 1)); afterwards,
    optionally, w <- (1 - eps) w + eps Dirichlet(c) with eps = exploration_mix (default 0:
    the paper's deterministic meta-policy). The executed weights are what is stored.
  - the env may renormalise the weights; the agent's output already sums to 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from hpc_drake.rl.networks import WeightActor
from hpc_drake.rl.sac import SAC, SACConfig


def categorical_entropy(weights: torch.Tensor) -> torch.Tensor:
    """H(w) = -sum_i w_i log w_i over the last dim (0 log 0 = 0)."""
    return -(weights * weights.clamp_min(1e-12).log()).sum(-1)


@dataclass
class MetaSACConfig(SACConfig):
    """Hyperparameters of meta-SAC: SAC's, plus how the weights explore."""

    target_entropy_fraction: float = 0.3  # used when target_entropy is not given
    exploration_mix: float = 0.0  # eps of the Dirichlet mixing after warm-up
    dirichlet_concentration: float = 1.0  # c of the warm-up and mixing Dirichlet

    def __post_init__(self):
        super().__post_init__()
        if not 0.0 <= self.target_entropy_fraction <= 1.0:
            raise ValueError(f"target_entropy_fraction must be in [0, 1], got {self.target_entropy_fraction!r}")
        if not 0.0 <= self.exploration_mix <= 1.0:
            raise ValueError(f"exploration_mix must be in [0, 1], got {self.exploration_mix!r}")
        if self.dirichlet_concentration <= 0:
            raise ValueError(f"dirichlet_concentration must be > 0, got {self.dirichlet_concentration!r}")


class MetaSAC(SAC):
    """Deterministic simplex-valued actor, twin Q(s, w), categorical-entropy temperature."""

    kind = "meta_policy"

    def __init__(self, obs_dim: int, num_primitives: int, config: MetaSACConfig | None = None, seed: int = 0):
        if num_primitives < 2:
            raise ValueError(f"a meta-policy needs at least 2 primitives, got {num_primitives}")
        super().__init__(obs_dim, num_primitives, config or MetaSACConfig())
        self.num_primitives = num_primitives
        self.noise_rng = np.random.default_rng(seed)  # only for exploration_mix > 0

    def _make_actor(self):
        return WeightActor(self.obs_dim, self.act_dim, self.config.hidden_sizes)

    def _default_target_entropy(self) -> float:
        return self.config.target_entropy_fraction * math.log(self.act_dim)

    @property
    def max_entropy(self) -> float:
        """The categorical entropy of uniform weights, log P: the most H(w) can be."""
        return math.log(self.act_dim)

    def _act_with_entropy(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        weights = self.actor(obs)
        return weights, categorical_entropy(weights)

    @torch.no_grad()
    def act(self, obs, deterministic: bool = False) -> np.ndarray:
        """Weights on the simplex for one observation (or a batch)."""
        weights = self.actor(torch.as_tensor(np.asarray(obs, np.float32))).numpy()
        eps = self.config.exploration_mix
        if not deterministic and eps > 0:
            noise = self.noise_rng.dirichlet(
                np.full(self.act_dim, self.config.dirichlet_concentration), size=weights.shape[:-1]
            )
            weights = ((1.0 - eps) * weights + eps * noise).astype(np.float32)
        return weights

    def random_action(self, rng: np.random.Generator) -> np.ndarray:
        """A warm-up action: weights drawn from Dirichlet(c, ..., c) (uniform for c = 1)."""
        return rng.dirichlet(np.full(self.act_dim, self.config.dirichlet_concentration)).astype(np.float32)

    def state_dict(self) -> dict:
        return {**super().state_dict(), "noise_rng": self.noise_rng.bit_generator.state}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.noise_rng.bit_generator.state = state["noise_rng"]
