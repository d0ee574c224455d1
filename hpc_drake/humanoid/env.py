"""HumanoidEnv: walk, run or jog at a target speed, a Gymnasium env over one Drake Diagram.

    flat:  action in [-1, 1]^17 --------------------------------------------> action_to_torque -> plant
    meta:  weights (2) -> jog controller (walk + run primitives, composer, squash) -^
    plant state, body poses and velocities, contact results, net actuation
        -> humanoid_observation -> observation (348, Humanoid-v5's; 45 with its four blocks off)

One env step = 15 ms (Humanoid-v5's 3 ms x frame_skip 5) = 3 plant steps of 5 ms
(hpc_drake.humanoid.model.DEFAULT_TIME_STEP). The action is the fraction of each motor's
ctrlrange (Humanoid-v5's action / 0.4), in the file's motor order; torque = gear x 0.4 x action.
Reward, termination and constants: hpc_drake.humanoid.tasks. `info` carries x_velocity (the
centre of mass's, the reward's), x_position, target_velocity and the reward terms; in meta
mode also weights (normalised), action (the squashed action applied), action_mean, action_std.

The observation (hpc_drake.humanoid.observation) is Humanoid-v5's, with its four flags:
include_cinert_in_observation, include_cvel_in_observation, include_qfrc_actuator_in_observation
and include_cfrc_ext_in_observation (bools, default True as in Humanoid-v5; all False: qpos
without x, y and qvel, 45 numbers). Primitives composed in meta mode must observe the same.

Reset (Humanoid-v5's): the file's initial pose with the joints clamped into their limits
(hpc_drake.humanoid.model.initial_positions), plus uniform noise of half-width 0.01 on every
position (quaternion renormalised, joints clamped again) and velocity, in MuJoCo's
coordinates. The Diagram is built once; reset copies a stored default context. The kwargs'
checks, the Diagram's assembly, reset and step are LocomotionEnv's (hpc_drake.humanoid.env_base),
which the half-cheetah's env shares.
"""

from __future__ import annotations

import numpy as np

from hpc_drake.humanoid import tasks
from hpc_drake.humanoid.camera import TrackingCamera
from hpc_drake.humanoid.env_base import MODES, LocomotionEnv  # noqa: F401  (MODES: kept as humanoid.env.MODES)
from hpc_drake.humanoid.model import DEFAULT_TIME_STEP, add_humanoid, initial_positions
from hpc_drake.humanoid.observation import (ALL_BLOCKS, INCLUDE_FLAGS, HumanoidObservation, drake_to_mujoco,
                                            mujoco_to_drake, observation_size, observation_slices)
from hpc_drake.humanoid.primitives import PLACEHOLDER_SEEDS


class HumanoidEnv(LocomotionEnv):
    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1.0 / tasks.POLICY_PERIOD))}
    _tasks = tasks
    _default_time_step = DEFAULT_TIME_STEP
    _placeholder_seeds = PLACEHOLDER_SEEDS
    _tracking_camera = TrackingCamera(distance=3.5, eye_height=1.8, target_height=0.9)

    def __init__(self, task: str, *args, include_cinert_in_observation: bool = True,
                 include_cvel_in_observation: bool = True, include_qfrc_actuator_in_observation: bool = True,
                 include_cfrc_ext_in_observation: bool = True, **kwargs):
        # args, kwargs: LocomotionEnv's (mode, primitives, ...); the flags are keywords only
        flags = (include_cinert_in_observation, include_cvel_in_observation, include_qfrc_actuator_in_observation,
                 include_cfrc_ext_in_observation)
        for name, value in zip(INCLUDE_FLAGS, flags):
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {value!r}")
        self.observation_blocks = tuple(block for block, on in zip(ALL_BLOCKS, flags) if on)
        self._observation_dim = observation_size(self.observation_blocks)
        super().__init__(task, *args, **kwargs)

    @property
    def observation_slices(self) -> dict[str, slice]:
        """Where each of Humanoid-v5's observation blocks lies (humanoid.observation)."""
        return observation_slices(self.observation_blocks)

    # ---- LocomotionEnv's hooks ------------------------------------------------------------------
    def _add_model(self, builder, time_step, contact_approximation):
        self.humanoid = add_humanoid(builder, time_step, contact_approximation)
        return self.humanoid

    def _observation_system(self):
        return HumanoidObservation(self.humanoid, self.observation_blocks)

    def _connect_observation(self, builder, observation) -> None:
        observation.connect(builder, self.humanoid)

    def _init_default_state(self) -> None:
        plant = self.humanoid.plant
        self._q0 = initial_positions(self.humanoid)
        plant.SetPositions(self._plant_context, self.humanoid.model, self._q0)
        self._lower = plant.GetPositionLowerLimits()
        self._upper = plant.GetPositionUpperLimits()

    def _draw_reset_state(self) -> None:
        plant = self.humanoid.plant
        qpos, qvel = drake_to_mujoco(np.concatenate([self._q0, np.zeros(plant.num_velocities())]))
        c = tasks.RESET_NOISE_SCALE
        qpos = qpos + self.np_random.uniform(-c, c, qpos.shape)
        qvel = qvel + self.np_random.uniform(-c, c, qvel.shape)
        q, v = mujoco_to_drake(qpos, qvel)
        plant.SetPositions(self._plant_context, np.clip(q, self._lower, self._upper))
        plant.SetVelocities(self._plant_context, v)

    def _x_position(self):
        """The centre of mass's x (Humanoid-v5's)."""
        return self._com_position()[0]

    def _camera_point(self):
        """The centre of mass's x and y (the humanoid can turn off the x axis)."""
        return self._com_position()[:2]

    def _step_reward(self, x_velocity, x_position, applied, info: dict) -> tuple[float, bool]:
        torso_z = float(self._obs[0])
        terms = tasks.step_reward(x_velocity, self.task_spec.target_velocity, applied, torso_z)
        info.update(x_velocity=x_velocity, x_position=x_position, z=torso_z,
                    target_velocity=self.task_spec.target_velocity, reward_forward=terms.forward,
                    reward_survive=terms.healthy, reward_ctrl=-terms.ctrl_cost)
        return terms.reward, terms.terminated

    # ---- helpers --------------------------------------------------------------------------------------
    def _com_position(self) -> np.ndarray:
        return self.humanoid.plant.CalcCenterOfMassPositionInWorld(self._plant_context, [self.humanoid.model])
