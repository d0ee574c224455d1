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

The meta mode is the humanoid's (hpc_drake.humanoid.env): the same controller Diagram
(humanoid.controller.build_composed_controller), primitive sources (humanoid.primitives) and
per-step noise. Reset (HalfCheetah-v5's): qpos = U(-0.1, 0.1) and qvel = 0.1 N(0, 1) about the
file's initial pose, drawn in that order from the env's np_random (so a seed gives
HalfCheetah-v5's initial state); no joint leaves its range at that noise.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from hpc_drake.cheetah import tasks
from hpc_drake.cheetah.model import DEFAULT_TIME_STEP, JOINT_NAMES, add_half_cheetah
from hpc_drake.composition import RULES
from hpc_drake.humanoid.controller import build_composed_controller, advance_one_step, apply_step_action
from hpc_drake.humanoid.model import DEFAULT_CONTACT_APPROXIMATION, drake_warnings_collected
from hpc_drake.humanoid.primitives import resolve_primitives

MODES = ("flat", "meta")
OBSERVATION_NAMES = tuple(f"{j}_position" for j in JOINT_NAMES[1:]) + tuple(f"{j}_velocity" for j in JOINT_NAMES)
OBSERVATION_DIM = len(OBSERVATION_NAMES)  # 17
PLACEHOLDER_SEEDS = {tasks.WALK: 1, tasks.RUN: 2}


class CheetahEnv(gym.Env):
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
            raise ValueError(f"the half-cheetah envs do not render: render_mode must be None, got {render_mode!r}")
        steps = tasks.POLICY_PERIOD / time_step if time_step > 0 else 0.0
        if not (time_step > 0 and abs(steps - round(steps)) < 1e-9):
            raise ValueError(f"time_step must divide the {tasks.POLICY_PERIOD * 1e3:g} ms policy step, got {time_step!r}")
        if max_episode_steps is not None and not (isinstance(max_episode_steps, int) and max_episode_steps > 0):
            raise ValueError(f"max_episode_steps must be a positive integer, got {max_episode_steps!r}")
        self.mode, self.composition, self.deterministic = mode, composition, bool(deterministic)
        self.render_mode = None
        self.max_episode_steps = int(max_episode_steps or tasks.MAX_EPISODE_STEPS)
        builder = DiagramBuilder()
        self.cheetah = cheetah = add_half_cheetah(builder, time_step, contact_approximation)
        self.task_spec = tasks.task_spec(task, cheetah.actuator_names, target_velocity)
        self._add_observation(builder)
        self.controller = None
        if mode == "meta":
            if not self.task_spec.is_compound:
                raise ValueError(f"mode='meta' needs a compound task ({tasks.JOG}); {task!r} is a primitive: "
                                 f"use mode='flat'")
            self._add_controller(builder, primitives)
        elif primitives is not None:
            raise ValueError(f"primitives= is for mode='meta', got mode={mode!r}")
        else:
            builder.ExportInput(cheetah.actuation.get_input_port(), "action")
        self._finish_build(builder)
        self.primitive_names = list(self.task_spec.children) if mode == "meta" else None
        self.observation_names = OBSERVATION_NAMES
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (OBSERVATION_DIM,), np.float64)
        if mode == "flat":
            self.action_space = gym.spaces.Box(-1.0, 1.0, (self.task_spec.action_dim,), np.float32)
        else:
            self.action_space = gym.spaces.Box(0.0, 1.0, (len(self.task_spec.children),), np.float32)
        self._steps, self._noise_seed, self._obs, self._x = 0, 0, None, 0.0

    # ---- construction ---------------------------------------------------------------------------
    def _add_observation(self, builder) -> None:
        """HalfCheetah-v5's observation as a selection of the plant state (in C++, no Python)."""
        cheetah = self.cheetah
        nq, nv = cheetah.plant.num_positions(), cheetah.plant.num_velocities()
        rows = [*cheetah.position_indices[1:], *(nq + cheetah.velocity_indices)]
        selection = np.zeros((OBSERVATION_DIM, nq + nv))
        selection[np.arange(OBSERVATION_DIM), rows] = 1.0
        observation = builder.AddNamedSystem("cheetah_observation", MatrixGain(selection))
        builder.Connect(cheetah.plant.get_state_output_port(cheetah.model), observation.get_input_port())
        builder.ExportOutput(observation.get_output_port(), "observation")

    def _add_controller(self, builder, primitives) -> None:
        spec = self.task_spec
        policies = resolve_primitives(spec.children, primitives, spec.action_names, obs_dim=OBSERVATION_DIM,
                                      placeholder_seeds=PLACEHOLDER_SEEDS)
        self.controller = builder.AddSystem(build_composed_controller(
            spec.name, policies, OBSERVATION_DIM, spec.action_dim, tasks.POLICY_PERIOD, self.composition,
            self.deterministic))
        builder.Connect(self.controller.GetOutputPort("action"), self.cheetah.actuation.get_input_port())
        builder.ExportInput(self.controller.GetInputPort("observation"), "controller_observation")
        builder.ExportInput(self.controller.GetInputPort("weights"), "weights")

    def _finish_build(self, builder) -> None:
        self.diagram = builder.Build()
        self.diagram.set_name(f"{self.task_spec.name}_env")
        with drake_warnings_collected():  # the floor half-space and deformable contact (humanoid.model)
            self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self._plant_context = self.cheetah.plant.GetMyMutableContextFromRoot(self.context)
        self._default_context = self.context.Clone()
        self._observation_port = self.diagram.GetOutputPort("observation")
        self._inputs = {}
        names = ("action",) if self.controller is None else ("controller_observation", "weights")
        for name in names:
            port = self.diagram.GetInputPort(name)
            self._inputs[name] = port.FixValue(self.context, np.zeros(port.size()))
        plant = self.cheetah.plant
        self._lower = plant.GetPositionLowerLimits()[self.cheetah.position_indices]
        self._upper = plant.GetPositionUpperLimits()[self.cheetah.position_indices]
        if self.controller is not None:
            self._action_port = self.controller.GetOutputPort("action")
            self._controller_context = self.controller.GetMyContextFromRoot(self.context)

    # ---- gymnasium API ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.context.SetTimeStateAndParametersFrom(self._default_context)
        c, n = tasks.RESET_NOISE_SCALE, len(JOINT_NAMES)
        qpos = self.np_random.uniform(-c, c, n)  # the file's initial qpos is all zeros
        qvel = c * self.np_random.standard_normal(n)
        self.cheetah.set_mujoco_state(self._plant_context, np.clip(qpos, self._lower, self._upper), qvel)
        if self.controller is not None:
            self._noise_seed = int(self.np_random.integers(2**31 - 1))
        self.simulator.Initialize()
        self._steps = 0
        self._x = self._rootx()
        self._obs = self._observation()
        return self._obs.copy(), {"x_position": self._x, "target_velocity": self.task_spec.target_velocity}

    def step(self, action):
        action = self._validate_action(action)
        info = {}
        applied = apply_step_action(self, action, info)
        self._steps += 1
        truncated = self._steps >= self.max_episode_steps
        if not advance_one_step(self, info):
            return np.zeros(OBSERVATION_DIM), 0.0, False, True, info
        x = self._rootx()
        x_velocity = (x - self._x) / tasks.POLICY_PERIOD
        self._x = x
        self._obs = self._observation()
        terms = tasks.step_reward(x_velocity, self.task_spec.target_velocity, applied)
        info.update(x_velocity=x_velocity, x_position=x, target_velocity=self.task_spec.target_velocity,
                    reward_forward=terms.forward, reward_ctrl=-terms.ctrl_cost)
        return self._obs.copy(), terms.reward, False, truncated, info

    # ---- helpers --------------------------------------------------------------------------------------
    def _observation(self) -> np.ndarray:
        return np.array(self._observation_port.Eval(self.context), dtype=np.float64)

    def _rootx(self) -> float:
        return float(self.cheetah.plant.GetPositions(self._plant_context)[self.cheetah.position_indices[0]])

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
            return np.full(action.shape, 1.0 / action.size)  # all zeros: uniform (as the humanoid's)
        return action

    def _next_tick(self) -> float:
        """The next policy tick as k x period (adding the period drifts in floating point)."""
        period = tasks.POLICY_PERIOD
        return (round(self.context.get_time() / period) + 1) * period
