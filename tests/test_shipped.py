"""Smoke checks of the shipped policies in training/checkpoints/ (not their evaluation)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import hpc_drake  # noqa: F401
from hpc_drake.checkpoints import default_checkpoint_dir, load_policy
from hpc_drake.envs import TASK_ENV_IDS
from hpc_drake.rl.envutil import ActionMap, policy_fn
from hpc_drake.tasks.spec import get_task

SHIPPED = [task for task in TASK_ENV_IDS if (default_checkpoint_dir(task) / "policy.json").exists()]


def test_something_is_shipped_or_nothing_claims_to_be():
    evaluations = list(default_checkpoint_dir("x").parent.glob("*/policy.json"))
    assert len(evaluations) == len(SHIPPED)


@pytest.mark.parametrize("task", SHIPPED)
def test_shipped_metadata_matches_the_task(task):
    spec = get_task(task)
    module, meta = load_policy(default_checkpoint_dir(task), task=task, feature_names=spec.features)
    expected_actions = list(spec.children) if spec.is_compound else list(spec.action_names)
    assert meta["action_names"] == expected_actions
    assert meta["kind"] == ("meta_policy" if spec.is_compound else "primitive")
    assert meta["evaluation"]["episodes"] == 100


@pytest.mark.parametrize("task", SHIPPED)
def test_shipped_policy_succeeds_in_two_of_three_episodes(task):
    directory = default_checkpoint_dir(task)
    module, meta = load_policy(directory, task=task)
    env = gym.make(meta["extra"]["env_id"], **meta["extra"]["env_kwargs"])
    act = policy_fn(module, meta["kind"], ActionMap(env.action_space, meta["kind"]))
    successes = 0
    for seed in (100_000, 100_001, 100_002):  # seeds of the held-out evaluation
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(act(obs))
            done = terminated or truncated
        successes += info["is_success"]
    assert successes >= 2, f"{task}: {successes}/3"
    assert json.loads((directory / "policy.json").read_text())["extra"]["env_kwargs"].get("deterministic", True)
