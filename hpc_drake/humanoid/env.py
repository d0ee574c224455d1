"""HumanoidEnv: walk, run or jog at a target speed, a Gymnasium env over one Drake Diagram.

    flat:  action in [-1, 1]^17 --------------------------------------------> action_to_torque -> plant
    meta:  weights (2) -> jog controller (walk + run primitives, composer, squash) -^
    plant state -> humanoid_observation -> observation (45, Humanoid-v5's layout)

One env step = 15 ms (Humanoid-v5's 3 ms x frame_skip 5) = 3 plant steps of 5 ms
(hpc_drake.humanoid.model.DEFAULT_TIME_STEP). The action is the fraction of each motor's
ctrlrange (Humanoid-v5's action / 0.4), in the file's motor order; torque = gear x 0.4 x action.
Reward, termination and constants: hpc_drake.humanoid.tasks. `info` carries x_velocity (the
centre of mass's, the reward's), x_position, target_velocity and the reward terms; in meta
mode also weights (normalised), action (the squashed action applied), action_mean, action_std.

Reset (Humanoid-v5's): the file's initial pose with the joints clamped into their limits
(hpc_drake.humanoid.model.initial_positions), plus uniform noise of half-width 0.01 on every
position (quaternion renormalised, joints clamped again) and velocity, in MuJoCo's
coordinates. The Diagram is built once; reset copies a stored default context.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from hpc_drake.composition import RULES
from hpc_drake.humanoid import tasks
from hpc_drake.humanoid.controller import build_humanoid_controller, advance_one_step, apply_step_action
from hpc_drake.humanoid.model import (DEFAULT_CONTACT_APPROXIMATION, DEFAULT_TIME_STEP, add_humanoid,
                                      drake_warnings_collected, initial_positions)
from hpc_drake.humanoid.observation import (OBSERVATION_DIM, HumanoidObservation, drake_to_mujoco, mujoco_to_drake,
                                            observation_slices)
from hpc_drake.humanoid.primitives import resolve_primitives

MODES = ("flat", "meta")


class HumanoidEnv(gym.Env):
    metadata = {"render_modes": [], "render_fps": int(round(1.0 / tasks.POLICY_PERIOD))}

    def __init__(self, task: str, mode: str = "flat", primitives=None, composition: str = "hpc",
                 deterministic: bool = False, target_velocity: float | None = None,
                 max_episode_steps: int | None = None, time_step: float = DEFAULT_TIME_STEP,
                 contact_approximation: str = DEFAULT_CONTACT_APPROXIMATION, render_mode: str | None = None):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if composition not in RULES:
            raise ValueError(f"composition must be one of {RULES}, got {composition!r}")
        if render_mode is not None:
            raise ValueError(f"the humanoid envs do not render yet: render_mode must be None, got {render_mode!r}")
        if not (time_step > 0 and abs(tasks.POLICY_PERIOD / time_step - round(tasks.POLICY_PERIOD / time_step)) < 1e-9):
            raise ValueError(f"time_step must divide the {tasks.POLICY_PERIOD * 1e3:g} ms policy step, got {time_step!r}")
        self.mode, self.composition, self.deterministic = mode, composition, bool(deterministic)
        self.render_mode = None
        self.max_episode_steps = int(max_episode_steps or tasks.MAX_EPISODE_STEPS)
        self._build(time_step, contact_approximation)
        self.task_spec = tasks.task_spec(task, self.humanoid.actuator_names, target_velocity)
        if mode == "meta":
            if not self.task_spec.is_compound:
                raise ValueError(f"mode='meta' needs a compound task ({tasks.JOG}); {task!r} is a primitive: "
                                 f"use mode='flat'")
            self._add_controller(primitives)
        elif primitives is not None:
            raise ValueError(f"primitives= is for mode='meta', got mode={mode!r}")
        self._finish_build()
        self.primitive_names = list(self.task_spec.children) if mode == "meta" else None
        self.observation_slices = observation_slices()
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (OBSERVATION_DIM,), np.float64)
        if mode == "flat":
            self.action_space = gym.spaces.Box(-1.0, 1.0, (self.task_spec.action_dim,), np.float32)
        else:
            self.action_space = gym.spaces.Box(0.0, 1.0, (len(self.task_spec.children),), np.float32)
        self._steps, self._noise_seed, self._obs = 0, 0, None

    # ---- construction ---------------------------------------------------------------------------
    def _build(self, time_step, contact_approximation) -> None:
        self._builder = builder = DiagramBuilder()
        self.humanoid = humanoid = add_humanoid(builder, time_step, contact_approximation)
        observation = builder.AddSystem(HumanoidObservation())
        builder.Connect(humanoid.plant.get_state_output_port(humanoid.model), observation.get_input_port())
        builder.ExportOutput(observation.get_output_port(), "observation")
        self.controller = None

    def _add_controller(self, primitives) -> None:
        policies = resolve_primitives(self.task_spec.children, primitives, self.task_spec.action_names)
        self.controller = self._builder.AddSystem(build_humanoid_controller(
            self.task_spec.name, policies, self.composition, self.deterministic))
        self._builder.Connect(self.controller.GetOutputPort("action"), self.humanoid.actuation.get_input_port())
        self._builder.ExportInput(self.controller.GetInputPort("observation"), "controller_observation")
        self._builder.ExportInput(self.controller.GetInputPort("weights"), "weights")

    def _finish_build(self) -> None:
        builder, humanoid = self._builder, self.humanoid
        if self.controller is None:
            builder.ExportInput(humanoid.actuation.get_input_port(), "action")
        self.diagram = builder.Build()
        self.diagram.set_name(f"{self.task_spec.name}_env")
        del self._builder
        with drake_warnings_collected():  # the floor half-space and deformable contact (model.py)
            self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        plant = humanoid.plant
        self._plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self._q0 = initial_positions(humanoid)
        plant.SetPositions(self._plant_context, humanoid.model, self._q0)
        self._default_context = self.context.Clone()
        self._observation_port = self.diagram.GetOutputPort("observation")
        self._inputs = {}
        names = ("action",) if self.controller is None else ("controller_observation", "weights")
        for name in names:
            port = self.diagram.GetInputPort(name)
            self._inputs[name] = port.FixValue(self.context, np.zeros(port.size()))
        self._lower = plant.GetPositionLowerLimits()
        self._upper = plant.GetPositionUpperLimits()
        if self.controller is not None:
            self._action_port = self.controller.GetOutputPort("action")
            self._controller_context = self.controller.GetMyContextFromRoot(self.context)

    # ---- gymnasium API ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.context.SetTimeStateAndParametersFrom(self._default_context)
        plant = self.humanoid.plant
        qpos, qvel = drake_to_mujoco(np.concatenate([self._q0, np.zeros(plant.num_velocities())]))
        c = tasks.RESET_NOISE_SCALE
        qpos = qpos + self.np_random.uniform(-c, c, qpos.shape)
        qvel = qvel + self.np_random.uniform(-c, c, qvel.shape)
        q, v = mujoco_to_drake(qpos, qvel)
        plant.SetPositions(self._plant_context, np.clip(q, self._lower, self._upper))
        plant.SetVelocities(self._plant_context, v)
        if self.controller is not None:
            self._noise_seed = int(self.np_random.integers(2**31 - 1))
        self.simulator.Initialize()
        self._steps = 0
        self._com_x = self._com_position()[0]
        self._obs = self._observation()
        return self._obs.copy(), {"x_position": self._com_x, "target_velocity": self.task_spec.target_velocity}

    def step(self, action):
        action = self._validate_action(action)
        info = {}
        applied = apply_step_action(self, action, info)
        self._steps += 1
        if not advance_one_step(self, info):
            return np.zeros(OBSERVATION_DIM), 0.0, False, True, info
        com_x = self._com_position()[0]
        x_velocity = (com_x - self._com_x) / tasks.POLICY_PERIOD
        self._com_x = com_x
        self._obs = self._observation()
        torso_z = float(self._obs[0])
        terms = tasks.step_reward(x_velocity, self.task_spec.target_velocity, applied, torso_z)
        truncated = not terms.terminated and self._steps >= self.max_episode_steps
        info.update(x_velocity=x_velocity, x_position=com_x, z=torso_z,
                    target_velocity=self.task_spec.target_velocity, reward_forward=terms.forward,
                    reward_survive=terms.healthy, reward_ctrl=-terms.ctrl_cost)
        return self._obs.copy(), terms.reward, terms.terminated, truncated, info

    # ---- helpers --------------------------------------------------------------------------------------
    def _observation(self) -> np.ndarray:
        return np.array(self._observation_port.Eval(self.context), dtype=np.float64)

    def _com_position(self) -> np.ndarray:
        return self.humanoid.plant.CalcCenterOfMassPositionInWorld(self._plant_context, [self.humanoid.model])

    def _set_input(self, name: str, value: np.ndarray) -> None:
        self._inputs[name].GetMutableData().get_mutable_value().SetFromVector(value)

    def _validate_action(self, action) -> np.ndarray:
        action = np.asarray(action, dtype=float)
        what = f"{self.task_spec.name} ({self.mode})"
        if action.shape != self.action_space.shape:
            raise ValueError(f"{what}: action must have shape {self.action_space.shape}, got {action.shape}")
        if not np.all(np.isfinite(action)):
            raise ValueError(f"{what}: action must be finite, got {action}")
        action = np.clip(action, self.action_space.low, self.action_space.high)
        if self.mode == "meta" and not action.sum() > 0:
            # all zeros lie in Box(0, 1): no preference among the primitives, uniform weights
            # (as the arm's envs)
            return np.full(action.shape, 1.0 / action.size)
        return action

    def _next_tick(self) -> float:
        """The next policy tick as k x period (adding the period drifts in floating point)."""
        period = tasks.POLICY_PERIOD
        return (round(self.context.get_time() / period) + 1) * period
