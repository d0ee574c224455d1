"""Random policy checkpoints for the tests of the policy tree and the demo
(tests/test_policy_tree.py, tests/test_demo.py)."""

from __future__ import annotations

import torch

from hpc_drake.checkpoints import save_policy
from hpc_drake.rl.networks import GaussianActor, WeightActor
from hpc_drake.tasks.spec import get_task


def save_random_policy(root, task: str, seed: int = 0, training_steps: int = 7, evaluation: dict | None = None):
    """A small random checkpoint for `task` (a primitive, or a compound task's meta-policy)
    under root/task, with the task's feature and action names; returns its module."""
    torch.manual_seed(seed)
    spec = get_task(task)
    if spec.is_compound:
        module, kind, names = WeightActor(spec.observation_dim, len(spec.children), (8,)), "meta_policy", spec.children
    else:
        module, kind, names = GaussianActor(spec.observation_dim, spec.action_dim, (8,)), "primitive", spec.action_names
    save_policy(root / task, module, kind=kind, task=task, feature_names=spec.features, action_names=names,
                hidden_sizes=(8,), training_steps=training_steps, seed=seed, evaluation=evaluation)
    return module
