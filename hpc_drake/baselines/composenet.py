"""ComposeNet's networks: frozen skill trunks, compositional layers and a policy layer.

ComposeNet is Sahni, Kumar, Tejani & Isbell 2017, "Learning to Compose Skills" (arXiv
1711.11289; their code: github.com/himanshusahni/ComposeNet). What we took from it:
  - skill trunks: a trained skill's network up to its last hidden layer maps the state to a
    "skill-state embedding"; the trunks stay fixed while a composition is learnt (in their
    code only the compositional layers' variables receive gradients);
  - the compositional layer: the two embeddings concatenated, through one fully connected
    layer with a ReLU, as wide as an embedding (256 in their code):
        c = ReLU(W [e_a ; e_b] + b);
  - more than two skills compose recursively, left to right in the task's order, each step
    with its own weights: c_2 = C_1(e_1, e_2), c_k = C_{k-1}(c_{k-1}, e_k);
  - a policy layer: one linear layer from the composed embedding to the parameters of the
    action distribution (their softmax logits over discrete moves; here the mean and log-std
    of SAC's tanh-squashed Gaussian over the 7-D action, as GaussianActor's).
What differs, as the HPC paper applied it ("we detached the last layer of the primitives ...
and used the remaining networks as skill trunks ... Shared policy layers are not used"):
  - their policy layer was shared by all skills (trained with them, so the skills' embeddings
    share one space, and kept for the composition); our primitives were trained apart, each
    with its own last layer, so the policy layer here is new and trained;
  - their value function had its own compositional layers over the same trunks; the critics
    here are SAC's on the raw observation (why: composenet_sac.py).
Each trunk reads the observation its primitive was trained on: the features named in its
checkpoint (policy.json), picked out of the compound task's observation (as the StateSiever
does for the primitives in meta mode), through the primitive's own frozen normaliser.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from hpc_drake.rl.networks import LOG_STD_MAX, LOG_STD_MIN, GaussianActor, ObservationNormalizer, mlp
from hpc_drake.tasks.spec import FEATURE_SIZES, feature_indices, feature_slices


class SkillTrunk(nn.Module):
    """A primitive's actor without its last layer: its observation -> its skill-state embedding.

    Frozen on construction: no parameter requires a gradient and the module stays in eval mode
    whatever its parent is switched to (train() is a no-op), so it computes exactly what the
    primitive computed up to its last hidden layer."""

    def __init__(self, task: str, features: Sequence[str], hidden_sizes: Sequence[int], source: str = ""):
        super().__init__()
        if not hidden_sizes:
            raise ValueError(f"the {task} trunk needs at least one hidden layer (its embedding)")
        self.task, self.features, self.hidden, self.source = task, tuple(features), tuple(hidden_sizes), str(source)
        self.obs_dim = sum(FEATURE_SIZES[f] for f in self.features)
        self.embedding_dim = self.hidden[-1]
        self.normalizer = ObservationNormalizer(self.obs_dim)
        # GaussianActor's body with its last Linear dropped (slicing keeps the layer keys, so a
        # primitive's body[:-1] state_dict loads here as it is)
        self.body = mlp(self.obs_dim, 1, self.hidden)[:-1]
        self.requires_grad_(False)
        super().train(False)

    @classmethod
    def from_primitive(cls, actor: GaussianActor, task: str, features: Sequence[str], source: str = "") -> "SkillTrunk":
        """The trunk of a trained primitive: its normaliser and all its layers but the last, copied."""
        trunk = cls(task, features, actor.hidden, source)
        if actor.obs_dim != trunk.obs_dim:
            raise ValueError(f"the {task} primitive reads {actor.obs_dim} numbers, its features {list(features)} "
                             f"add up to {trunk.obs_dim}")
        trunk.normalizer.load_state_dict(actor.normalizer.state_dict())
        trunk.body.load_state_dict(actor.body[:-1].state_dict())
        return trunk

    def train(self, mode: bool = True) -> "SkillTrunk":
        return self  # frozen: always in eval mode

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.body(self.normalizer(obs))

    def describe(self) -> dict:
        return {"task": self.task, "feature_names": list(self.features), "hidden_sizes": list(self.hidden),
                "source": self.source}


class CompositionLayer(nn.Module):
    """Sahni et al.'s compositional layer: c = ReLU(W [e_a ; e_b] + b)."""

    def __init__(self, left_dim: int, right_dim: int, out_dim: int):
        super().__init__()
        self.linear = nn.Linear(left_dim + right_dim, out_dim)

    def forward(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.linear(torch.cat([left, right], dim=-1)))


