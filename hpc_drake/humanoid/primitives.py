"""The walking and running primitives the jog meta-policy composes, from their sources.

A primitive is a Gaussian policy obs (348, or what its env's observation flags leave) -> (mean, std) over the 17-D pre-tanh action, as
the arm's primitives are. Sources (`primitives=` of HumanoidJog-v0 in meta mode, for all of
them or per primitive in a dict {"humanoid_walk": ..., "humanoid_run": ...}):
- None: the shipped checkpoint training/checkpoints/<primitive>/ (trained on HumanoidWalk-v0 /
  HumanoidRun-v0 in flat mode); a missing one raises CheckpointError naming the path.
- "placeholder": a fixed random Gaussian policy (`PlaceholderGaussian`), different for walk
  and run, until trained primitives exist. It does not walk or run.
- a checkpoint directory, a torch GaussianActor (or any module giving (mean, log_std)), or a
  callable obs -> (mean, std).
"""

from __future__ import annotations

import os

import numpy as np

from hpc_drake.checkpoints import CheckpointError, default_checkpoint_dir, load_policy
from hpc_drake.humanoid.observation import OBSERVATION_DIM
from hpc_drake.humanoid.tasks import RUN, WALK

PLACEHOLDER = "placeholder"
PLACEHOLDER_SEEDS = {WALK: 1, RUN: 2}
PLACEHOLDER_STD = 0.5  # pre-tanh
PLACEHOLDER_GAIN = 0.05  # scale of the random linear map's entries


class PlaceholderGaussian:
    """mean = W obs + b with fixed random W, b (seeded), std constant: a well-formed,
    deterministic stand-in for a trained primitive."""

    def __init__(self, seed: int, obs_dim: int = OBSERVATION_DIM, act_dim: int = 17):
        rng = np.random.default_rng(seed)
        self.weight = rng.normal(0.0, PLACEHOLDER_GAIN, (act_dim, obs_dim))
        self.bias = rng.normal(0.0, 0.1, act_dim)
        self.std = np.full(act_dim, PLACEHOLDER_STD)

    def __call__(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.weight @ np.asarray(obs, dtype=float) + self.bias, self.std


def resolve_primitive(name: str, source, action_names, obs_dim: int = OBSERVATION_DIM,
                      placeholder_seeds: dict[str, int] = PLACEHOLDER_SEEDS) -> object:
    """The policy object for primitive `name` (a PrimitiveSystem takes it as it is). `obs_dim`
    and `placeholder_seeds` are the humanoid's unless given (the half-cheetah passes its own)."""
    if isinstance(source, str) and source == PLACEHOLDER:
        return PlaceholderGaussian(placeholder_seeds[name], obs_dim=obs_dim, act_dim=len(action_names))
    if source is None:
        directory = default_checkpoint_dir(name)
        if not (directory / "policy.json").is_file():
            raise CheckpointError(
                f"no shipped checkpoint for the {name} primitive: {directory / 'policy.json'} does not "
                f"exist. Train it on its flat env, pass its directory (primitives={{{name!r}: path}}), "
                f"or pass primitives={PLACEHOLDER!r} for stand-in policies.")
        source = directory
    if isinstance(source, (str, os.PathLike)):
        module, _ = load_policy(source, kind="primitive", action_names=action_names)
        if module.obs_dim != obs_dim:
            raise CheckpointError(f"{source}: the {name} primitive observes {module.obs_dim} numbers, "
                                  f"its env {obs_dim}")
        return module
    if callable(source):  # torch modules are callable too; PrimitiveSystem adapts them
        return source
    raise ValueError(f"primitive source for {name!r} must be None, {PLACEHOLDER!r}, a checkpoint directory, "
                     f"a torch module or a callable; got {source!r}")


def resolve_primitives(children, primitives, action_names, **env_sizes) -> dict[str, object]:
    """child -> policy for every child, from one source for all or a dict child -> source
    (`env_sizes`: obs_dim, placeholder_seeds of resolve_primitive)."""
    if isinstance(primitives, dict):
        unknown = set(primitives) - set(children)
        if unknown:
            raise ValueError(f"primitives name unknown children {sorted(unknown)}; the children are {list(children)}")
        sources = {child: primitives.get(child) for child in children}
    else:
        sources = {child: primitives for child in children}
    return {child: resolve_primitive(child, sources[child], action_names, **env_sizes) for child in children}
