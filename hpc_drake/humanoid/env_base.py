"""LocomotionEnv: what HumanoidEnv (hpc_drake.humanoid.env) and CheetahEnv (hpc_drake.cheetah.env)
share: a Gymnasium env over one Drake Diagram of an MJCF model walking, running or jogging at a
target speed.

    flat:  action ------------------------------------------------> model.actuation -> plant
    meta:  weights -> jog controller (humanoid.controller.build_composed_controller) -^
    plant state -> the subclass's observation system -> observation

The kwargs and their checks, the Diagram's assembly (plant, observation, the action input or
the controller over the primitives of humanoid.primitives), the stored default context that
reset copies, the action check, and one step: set the input and advance to the next policy
tick (humanoid.controller.apply_step_action / advance_one_step, which use this class's
attributes), then the forward velocity of the subclass's x position over the step.

A subclass sets `_tasks` (its task module: POLICY_PERIOD, MAX_EPISODE_STEPS, JOG, task_spec),
`_default_time_step` (its model's plant step), `_observation_dim`, `_placeholder_seeds` (humanoid.primitives.resolve_primitive's) and
`_tracking_camera` (humanoid.camera's, for render_mode='rgb_array'), and gives the model
(`_add_model`), its observation system, its reset state and limits (`_init_default_state`,
`_draw_reset_state`), its x position and its step reward (`_step_reward`); one whose
observation needs more than the plant state wires it in `_connect_observation`, one whose
camera should follow more than its x position says so in `_camera_point`.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from hpc_drake.composition import RULES
from hpc_drake.humanoid import camera
from hpc_drake.humanoid.controller import advance_one_step, apply_step_action, build_composed_controller
from hpc_drake.humanoid.model import drake_warnings_collected
from hpc_drake.humanoid.primitives import resolve_primitives
from hpc_drake.point_contact import DEFAULT_CONTACT_APPROXIMATION

MODES = ("flat", "meta")
RENDER_MODES = (None, "rgb_array")


class LocomotionEnv(gym.Env):
    _tasks = None  # the subclass's task module
    _default_time_step: float  # s, the model's plant step
    _observation_dim: int
    _placeholder_seeds: dict[str, int]
    _tracking_camera: camera.TrackingCamera

    def __init__(self, task: str, mode: str = "flat", primitives=None, composition: str = "hpc",
                 deterministic: bool = False, target_velocity: float | None = None,
                 max_episode_steps: int | None = None, time_step: float | None = None,
                 contact_approximation: str = DEFAULT_CONTACT_APPROXIMATION, render_mode: str | None = None):
        # time_step None: the model's own plant step (the subclass's _default_time_step)
        time_step = self._default_time_step if time_step is None else time_step
        self._check_kwargs(mode, composition, render_mode, time_step, max_episode_steps)
        self.mode, self.composition, self.deterministic = mode, composition, bool(deterministic)
        self.render_mode = render_mode
        self.max_episode_steps = int(max_episode_steps or self._tasks.MAX_EPISODE_STEPS)
        builder = DiagramBuilder()
        self._model = model = self._add_model(builder, time_step, contact_approximation)
        self.task_spec = self._tasks.task_spec(task, model.actuator_names, target_velocity)
        observation = builder.AddSystem(self._observation_system())
        self._connect_observation(builder, observation)
        builder.ExportOutput(observation.get_output_port(), "observation")
        self.controller = None
        if mode == "meta":
            if not self.task_spec.is_compound:
                raise ValueError(f"mode='meta' needs a compound task ({self._tasks.JOG}); {task!r} is a primitive: "
                                 f"use mode='flat'")
            self._add_controller(builder, primitives)
        elif primitives is not None:
            raise ValueError(f"primitives= is for mode='meta', got mode={mode!r}")
        else:
            builder.ExportInput(model.actuation.get_input_port(), "action")
        self._camera = None
        if render_mode == "rgb_array":
            camera.add_renderer(model.scene_graph)
            self._camera = camera.color_camera()
        self._finish_build(builder)
        self.primitive_names = list(self.task_spec.children) if mode == "meta" else None
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self._observation_dim,), np.float64)
        if mode == "flat":
            self.action_space = gym.spaces.Box(-1.0, 1.0, (self.task_spec.action_dim,), np.float32)
        else:
            self.action_space = gym.spaces.Box(0.0, 1.0, (len(self.task_spec.children),), np.float32)
        self._steps, self._noise_seed, self._obs, self._x = 0, 0, None, 0.0

    def _check_kwargs(self, mode, composition, render_mode, time_step, max_episode_steps) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if composition not in RULES:
            raise ValueError(f"composition must be one of {RULES}, got {composition!r}")
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES}, got {render_mode!r}")
        period = self._tasks.POLICY_PERIOD
        steps = period / time_step if time_step > 0 else 0.0
        if not (time_step > 0 and abs(steps - round(steps)) < 1e-9):
            raise ValueError(f"time_step must divide the {period * 1e3:g} ms policy step, got {time_step!r}")
        # None: the task's own limit; 0 or 2.0 would otherwise pass silently as the default or a float
        if max_episode_steps is not None and not (isinstance(max_episode_steps, int)
                                                  and not isinstance(max_episode_steps, bool) and max_episode_steps > 0):
            raise ValueError(f"max_episode_steps must be a positive integer, got {max_episode_steps!r}")

    # ---- construction ---------------------------------------------------------------------------
    def _add_controller(self, builder, primitives) -> None:
        spec = self.task_spec
        policies = resolve_primitives(spec.children, primitives, spec.action_names, obs_dim=self._observation_dim,
                                      placeholder_seeds=self._placeholder_seeds)
        self.controller = builder.AddSystem(build_composed_controller(
            spec.name, policies, self._observation_dim, spec.action_dim, self._tasks.POLICY_PERIOD,
            self.composition, self.deterministic))
        builder.Connect(self.controller.GetOutputPort("action"), self._model.actuation.get_input_port())
        builder.ExportInput(self.controller.GetInputPort("observation"), "controller_observation")
        builder.ExportInput(self.controller.GetInputPort("weights"), "weights")

    def _finish_build(self, builder) -> None:
        self.diagram = builder.Build()
        self.diagram.set_name(f"{self.task_spec.name}_env")
        with drake_warnings_collected():  # the floor half-space and deformable contact (humanoid.model)
            self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self._plant_context = self._model.plant.GetMyMutableContextFromRoot(self.context)
        self._init_default_state()
        self._default_context = self.context.Clone()
        self._observation_port = self.diagram.GetOutputPort("observation")
        self._inputs = {}
        names = ("action",) if self.controller is None else ("controller_observation", "weights")
        for name in names:
            port = self.diagram.GetInputPort(name)
            self._inputs[name] = port.FixValue(self.context, np.zeros(port.size()))
        if self.controller is not None:
            self._action_port = self.controller.GetOutputPort("action")
            self._controller_context = self.controller.GetMyContextFromRoot(self.context)

    @property
    def policy_period(self) -> float:
        """Seconds of one env step."""
        return self._tasks.POLICY_PERIOD

    @property
    def gait_targets(self) -> dict[str, float]:
        """The walk, jog and run target speeds (m/s) of the model's tasks, by gait."""
        t = self._tasks
        return {"walk": t.TARGET_VELOCITIES[t.WALK], "jog": t.TARGET_VELOCITIES[t.JOG],
                "run": t.TARGET_VELOCITIES[t.RUN]}

    # ---- gymnasium API ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.context.SetTimeStateAndParametersFrom(self._default_context)
        self._draw_reset_state()
        if self.controller is not None:
            self._noise_seed = int(self.np_random.integers(2**31 - 1))
        self.simulator.Initialize()
        self._steps = 0
        self._x = self._x_position()
        self._obs = self._observation()
        return self._obs.copy(), {"x_position": self._x, "target_velocity": self.task_spec.target_velocity}

    def step(self, action):
        action = self._validate_action(action)
        info = {}
        applied = apply_step_action(self, action, info)
        self._steps += 1
        if not advance_one_step(self, info):
            return np.zeros(self._observation_dim), 0.0, False, True, info
        x = self._x_position()
        x_velocity = (x - self._x) / self._tasks.POLICY_PERIOD
        self._x = x
        self._obs = self._observation()
        reward, terminated = self._step_reward(x_velocity, x, applied, info)
        truncated = not terminated and self._steps >= self.max_episode_steps
        return self._obs.copy(), reward, terminated, truncated, info

    def render(self):
        """render_mode='rgb_array': the (480, 480, 3) uint8 image from the camera that follows the
        model (humanoid.camera); None otherwise."""
        if self._camera is None:
            return None
        pose = self._tracking_camera.pose(self._camera_point())
        return camera.render(self._model.scene_graph, self.context, self._camera, pose)

    # ---- the subclass's ---------------------------------------------------------------------------
    def _add_model(self, builder, time_step, contact_approximation):
        """Add the plant (finalized) and its action gain; return the model's handle (plant,
        model, actuation, actuator_names)."""
        raise NotImplementedError

    def _observation_system(self):
        """The system plant state -> observation (named; the env connects it)."""
        raise NotImplementedError

    def _connect_observation(self, builder, observation) -> None:
        """Wire the observation system's inputs: by default its one input, the plant state."""
        builder.Connect(self._model.plant.get_state_output_port(self._model.model), observation.get_input_port())

    def _init_default_state(self) -> None:
        """Set what reset starts from in self.context (stored next) and the position limits."""
        raise NotImplementedError

    def _draw_reset_state(self) -> None:
        """Set the plant state of a new episode, drawing from self.np_random."""
        raise NotImplementedError

    def _x_position(self):
        """The forward position whose displacement over a step is the reward's velocity."""
        raise NotImplementedError

    def _step_reward(self, x_velocity, x_position, applied, info: dict) -> tuple[float, bool]:
        """(reward, terminated) of the step; puts the step's terms in info."""
        raise NotImplementedError

    def _camera_point(self):
        """The world (x, y) the camera follows: by default the forward position on y = 0 (the
        planar models')."""
        return self._x_position(), 0.0

    # ---- helpers --------------------------------------------------------------------------------------
    def _observation(self) -> np.ndarray:
        return np.array(self._observation_port.Eval(self.context), dtype=np.float64)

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
        period = self._tasks.POLICY_PERIOD
        return (round(self.context.get_time() / period) + 1) * period
