"""WalkerEnv: walk, run or jog at a target speed, a Gymnasium env over one Drake Diagram.

    flat:  action in [-1, 1]^6 --------------------------------------------> action_to_torque -> plant
    meta:  weights (2) -> jog controller (walk + run primitives, composer, squash) -^
    plant state -> walker_observation (a selection, then the velocity clip) -> observation (17)

One env step = 8 ms (Walker2d-v5's 2 ms x frame_skip 4) = plant steps of
hpc_drake.walker.model.DEFAULT_TIME_STEP. The action is Walker2d-v5's (each motor's ctrl in
[-1, 1], the file's motor order); torque = gear x action. Observation: Walker2d-v5's default,
qpos without rootx, then qvel clipped to +-10, in the file's joint order (rootz, rooty, thigh,
leg, foot, thigh_left, leg_left, foot_left; then the nine velocities). Reward, termination and
constants: hpc_drake.walker.tasks. `info` carries x_velocity (the reward's), x_position, z and
angle (the torso's, the healthy check's), target_velocity and the reward terms; in meta mode
also weights (normalised), action (the squashed action applied), action_mean, action_std.

The kwargs' checks, the Diagram's assembly, reset and step are the humanoid's
(hpc_drake.humanoid.env_base.LocomotionEnv), and so is the meta mode. Reset (Walker2d-v5's):
qpos = the file's pose + U(-5e-3, 5e-3), qvel = U(-5e-3, 5e-3), drawn in that order from the
env's np_random; no joint leaves its range at that noise (clamped if one did).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Saturation

from hpc_drake.humanoid.camera import TrackingCamera
from hpc_drake.humanoid.env_base import LocomotionEnv
from hpc_drake.walker import tasks
from hpc_drake.walker.model import DEFAULT_TIME_STEP, JOINT_NAMES, add_walker2d

OBSERVATION_NAMES = tuple(f"{j}_position" for j in JOINT_NAMES[1:]) + tuple(f"{j}_velocity" for j in JOINT_NAMES)
OBSERVATION_DIM = len(OBSERVATION_NAMES)  # 17
Z_INDEX, ANGLE_INDEX = 0, 1  # rootz and rooty in the observation
PLACEHOLDER_SEEDS = {tasks.WALK: 1, tasks.RUN: 2}


def walker_observation(walker):
    """Walker2d-v5's observation of the plant state: a selection, then the velocities clipped
    (in C++, no Python)."""
    nq, nv = walker.plant.num_positions(), walker.plant.num_velocities()
    rows = [*walker.position_indices[1:], *(nq + walker.velocity_indices)]
    selection = np.zeros((OBSERVATION_DIM, nq + nv))
    selection[np.arange(OBSERVATION_DIM), rows] = 1.0
    n_positions = len(JOINT_NAMES) - 1
    limit = np.concatenate([np.full(n_positions, np.inf), np.full(len(JOINT_NAMES), tasks.VELOCITY_CLIP)])
    builder = DiagramBuilder()
    select = builder.AddNamedSystem("select", MatrixGain(selection))
    clip = builder.AddNamedSystem("clip_velocities", Saturation(-limit, limit))
    builder.Connect(select.get_output_port(), clip.get_input_port())
    builder.ExportInput(select.get_input_port(), "state")
    builder.ExportOutput(clip.get_output_port(), "observation")
    diagram = builder.Build()
    diagram.set_name("walker_observation")
    return diagram


class WalkerEnv(LocomotionEnv):
    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1.0 / tasks.POLICY_PERIOD))}
    _tasks = tasks
    _default_time_step = DEFAULT_TIME_STEP
    observation_names = OBSERVATION_NAMES
    _observation_dim = OBSERVATION_DIM
    _placeholder_seeds = PLACEHOLDER_SEEDS
    _tracking_camera = TrackingCamera(distance=3.0, eye_height=1.6, target_height=0.8)

    # ---- LocomotionEnv's hooks ------------------------------------------------------------------
    def _add_model(self, builder, time_step, contact_approximation):
        self.walker = add_walker2d(builder, time_step, contact_approximation)
        return self.walker

    def _observation_system(self):
        return walker_observation(self.walker)

    def _init_default_state(self) -> None:
        # the file's initial pose (rootz at its ref 1.25, all else 0) is the plant's default
        plant, walker = self.walker.plant, self.walker
        self._qpos0, _ = walker.mujoco_state(self._plant_context)
        self._lower = plant.GetPositionLowerLimits()[walker.position_indices]
        self._upper = plant.GetPositionUpperLimits()[walker.position_indices]

    def _draw_reset_state(self) -> None:
        c, n = tasks.RESET_NOISE_SCALE, len(JOINT_NAMES)
        qpos = self._qpos0 + self.np_random.uniform(-c, c, n)
        qvel = self.np_random.uniform(-c, c, n)
        self.walker.set_mujoco_state(self._plant_context, np.clip(qpos, self._lower, self._upper), qvel)

    def _x_position(self) -> float:
        """rootx (Walker2d-v5's)."""
        return float(self.walker.plant.GetPositions(self._plant_context)[self.walker.position_indices[0]])

    def _step_reward(self, x_velocity, x_position, applied, info: dict) -> tuple[float, bool]:
        z, angle = float(self._obs[Z_INDEX]), float(self._obs[ANGLE_INDEX])
        terms = tasks.step_reward(x_velocity, self.task_spec.target_velocity, applied, z, angle)
        info.update(x_velocity=x_velocity, x_position=x_position, z=z, angle=angle,
                    target_velocity=self.task_spec.target_velocity, reward_forward=terms.forward,
                    reward_survive=terms.healthy, reward_ctrl=-terms.ctrl_cost)
        return terms.reward, terms.terminated
