"""The walker's tasks: walk, run and jog at a target forward speed. The one home of their
constants (targets, reward weights, healthy range, reset noise, time limit); docs/humanoid.md
quotes them.

Reward of one 8 ms env step, after Gymnasium's Walker2d-v5 (same weights):

    reward = FORWARD_REWARD_WEIGHT * (v* - |v - v*|)     forward-velocity tracking
           + HEALTHY_REWARD  (while healthy)
           - CTRL_COST_WEIGHT * sum(action^2)             action = ctrl in [-1, 1]^6

v is the torso's forward velocity over the step (rootx's displacement / 8 ms, as Walker2d-v5
computes it), v* the task's target; below the target the tracking term is Walker2d-v5's
forward reward (1 x v), above it it falls at the same rate. Healthy (Walker2d-v5's): the torso
height (rootz) inside HEALTHY_Z_RANGE and its pitch (rooty) inside HEALTHY_ANGLE_RANGE; the
episode terminates when it is not, and is truncated after MAX_EPISODE_STEPS (8 s). Unlike the
half-cheetah, the walker can fall: a blend of two gaits that loses its balance ends the episode.

Targets: a walk at 1 m/s and a run at 2.5 m/s (a 1000-step return of 3500 here; SAC passes
3000 on Walker2d-v5 within about 3-5e5 steps in common benchmarks, and 3 m/s, a return of 4000,
takes about 1e6), the jog between them; the jog's may be moved to what the trained primitives
reach before its meta-policies train.
"""

from __future__ import annotations

import numpy as np

from hpc_drake.humanoid.tasks import HumanoidTaskSpec as VelocityTaskSpec  # the same fields
from hpc_drake.humanoid.tasks import StepReward, velocity_task_spec, velocity_tracking  # the same terms, lookup, check

WALK_TARGET_VELOCITY = 1.0  # m/s
RUN_TARGET_VELOCITY = 2.5  # m/s
JOG_TARGET_VELOCITY = 1.75  # m/s, between walk and run: the paper's failure case composes those two

FORWARD_REWARD_WEIGHT = 1.0  # Walker2d-v5 forward_reward_weight
HEALTHY_REWARD = 1.0  # Walker2d-v5 healthy_reward
CTRL_COST_WEIGHT = 1e-3  # Walker2d-v5 ctrl_cost_weight
HEALTHY_Z_RANGE = (0.8, 2.0)  # m, torso height (Walker2d-v5 healthy_z_range)
HEALTHY_ANGLE_RANGE = (-1.0, 1.0)  # rad, torso pitch (Walker2d-v5 healthy_angle_range)
RESET_NOISE_SCALE = 5e-3  # Walker2d-v5: uniform noise of this half-width on qpos and qvel
VELOCITY_CLIP = 10.0  # Walker2d-v5 clips the observed velocities to +-10
POLICY_PERIOD = 0.008  # s, one env step: Walker2d-v5's 2 ms timestep x frame_skip 4
MAX_EPISODE_STEPS = 1000  # Walker2d-v5's time limit (8 s)

WALK, RUN, JOG = "walker_walk", "walker_run", "walker_jog"
TARGET_VELOCITIES = {WALK: WALK_TARGET_VELOCITY, RUN: RUN_TARGET_VELOCITY, JOG: JOG_TARGET_VELOCITY}
CHILDREN = {WALK: (), RUN: (), JOG: (WALK, RUN)}
TASKS = tuple(TARGET_VELOCITIES)


def task_spec(name: str, action_names, target_velocity: float | None = None) -> VelocityTaskSpec:
    return velocity_task_spec("walker", TARGET_VELOCITIES, CHILDREN, name, action_names, target_velocity)


def is_healthy(torso_z: float, torso_angle: float) -> bool:
    (z_low, z_high), (a_low, a_high) = HEALTHY_Z_RANGE, HEALTHY_ANGLE_RANGE
    return z_low < torso_z < z_high and a_low < torso_angle < a_high


def step_reward(x_velocity: float, target_velocity: float, action: np.ndarray, torso_z: float,
                torso_angle: float) -> StepReward:
    """The reward terms of one env step (module doc); action in [-1, 1]^6."""
    forward = velocity_tracking(x_velocity, target_velocity, FORWARD_REWARD_WEIGHT)
    healthy = is_healthy(torso_z, torso_angle)
    action = np.asarray(action, dtype=float)
    ctrl_cost = CTRL_COST_WEIGHT * float(action @ action)
    survive = HEALTHY_REWARD if healthy else 0.0
    return StepReward(forward + survive - ctrl_cost, forward, survive, ctrl_cost, not healthy)
