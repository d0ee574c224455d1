"""The humanoid's tasks: walk, run and jog at a target forward speed. The one home of their
constants (targets, reward weights, healthy range, time limit); docs/humanoid.md quotes them.

Reward of one 15 ms env step, after Gymnasium's Humanoid-v5 (same weights):

    reward = FORWARD_REWARD_WEIGHT * (v* - |v - v*|)       forward-velocity tracking
           + HEALTHY_REWARD  (while the torso height is inside HEALTHY_Z_RANGE)
           - CTRL_COST_WEIGHT * sum(ctrl^2)                 ctrl = CTRL_RANGE * action, in [-0.4, 0.4]

v is the forward (world x) velocity of the whole body's centre of mass over the step (its
displacement / 15 ms, as Humanoid-v5 computes it), v* the task's target. Below the target
the tracking term is exactly Humanoid-v5's forward reward (1.25 v): the signal from which
SAC is known to learn a gait; above it the term falls at the same rate, so the best speed is
the target and overshooting costs as much as lagging. Humanoid-v5's contact cost
(5e-7 x the squared external contact forces) is left out: it needs MuJoCo's cfrc_ext and is
negligible next to the other terms. The episode terminates when the torso height leaves
HEALTHY_Z_RANGE (Humanoid-v5's) and is truncated after MAX_EPISODE_STEPS (15 s).

Targets. The run's, 3 m/s, is a ceiling it is paid up to, not a speed SAC is known to reach
on a humanoid within 1e6 steps. SAC on Humanoid-v5's reward ends 1e6 steps at returns of about
5000-6000 over 1000 steps, i.e. below about 1 m/s (5 of the 5-6 a step is the healthy reward),
and below its target the walk's reward is the run's, so a walk at 1 m/s would learn what the
run learns for most of the run's training. The walk's target, 0.5 m/s, is therefore below where
the run is expected to be by then, so the two diverge early; the jog's is a placeholder between
them, to be set from what the trained primitives reach (issue 15, part 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Targets (m/s; the module doc says why): the walk's and the run's are what the primitives
# train at; the jog's is a placeholder, to be set between the speeds the trained ones reach.
WALK_TARGET_VELOCITY = 0.5
RUN_TARGET_VELOCITY = 3.0
JOG_TARGET_VELOCITY = 1.5  # between walk and run: the paper's failure case composes those two

FORWARD_REWARD_WEIGHT = 1.25  # Humanoid-v5 forward_reward_weight
HEALTHY_REWARD = 5.0  # Humanoid-v5 healthy_reward
CTRL_COST_WEIGHT = 0.1  # Humanoid-v5 ctrl_cost_weight
CTRL_RANGE = 0.4  # humanoid.xml's motor ctrlrange: Humanoid-v5's action is in [-0.4, 0.4]
HEALTHY_Z_RANGE = (1.0, 2.0)  # m, torso height (Humanoid-v5 healthy_z_range)
RESET_NOISE_SCALE = 0.01  # Humanoid-v5: uniform noise of this half-width on qpos and qvel
POLICY_PERIOD = 0.015  # s, one env step: Humanoid-v5's 3 ms timestep x frame_skip 5
MAX_EPISODE_STEPS = 1000  # Humanoid-v5's time limit (15 s)

WALK, RUN, JOG = "humanoid_walk", "humanoid_run", "humanoid_jog"


@dataclass(frozen=True)
class HumanoidTaskSpec:
    """A humanoid task: its name, target speed, action names (the file's motors) and, for a
    compound task, its primitives (children). Has what rl.envutil.describe_env reads."""

    name: str
    target_velocity: float
    action_names: tuple[str, ...]
    children: tuple[str, ...] = ()

    @property
    def is_compound(self) -> bool:
        return bool(self.children)

    @property
    def action_dim(self) -> int:
        return len(self.action_names)


TARGET_VELOCITIES = {WALK: WALK_TARGET_VELOCITY, RUN: RUN_TARGET_VELOCITY, JOG: JOG_TARGET_VELOCITY}
CHILDREN = {WALK: (), RUN: (), JOG: (WALK, RUN)}
TASKS = tuple(TARGET_VELOCITIES)


def task_spec(name: str, action_names, target_velocity: float | None = None) -> HumanoidTaskSpec:
    return velocity_task_spec("humanoid", TARGET_VELOCITIES, CHILDREN, name, action_names, target_velocity)


def velocity_task_spec(model: str, targets: dict[str, float], children: dict[str, tuple[str, ...]], name: str,
                       action_names, target_velocity: float | None = None) -> HumanoidTaskSpec:
    """Task `name` of a model's table (`targets`: task -> target speed, `children`: task ->
    its primitives), its target overridden by `target_velocity`; the half-cheetah's too."""
    if name not in targets:
        raise ValueError(f"unknown {model} task {name!r}; known: {list(targets)}")
    v = targets[name] if target_velocity is None else float(target_velocity)
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"target_velocity must be a positive speed (m/s), got {target_velocity!r}")
    return HumanoidTaskSpec(name, v, tuple(action_names), children[name])


def velocity_tracking(x_velocity: float, target_velocity: float, weight: float) -> float:
    """weight x (v* - |v - v*|): the forward term of every locomotion task here (module doc;
    the half-cheetah's and the walker's too)."""
    return weight * (target_velocity - abs(x_velocity - target_velocity))


def is_healthy(torso_z: float) -> bool:
    low, high = HEALTHY_Z_RANGE
    return low < torso_z < high


@dataclass(frozen=True)
class StepReward:
    """The terms of one step of a task with a healthy range (the humanoid's, the walker's)."""

    reward: float
    forward: float
    healthy: float
    ctrl_cost: float
    terminated: bool


def step_reward(x_velocity: float, target_velocity: float, action: np.ndarray, torso_z: float) -> StepReward:
    """The reward terms of one env step (module doc); action in [-1, 1]^17."""
    forward = velocity_tracking(x_velocity, target_velocity, FORWARD_REWARD_WEIGHT)
    healthy = is_healthy(torso_z)
    ctrl = CTRL_RANGE * np.asarray(action, dtype=float)
    ctrl_cost = CTRL_COST_WEIGHT * float(ctrl @ ctrl)
    survive = HEALTHY_REWARD if healthy else 0.0
    return StepReward(forward + survive - ctrl_cost, forward, survive, ctrl_cost, not healthy)