class ComposeNetActor(nn.Module):
    """Compound observation -> (mean, log_std) of the pre-tanh Gaussian, as GaussianActor's.

    trunk k reads its features out of the observation (`feature_names`, in that order); the
    embeddings compose left to right (one CompositionLayer per trunk after the first); the
    policy layer is linear. `hidden` lists the compositional layers' widths (the trainable
    hidden layers; the trunks' own are in architecture())."""

    def __init__(self, feature_names: Sequence[str], act_dim: int, trunks: Sequence[SkillTrunk],
                 composition_size: int = 256):
        super().__init__()
        if len(trunks) < 2:
            raise ValueError(f"a composition needs at least 2 skill trunks, got {len(trunks)}")
        self.feature_names, self.act_dim = tuple(feature_names), int(act_dim)
        slices = feature_slices(self.feature_names)
        self.obs_dim = sum(FEATURE_SIZES[f] for f in self.feature_names)
        for k, trunk in enumerate(trunks):
            missing = [f for f in trunk.features if f not in slices]
            if missing:
                raise ValueError(f"the {trunk.task} trunk reads {missing}, which the observation "
                                 f"{list(self.feature_names)} does not have")
            index = feature_indices(self.feature_names, trunk.features)
            # derived from the names, so not saved: the names in the metadata are the one record
            self.register_buffer(f"sieve_{k}", torch.as_tensor(index, dtype=torch.long), persistent=False)
        self.trunks = nn.ModuleList(trunks)
        self.composition_size = int(composition_size)
        compositions, width = [], trunks[0].embedding_dim
        for trunk in trunks[1:]:
            compositions.append(CompositionLayer(width, trunk.embedding_dim, self.composition_size))
            width = self.composition_size
        self.compositions = nn.ModuleList(compositions)
        self.policy_layer = nn.Linear(width, 2 * self.act_dim)
        self.hidden = (self.composition_size,) * len(compositions)

    @property
    def primitives(self) -> tuple[str, ...]:
        return tuple(trunk.task for trunk in self.trunks)

    def embeddings(self, obs: torch.Tensor) -> list[torch.Tensor]:
        """Each trunk's skill-state embedding of `obs` (its own features, its own normaliser)."""
        return [trunk(obs.index_select(-1, getattr(self, f"sieve_{k}"))) for k, trunk in enumerate(self.trunks)]

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        first, *rest = self.embeddings(obs)
        composed = first
        for composition, embedding in zip(self.compositions, rest):
            composed = composition(composed, embedding)
        mean, log_std = self.policy_layer(composed).chunk(2, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def trainable_parameters(self) -> list[nn.Parameter]:
        """The compositional and policy layers' parameters (the trunks' are frozen)."""
        return list(self.compositions.parameters()) + list(self.policy_layer.parameters())

    # -- what a checkpoint records to build it again (hpc_drake.checkpoints) -------------------
    def architecture(self) -> dict:
        return {"composition_size": self.composition_size, "trunks": [t.describe() for t in self.trunks]}

    @classmethod
    def from_metadata(cls, metadata: dict) -> "ComposeNetActor":
        """An untrained actor of the shape a checkpoint's policy.json describes (its weights,
        the trunks' included, are then loaded from policy.pt)."""
        architecture = metadata.get("architecture")
        if not isinstance(architecture, dict):
            raise ValueError("field 'architecture' (the trunks and the composition size) is missing")
        trunks = [SkillTrunk(t["task"], t["feature_names"], t["hidden_sizes"], t.get("source", ""))
                  for t in architecture["trunks"]]
        actor = cls(metadata["feature_names"], metadata["out_dim"], trunks, architecture["composition_size"])
        if list(actor.hidden) != list(metadata["hidden_sizes"]):
            raise ValueError(f"field 'hidden_sizes' is {metadata['hidden_sizes']}, but {len(trunks)} trunks composed "
                             f"{architecture['composition_size']} wide make {list(actor.hidden)}")
        return actor
