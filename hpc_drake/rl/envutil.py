"""What the trainer and the evaluator need to know about an env: make it, check its
spaces, map agent actions to env actions, and name its features/actions for checkpoints."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch

from hpc_drake.checkpoints import GAUSSIAN_KINDS


def make_env(env_id: str, kwargs: dict | None = None) -> gym.Env:
    """gymnasium.make(env_id, **kwargs); our own envs register when hpc_drake.envs is imported."""
    if env_id.startswith("hpc_drake/"):
        import hpc_drake.envs  # noqa: F401  (registers the ids)
    try:
        return gym.make(env_id, **(kwargs or {}))
    except gym.error.Error as e:
        raise ValueError(f"cannot make env {env_id!r} with kwargs {kwargs!r}: {e}") from None


def box_dim(space, what: str, env_id: str) -> int:
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise ValueError(f"env {env_id!r}: the {what} space must be a 1-D Box, got {space}")
    return int(space.shape[0])


class ActionMap:
    """Agent action -> env action. SAC (a primitive, a composenet) acts in [-1, 1]^d, mapped
    affinely onto the Box; a meta-policy's weights are passed through unchanged."""

    def __init__(self, space: gym.spaces.Box, kind: str):
        self.dtype = space.dtype
        self.scale = None
        if kind in GAUSSIAN_KINDS:
            low, high = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)
            if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
                raise ValueError(f"SAC needs a bounded action space, got {space}")
            if not (np.allclose(low, -1.0) and np.allclose(high, 1.0)):
                self.low, self.scale = low, (high - low) / 2.0

    def __call__(self, action: np.ndarray) -> np.ndarray:
        if self.scale is not None:
            action = self.low + (np.asarray(action, np.float64) + 1.0) * self.scale
        return np.asarray(action, dtype=self.dtype)


def policy_fn(module: torch.nn.Module, kind: str, action_map: ActionMap):
    """Deterministic obs -> env action of an exported actor: tanh(mean) or the weights."""

    @torch.no_grad()
    def act(obs):
        out = module(torch.as_tensor(np.asarray(obs, np.float32)))
        action = torch.tanh(out[0]) if kind in GAUSSIAN_KINDS else out
        return action_map(action.numpy())

    return act


def observation_feature_names(env: gym.Env, obs_dim: int) -> list[str]:
    """The env's feature names in observation order (hpc_drake envs expose `feature_slices`),
    else generic obs_0 .. obs_{obs_dim - 1}."""
    slices = getattr(env.unwrapped, "feature_slices", None) or getattr(env, "feature_slices", None)
    return list(slices) if slices else [f"obs_{i}" for i in range(obs_dim)]


def describe_env(env: gym.Env, env_id: str, kind: str) -> dict:
    """task / feature_names / action_names for hpc_drake.checkpoints.save_policy.

    hpc_drake envs expose `feature_slices` (name -> slice) and their unwrapped env a task
    spec (attribute `task_spec` or `spec_task`, or `task` holding a TaskSpec, an object with
    a `.spec` TaskSpec, or a task name); a meta-policy's
    actions are the weights of the task's primitives (the spec's children). Other envs get
    the env id as task and generic names obs_i / act_i.
    """
    base = env.unwrapped
    obs_dim = box_dim(env.observation_space, "observation", env_id)
    act_dim = box_dim(env.action_space, "action", env_id)
    task_attr = getattr(base, "task", None)
    candidates = (getattr(base, "task_spec", None), getattr(base, "spec_task", None),
                  getattr(task_attr, "spec", None), task_attr)
    spec = next((c for c in candidates if hasattr(c, "action_names") and hasattr(c, "children")), None)
    if spec is None and isinstance(task_attr, str):
        from hpc_drake.tasks.spec import get_task

        spec = get_task(task_attr)
    feature_names = observation_feature_names(env, obs_dim)
    action_names = None
    if spec is not None:
        if kind == "meta_policy":
            names = getattr(base, "weight_names", None) or getattr(base, "primitive_names", None) or spec.children
        else:
            names = spec.action_names
        if names and len(names) == act_dim:
            action_names = list(names)
    return {
        "task": spec.name if spec is not None else env_id,
        "feature_names": feature_names,
        "action_names": action_names or [f"act_{i}" for i in range(act_dim)],
    }
