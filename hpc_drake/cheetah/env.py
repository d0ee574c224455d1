"""CheetahEnv: walk, run or jog at a target speed, a Gymnasium env over one Drake Diagram.

    flat:  action in [-1, 1]^6 --------------------------------------------> action_to_torque -> plant
    meta:  weights (2) -> jog controller (walk + run primitives, composer, squash) -^
    plant state -> cheetah_observation (a selection gain) -> observation (17, HalfCheetah-v5's)

One env step = 50 ms (HalfCheetah-v5's 10 ms x frame_skip 5) = plant steps of
hpc_drake.cheetah.model.DEFAULT_TIME_STEP. The action is HalfCheetah-v5's (each motor's ctrl
in [-1, 1], the file's motor order); torque = gear x action. Observation: HalfCheetah-v5's
default, qpos without rootx then qvel, in the file's joint order (rootz, rooty, bthigh, bshin,
bfoot, fthigh, fshin, ffoot; then the nine velocities). Reward and constants:
hpc_drake.cheetah.tasks. `info` carries x_velocity (the reward's), x_position, target_velocity,
reward_forward, reward_ctrl; in meta mode also weights (normalised), action (the squashed
action applied), action_mean, action_std.

The kwargs' checks, the Diagram's assembly, reset and step are the humanoid's
(hpc_drake.humanoid.env_base.LocomotionEnv), and so is the meta mode: the same controller
Diagram (humanoid.controller.build_composed_controller), primitive sources
(humanoid.primitives) and per-step noise. Reset (HalfCheetah-v5's): qpos = U(-0.1, 0.1) and qvel = 0.1 N(0, 1) about the
file's initial pose, drawn in that order from the env's np_random (so a seed gives
HalfCheetah-v5's initial state); no joint leaves its range at that noise.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.primitives import MatrixGain

from hpc_drake.cheetah import tasks
from hpc_drake.cheetah.model import DEFAULT_TIME_STEP, JOINT_NAMES, add_half_cheetah
from hpc_drake.humanoid.camera import TrackingCamera
from hpc_drake.humanoid.env_base import MODES, LocomotionEnv  # noqa: F401  (MODES: kept as cheetah.env.MODES)

OBSERVATION_NAMES = tuple(f"{j}_position" for j in JOINT_NAMES[1:]) + tuple(f"{j}_velocity" for j in JOINT_NAMES)
OBSERVATION_DIM = len(OBSERVATION_NAMES)  # 17
PLACEHOLDER_SEEDS = {tasks.WALK: 1, tasks.RUN: 2}


class CheetahEnv(LocomotionEnv):
    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1.0 / tasks.POLICY_PERIOD))}
    _tasks = tasks
    _default_time_step = DEFAULT_TIME_STEP
    observation_names = OBSERVATION_NAMES
    _observation_dim = OBSERVATION_DIM
    _placeholder_seeds = PLACEHOLDER_SEEDS
    _tracking_camera = TrackingCamera(distance=2.5, eye_height=1.0, target_height=0.35)

    # ---- LocomotionEnv's hooks ------------------------------------------------------------------
    def _add_model(self, builder, time_step, contact_approximation):
        self.cheetah = add_half_cheetah(builder, time_step, contact_approximation)
        return self.cheetah

    def _observation_system(self):
        """HalfCheetah-v5's observation as a selection of the plant state (in C++, no Python)."""
        cheetah = self.cheetah
        nq, nv = cheetah.plant.num_positions(), cheetah.plant.num_velocities()
        rows = [*cheetah.position_indices[1:], *(nq + cheetah.velocity_indices)]
        selection = np.zeros((OBSERVATION_DIM, nq + nv))
        selection[np.arange(OBSERVATION_DIM), rows] = 1.0
        observation = MatrixGain(selection)
        observation.set_name("cheetah_observation")
        return observation

    def _init_default_state(self) -> None:
        # the file's initial pose (all zeros) is the plant's default: only the limits to read
        plant = self.cheetah.plant
        self._lower = plant.GetPositionLowerLimits()[self.cheetah.position_indices]
        self._upper = plant.GetPositionUpperLimits()[self.cheetah.position_indices]

    def _draw_reset_state(self) -> None:
        c, n = tasks.RESET_NOISE_SCALE, len(JOINT_NAMES)
        qpos = self.np_random.uniform(-c, c, n)  # the file's initial qpos is all zeros
        qvel = c * self.np_random.standard_normal(n)
        self.cheetah.set_mujoco_state(self._plant_context, np.clip(qpos, self._lower, self._upper), qvel)

    def _x_position(self) -> float:
        """rootx (HalfCheetah-v5's)."""
        return float(self.cheetah.plant.GetPositions(self._plant_context)[self.cheetah.position_indices[0]])

    def _step_reward(self, x_velocity, x_position, applied, info: dict) -> tuple[float, bool]:
        terms = tasks.step_reward(x_velocity, self.task_spec.target_velocity, applied)
        info.update(x_velocity=x_velocity, x_position=x_position, target_velocity=self.task_spec.target_velocity,
                    reward_forward=terms.forward, reward_ctrl=-terms.ctrl_cost)
        return terms.reward, False  # never terminated: truncated at max_episode_steps
