"""placing_yawed (hpc_drake/tasks/placing_yawed.py): its success rule, start, feature and env, and
that placing's episodes are unchanged by the destination's new yaw."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import hpc_drake  # noqa: F401  (registers the envs)
from hpc_drake.robot import scene
from hpc_drake.tasks import make_task
from hpc_drake.tasks.base import R_DOWN
from hpc_drake.tasks.features import Snapshot, box_yaw, box_yaw_to_destination
from hpc_drake.tasks.placing_yawed import ALIGN_TOLERANCE, ALIGN_WEIGHT, MAX_YAW
from hpc_drake.tasks.spec import get_task

TASK = "placing_yawed"
SPEC = get_task(TASK)
FEATURE = "object_yaw_to_destination"


def _quaternion(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def _snap(box_yaw: float, destination_yaw: float, placed: bool) -> Snapshot:
    """The box at the destination: let go and at rest on the table (placed) or held above it."""
    destination = np.array([0.45, 0.25, scene.BOX_REST_Z])
    box = destination + ([0.01, 0.0, 0.0] if placed else [0.0, 0.0, 0.05])
    z = np.zeros(3)
    return Snapshot(touch=not placed, ee_position=box + [0, 0, 0.1], ee_rotation=R_DOWN, finger_angle=0.7,
                    object_position=box, object_velocity=z, destination=destination, reach_target_position=z,
                    reach_target_rotation=R_DOWN, object_quaternion=_quaternion(box_yaw),
                    destination_quaternion=_quaternion(destination_yaw))


def test_placing_yawed_counts_a_placement_only_turned_to_the_destination():
    task = make_task(TASK)
    task.begin(_snap(0.0, 0.5, placed=False))
    misoriented = task.step(_snap(0.0, 0.5, placed=True))
    assert misoriented.terminated and not misoriented.success and misoriented.reward == 0.0
    assert misoriented.info["failure"] == "misoriented placement"
    task.begin(_snap(0.0, 0.5, placed=False))
    aligned = task.step(_snap(0.5 - 0.9 * ALIGN_TOLERANCE, 0.5, placed=True))
    assert aligned.terminated and aligned.success and aligned.reward > 100
    # a quarter turn fits the same destination
    task.begin(_snap(0.0, 0.5, placed=False))
    assert task.step(_snap(0.5 - math.pi / 2, 0.5, placed=True)).success
    # placing's rule is unchanged underneath: the unturned placement succeeds as on placing
    placing = make_task("placing")
    placing.begin(_snap(0.0, 0.5, placed=False))
    assert placing.step(_snap(0.0, 0.5, placed=True)).success


def test_placing_yawed_dense_alignment_term_is_small_and_pays_more_for_a_better_turned_box():
    task = make_task(TASK)
    rewards = []
    for box in (0.0, 0.3, 0.5):
        task.begin(_snap(box, 0.5, placed=False))
        outcome = task.step(_snap(box, 0.5, placed=False))
        assert not outcome.terminated
        rewards.append(outcome.reward)
    assert 0.0 < rewards[0] < rewards[1] < rewards[2] == pytest.approx(ALIGN_WEIGHT)
    # below the per-step cost of the success bonus, and over a whole episode well below the bonus
    assert ALIGN_WEIGHT < task.step_cost and ALIGN_WEIGHT * task.max_steps <= 0.1 * task.success_bonus


def test_placing_yawed_samples_placing_starts_and_a_destination_yaw_within_45_degrees():
    placing, yawed = make_task("placing"), make_task(TASK)
    yaws = []
    for seed in range(50):
        a, b = placing.sample_start(np.random.default_rng(seed)), yawed.sample_start(np.random.default_rng(seed))
        for field in ("destination", "box_position", "ee_position", "ee_rotation", "held_offset"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))  # placing's draws come first
        assert a.destination_yaw == 0.0 and b.box_yaw == 0.0
        yaws.append(b.destination_yaw)
    assert max(np.abs(yaws)) <= MAX_YAW and min(yaws) < -0.5 and max(yaws) > 0.5


def test_object_yaw_to_destination_by_hand():
    snap = _snap(0.3, -0.2, placed=False)
    assert box_yaw_to_destination(snap) == pytest.approx(0.5)
    np.testing.assert_allclose(snap.feature(FEATURE), [math.cos(2.0), math.sin(2.0)], atol=1e-12)
    # 1.2 rad apart is 1.2 - pi/2 from the nearest quarter turn
    snap = _snap(0.6, -0.6, placed=False)
    assert box_yaw_to_destination(snap) == pytest.approx(1.2 - math.pi / 2)
    np.testing.assert_allclose(snap.feature(FEATURE), [math.cos(4.8), math.sin(4.8)], atol=1e-12)
    assert box_yaw_to_destination(_snap(0.6, 0.6 - math.pi / 2, placed=False)) == pytest.approx(0.0, abs=1e-12)
    # where picking_yawed adds its own: after placing's features bar the reaching target
    assert SPEC.features == get_task("placing").features[:-2] + (FEATURE,) + get_task("placing").features[-2:]


def _sievers(system):
    from pydrake.systems.framework import Diagram

    from hpc_drake.systems.blocks import StateSiever

    if isinstance(system, StateSiever):
        return [system]
    if isinstance(system, Diagram):
        return [s for sub in system.GetSystems() for s in _sievers(sub)]
    return []


def test_placing_yawed_env_observes_the_yaw_to_the_destination_and_turns_the_marker():
    from gymnasium.utils.env_checker import check_env
    from gymnasium.utils.seeding import np_random

    env = gym.make("hpc_drake/PlacingYawed-v0", mode="meta", primitives="scripted", deterministic=True)
    try:
        base = env.unwrapped
        check_env(base, skip_render_check=True)
        seed = 300000
        obs, _ = env.reset(seed=seed)
        snap = base.snapshot()
        d = box_yaw_to_destination(snap)
        np.testing.assert_allclose(obs[base.feature_slices[FEATURE]], [math.cos(4 * d), math.sin(4 * d)], atol=1e-12)
        # the marker is turned to the start's yaw (the first start of this seed is reachable)
        wc = base.station.workcell
        pose = wc.plant.EvalBodyPoseInWorld(base.station.plant_context(base.context), wc.destination_body)
        R = pose.rotation().matrix()
        expected = make_task(TASK).sample_start(np_random(seed)[0]).destination_yaw
        assert 0.1 < abs(expected) <= MAX_YAW
        assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(expected, abs=1e-12)
        np.testing.assert_allclose(R[2], [0, 0, 1], atol=1e-12)  # about the vertical only
        assert box_yaw(snap.destination_quaternion) == pytest.approx(expected, abs=1e-12)
        # the controller's sievers hand reaching and releasing their own features, without it
        sievers = _sievers(base.diagram)
        assert {s.features_out for s in sievers} == {get_task(c).features for c in SPEC.children}
        assert all(FEATURE in s.features_in and FEATURE not in s.features_out for s in sievers)
    finally:
        env.close()


# Placing-v0's first observation at seed 200000, flat mode, recorded before the destination had
# a yaw (commit 513b19c)
PLACING_RESET_200000 = [
    1.0, 0.646300797792718, 0.09005560335846301, 0.09578999600381992, 0.9976868833258309, 0.061948227801323155,
    0.027987495634041938, 0.06249230425036167, -0.9978645420007094, -0.0190017822110131, 0.624760047135553,
    0.6511116180446389, 0.09355332359989883, 0.05479049820069928, 0.44478701256515285, 0.26557343932103644, 0.05,
    0.4409181159972341, 0.2631628910851621, 0.16117715088542436, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0]


def test_placing_episodes_are_unchanged_by_the_destination_yaw():
    env = gym.make("hpc_drake/Placing-v0", mode="flat")
    try:
        obs, _ = env.reset(seed=200000)
        base = env.unwrapped
        snap = base.snapshot()
        np.testing.assert_array_equal(snap.destination_quaternion, [1.0, 0.0, 0.0, 0.0])
        np.testing.assert_allclose(obs, PLACING_RESET_200000, rtol=0, atol=1e-12)
    finally:
        env.close()
