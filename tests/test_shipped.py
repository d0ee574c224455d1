"""Smoke checks of the shipped policies in training/checkpoints/ (not their evaluation)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import hpc_drake  # noqa: F401
from hpc_drake.checkpoints import DEFAULT_CHECKPOINT_ROOT, default_checkpoint_dir, load_policy
from hpc_drake.cheetah import tasks as cheetah_tasks
from hpc_drake.cheetah.registration import CHEETAH_ENV_IDS
from hpc_drake.envs import TASK_ENV_IDS
from hpc_drake.humanoid.registration import HUMANOID_ENV_IDS
from hpc_drake.rl.envutil import ActionMap, policy_fn
from hpc_drake.walker import tasks as walker_tasks
from hpc_drake.walker.registration import WALKER_ENV_IDS
from hpc_drake.tasks.spec import get_task

SHIPPED = [task for task in TASK_ENV_IDS if (default_checkpoint_dir(task) / "policy.json").exists()]
# the locomotion primitives (env id -> task): no success, a target speed instead
LOCOMOTION = {env_id: task for env_id, task in {**CHEETAH_ENV_IDS, **HUMANOID_ENV_IDS, **WALKER_ENV_IDS}.items()
              if (default_checkpoint_dir(task) / "policy.json").exists()}


def test_something_is_shipped_or_nothing_claims_to_be():
    evaluations = list(default_checkpoint_dir("x").parent.glob("*/policy.json"))
    assert len(evaluations) == len(SHIPPED) + len(LOCOMOTION)


def _shipped_speed(task: str) -> float:
    """The mean forward speed the task's shipped evaluation (training/eval/<task>.json) reports."""
    return json.loads((DEFAULT_CHECKPOINT_ROOT.parent / "eval" / f"{task}.json").read_text())["speed"]["mean"]


@pytest.mark.parametrize("env_id", LOCOMOTION)
def test_a_shipped_locomotion_policy_holds_the_speed_its_evaluation_reports(env_id):
    """Over a held-out episode's steps 100-300 (after the start), the mean forward speed is within
    0.2 m/s of what the shipped evaluation reports over whole episodes (walk 1.02, run 3.99, the
    jog meta-policy 2.53 for the half-cheetah), and the episode does not end in a fall."""
    task = LOCOMOTION[env_id]
    module, meta = load_policy(default_checkpoint_dir(task), task=task)
    assert meta["extra"]["env_id"] == env_id
    env = gym.make(env_id, **meta["extra"]["env_kwargs"], max_episode_steps=300)
    assert meta["kind"] == ("meta_policy" if env.unwrapped.task_spec.is_compound else "primitive")
    act = policy_fn(module, meta["kind"], ActionMap(env.action_space, meta["kind"]))
    obs, _ = env.reset(seed=100_000)
    speeds = []
    for _ in range(300):
        obs, _, terminated, _, info = env.step(act(obs))
        assert not terminated, f"{task}: fell after {len(speeds) + 1} steps"
        speeds.append(info["x_velocity"])
    shipped = _shipped_speed(task)
    assert abs(np.mean(speeds[100:]) - shipped) < 0.2, f"{task}: {np.mean(speeds[100:]):.2f} m/s, evaluated {shipped:.2f}"
    env.close()


@pytest.mark.parametrize("walk, run, jog", [("cheetah_walk", "cheetah_run", cheetah_tasks.JOG_TARGET_VELOCITY),
                                            ("walker_walk", "walker_run", walker_tasks.JOG_TARGET_VELOCITY)])
def test_the_jog_target_lies_between_the_shipped_walk_and_run(walk, run, jog):
    """The failure case asks whether walking and running compose into a speed between theirs: the
    jog target must lie between what the shipped primitives reach (not only their targets)."""
    if not all((default_checkpoint_dir(task) / "policy.json").exists() for task in (walk, run)):
        pytest.skip(f"{walk} and {run} are not both shipped")
    assert _shipped_speed(walk) + 0.25 < jog < _shipped_speed(run) - 0.25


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


@pytest.mark.skipif("pick_and_place" not in SHIPPED, reason="no shipped level-3 meta-policy")
def test_the_shipped_three_level_controller_loads_with_no_arguments():
    """build_compound_controller("pick_and_place") = the shipped hierarchy: three levels, every
    level's weights on the simplex."""
    from hpc_drake.systems.compound import build_compound_controller

    controller = build_compound_controller("pick_and_place")
    names = {s.get_name() for s in controller.GetSystems()}
    assert {"picking_controller", "placing_controller", "pick_and_place_meta_policy"} <= names
    spec = get_task("pick_and_place")
    obs = np.zeros(spec.observation_dim)
    for name, sl in spec.feature_slices.items():
        obs[sl] = {"ee_position": [0.45, 0.05, 0.3], "object_position": [0.65, 0.0, 0.03],
                   "destination": [0.4, 0.3, 0.05], "reach_target_position": [0.65, 0.0, 0.15],
                   }.get(name, [1, 0, 0, 0, -1, 0] if name.endswith("orientation") else np.zeros(sl.stop - sl.start))
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(controller)  # the policy-step latch takes the observation at its events
    context = simulator.get_mutable_context()
    controller.GetInputPort("observation").FixValue(context, obs)
    simulator.Initialize()
    simulator.AdvanceTo(0.1)
    for port in ("weights", "picking_weights", "placing_weights"):
        weights = controller.GetOutputPort(port).Eval(context)
        assert weights.shape == (2,) and weights.sum() == pytest.approx(1.0) and (weights >= 0).all()
    # deterministic: the action is the composed Gaussian's mean, squashed
    np.testing.assert_allclose(controller.GetOutputPort("action").Eval(context),
                               np.tanh(controller.GetOutputPort("action_mean").Eval(context)), rtol=1e-12)


LEVEL1_DIRECT = DEFAULT_CHECKPOINT_ROOT.parent / "ablations" / "level1_direct" / "checkpoints" / "pick_and_place_level1"


@pytest.mark.skipif(not (LEVEL1_DIRECT / "policy.json").exists(), reason="no level-1-direct meta-policy")
def test_the_level1_direct_meta_policy_drives_its_controller():
    """The comparison's meta-policy loads over the shipped level-1 skills: three weights on the simplex."""
    from hpc_drake.systems.compound import build_compound_controller

    spec = get_task("pick_and_place_level1")
    _, meta = load_policy(LEVEL1_DIRECT, kind="meta_policy", task=spec.name, feature_names=spec.features,
                          action_names=spec.children)
    assert meta["evaluation"]["episodes"] == 100
    controller = build_compound_controller(spec.name, meta_policy=LEVEL1_DIRECT, policy_period=None)
    context = controller.CreateDefaultContext()
    obs = np.zeros(spec.observation_dim)
    obs[spec.feature_slices["object_position"]] = [0.65, 0.0, 0.03]
    obs[spec.feature_slices["destination"]] = [0.4, 0.3, 0.05]
    obs[spec.feature_slices["ee_position"]] = [0.45, 0.05, 0.35]
    obs[spec.feature_slices["ee_orientation"]] = [1, 0, 0, 0, -1, 0]
    obs[spec.feature_slices["reach_target_orientation"]] = [1, 0, 0, 0, -1, 0]
    controller.GetInputPort("observation").FixValue(context, obs)
    weights = controller.GetOutputPort("weights").Eval(context)
    assert weights.shape == (3,) and weights.sum() == pytest.approx(1.0) and np.all(weights >= 0)
