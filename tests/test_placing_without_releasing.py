"""placing_without_releasing (hpc_drake/tasks/placing_without_releasing.py): placing's task over
reaching and grasping. Reaching holds the box over the destination and does not let go; an
auxiliary over the gripper that opens the hand there places it."""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest

import hpc_drake  # noqa: F401  (registers the envs)
from hpc_drake.hierarchy import tree_from_sources
from hpc_drake.robot import scene
from hpc_drake.systems.tree import AuxiliaryLeaf
from hpc_drake.tasks import make_task
from hpc_drake.tasks.placing_without_releasing import (OVER_DESTINATION_HEIGHT, OVER_DESTINATION_XY,
                                                     box_over_destination, scripted_release)
from hpc_drake.tasks.spec import get_task

TASK = "placing_without_releasing"
ENV_ID = "hpc_drake/PlacingWithoutReleasing-v0"
SEEDS = (100000, 100001, 100002)  # held-out seeds: the shipped reaching holds each box over its destination


def test_its_task_is_placings_over_picking_skills():
    spec, placing = get_task(TASK), get_task("placing")
    assert spec.children == ("reaching", "grasping") == get_task("picking").children
    assert (spec.features, spec.action_names, spec.level) == (placing.features, placing.action_names, 2)
    task, placing_task = make_task(TASK), make_task("placing")
    for seed in range(20):
        a, b = task.sample_start(np.random.default_rng(seed)), placing_task.sample_start(np.random.default_rng(seed))
        for field in fields(a):
            np.testing.assert_array_equal(getattr(a, field.name), getattr(b, field.name))
    assert type(task).evaluate is type(placing_task).evaluate
    assert type(task).reach_target is type(placing_task).reach_target


def test_over_the_destination_by_hand():
    slices = get_task(TASK).feature_slices
    obs = np.zeros(get_task(TASK).observation_dim)
    obs[slices["destination"]] = [0.5, 0.1, scene.BOX_REST_Z]

    def at(dx, dy, height):
        o = obs.copy()
        o[slices["object_position"]] = [0.5 + dx, 0.1 + dy, scene.BOX_REST_Z + height]
        return box_over_destination(o)

    assert at(0.0, 0.0, 0.04)  # where reaching holds it: 4-5 cm above its rest height
    assert at(0.015, 0.015, 0.0)  # 2.1 cm off in xy
    assert not at(0.02, 0.02, 0.0)  # 2.8 cm off: beyond OVER_DESTINATION_XY
    assert not at(0.0, 0.0, OVER_DESTINATION_HEIGHT + 0.001)
    assert OVER_DESTINATION_XY == 0.025 and OVER_DESTINATION_HEIGHT == 0.06


def test_flat_episodes_are_placings(envs):
    env, placing = envs(ENV_ID), envs("hpc_drake/Placing-v0")
    rng = np.random.default_rng(0)
    a, _ = env.reset(seed=7)
    b, _ = placing.reset(seed=7)
    np.testing.assert_array_equal(a, b)
    for _ in range(10):
        action = rng.uniform(-1, 1, 7)
        a, ra, *_ = env.step(action)
        b, rb, *_ = placing.step(action)
        np.testing.assert_array_equal(a, b)
        assert ra == rb


def _release_tree():
    """The shipped reaching and grasping, the weights from outside, and a scripted auxiliary over
    the gripper: open as fast as the action allows over the destination, nothing elsewhere."""
    node = tree_from_sources(TASK, None, "input")
    return replace(node, auxiliary=AuxiliaryLeaf(TASK, scripted_release, "scripted", action_names=("gripper",)))


@pytest.mark.parametrize("seed", SEEDS)
def test_reaching_holds_the_box_over_the_destination_and_does_not_let_go(envs, seed):
    env = envs(ENV_ID, mode="meta", deterministic=True)
    obs, _ = env.reset(seed=seed)
    touch = get_task(TASK).feature_slices["touch"]
    for _ in range(60):
        obs, _, terminated, truncated, info = env.step(np.array([1.0, 0.0]))  # all reaching
        assert not (terminated or truncated)
    assert box_over_destination(obs) and obs[touch][0] == 1.0 and not info["is_success"]


@pytest.mark.parametrize("seed", SEEDS)
def test_an_auxiliary_that_lets_go_over_the_destination_places_the_box(envs, seed):
    env = envs(ENV_ID, mode="meta", deterministic=True, primitives=_release_tree())
    assert env.action_space.shape == (3,)  # reaching, grasping, the auxiliary
    env.reset(seed=seed)
    for _ in range(80):
        _, _, terminated, truncated, info = env.step(np.array([0.5, 0.0, 0.5]))
        if terminated or truncated:
            break
    assert info["is_success"] and terminated
