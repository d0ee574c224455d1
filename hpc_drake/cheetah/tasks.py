"""The half-cheetah's tasks: walk, run and jog at a target forward speed. The one home of their
constants (targets, reward weights, reset noise, time limit); docs/humanoid.md quotes them.

Reward of one 50 ms env step, after Gymnasium's HalfCheetah-v5 (same weights):

    reward = FORWARD_REWARD_WEIGHT * (v* - |v - v*|)     forward-velocity tracking
           - CTRL_COST_WEIGHT * sum(action^2)             action = ctrl in [-1, 1]^6

v is the torso's forward velocity over the step (rootx's displacement / 50 ms, as
HalfCheetah-v5 computes it), v* the task's target. Below the target the tracking term is
HalfCheetah-v5's forward reward (1 x v), the signal SAC learns running from; above it it falls
at the same rate, so the target is the best speed. No termination (HalfCheetah never
terminates: it cannot fall over in a way that ends the task); truncated after
MAX_EPISODE_STEPS (HalfCheetah-v5's 1000 steps, 50 s).

Targets: walk and run where SAC gets quickly on HalfCheetah (1 m/s within a few thousand
steps; 4 m/s, a return of about 4000 per 1000 steps on HalfCheetah-v5, within about 1e5 in
common SAC benchmarks), jog between them. The probe of docs/humanoid.md measured what it takes
here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hpc_drake.humanoid.tasks import HumanoidTaskSpec as VelocityTaskSpec  # the same fields
from hpc_drake.humanoid.tasks import velocity_task_spec, velocity_tracking  # the same lookup, check and term

WALK_TARGET_VELOCITY = 1.0  # m/s
RUN_TARGET_VELOCITY = 4.0  # m/s
JOG_TARGET_VELOCITY = 2.5  # m/s, between walk and run: the paper's failure case composes those two

FORWARD_REWARD_WEIGHT = 1.0  # HalfCheetah-v5 forward_reward_weight
CTRL_COST_WEIGHT = 0.1  # HalfCheetah-v5 ctrl_cost_weight
RESET_NOISE_SCALE = 0.1  # HalfCheetah-v5: qpos + U(-0.1, 0.1), qvel + 0.1 N(0, 1)
POLICY_PERIOD = 0.05  # s, one env step: HalfCheetah-v5's 10 ms timestep x frame_skip 5
MAX_EPISODE_STEPS = 1000  # HalfCheetah-v5's time limit (50 s)

WALK, RUN, JOG = "cheetah_walk", "cheetah_run", "cheetah_jog"
TARGET_VELOCITIES = {WALK: WALK_TARGET_VELOCITY, RUN: RUN_TARGET_VELOCITY, JOG: JOG_TARGET_VELOCITY}
CHILDREN = {WALK: (), RUN: (), JOG: (WALK, RUN)}
TASKS = tuple(TARGET_VELOCITIES)


def task_spec(name: str, action_names, target_velocity: float | None = None) -> VelocityTaskSpec:
    return velocity_task_spec("half-cheetah", TARGET_VELOCITIES, CHILDREN, name, action_names, target_velocity)


@dataclass(frozen=True)
class StepReward:
    reward: float
    forward: float
    ctrl_cost: float


def step_reward(x_velocity: float, target_velocity: float, action: np.ndarray) -> StepReward:
    """The reward terms of one env step (module doc); action in [-1, 1]^6."""
    forward = velocity_tracking(x_velocity, target_velocity, FORWARD_REWARD_WEIGHT)
    action = np.asarray(action, dtype=float)
    ctrl_cost = CTRL_COST_WEIGHT * float(action @ action)
    return StepReward(forward - ctrl_cost, forward, ctrl_cost)
