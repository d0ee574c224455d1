"""HpcTaskEnv: a Gymnasium env over one Drake Diagram (station + task features [+ controller]).

    flat:  env action (6/7-D, [-1, 1]) ------------------------------> action_to_target
    meta:  env action (weights) -> compound controller (primitives, composer, squash) -> action_to_target
    plant state, contact results -> task_features -> observation (-> the controller, and the env)

The Diagram is built once; `reset` copies a stored default context and sets the sampled
positions (no rebuild, no re-parsing). One env step = `decision_interval` (default 1) 50 ms
policy steps.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import gymnasium as gym
import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Multiplexer, ZeroOrderHold

from hpc_drake.composition import RULES
from hpc_drake.control.station import DEFAULT_CONTROLLER_PERIOD, add_station
from hpc_drake.envs.features_system import TaskFeatures
from hpc_drake.robot import scene
from hpc_drake.robot.kinematics import ReachBound, solve_ik
from hpc_drake.robot.workcell import DEFAULT_TIME_STEP
from hpc_drake.systems.tree import CompoundSpec, GaussianLeaf, TaskNode
from hpc_drake.tasks import make_task

MODES = ("flat", "meta")
SETTLE_STEPS_HELD = 2  # policy steps with a zero action after placing the box in the hand
IK_TOLERANCE = 1e-4  # a sampled start pose whose IK residual is larger is resampled
MAX_RESET_TRIES = 50


def local_meshcat():
    """A Meshcat server that listens on the loopback interface only (127.0.0.1): Drake's
    StartMeshcat() listens on every interface."""
    from pydrake.geometry import Meshcat, MeshcatParams

    return Meshcat(MeshcatParams(host="localhost"))


class HpcTaskEnv(gym.Env):
    """One task of the hierarchy as a Gymnasium env (the module doc shows its Diagram).

    Action space, flat mode: Box(-1, 1, (6 or 7,)), the skill's own action. Meta mode:
    Box(0, 1, (P,)), weights over the task's P primitives (its spec's children, in order),
    and with a policy tree whose top node has an auxiliary primitive (a meta-policy checkpoint
    of hpc_drake.rl.composed_sac, docs/policy_tree.md) Box(0, 1, (P + 1,)), the auxiliary's
    weight last (`weight_names`); normalised to sum 1 inside; all zeros mean no preference,
    the uniform weights. Every
    action inside the space is valid, and one outside it is clipped to it. `info` carries
    `is_success`, and in meta mode what the controller applied at the step's policy tick:
    `weights` (normalised), `action_mean`, `action_std` and each compound child's weights.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, task: str, mode: str = "flat", primitives=None, composition: str | None = None,
                 deterministic: bool = False, render_mode: str | None = None,
                 reward_shaping: bool = False, max_episode_steps: int | None = None,
                 decision_interval: int = 1,
                 time_step: float = DEFAULT_TIME_STEP,
                 controller_period: float = DEFAULT_CONTROLLER_PERIOD, meshcat=None):
        """See the README for the kwargs; meshcat: True (start one) or a pydrake Meshcat.
        primitives (meta mode): a policy tree of the task or its sources (hpc_drake.hierarchy);
        composition: the rule at every level, "hpc" by default (a tree holds its own)."""
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if composition is not None and composition not in RULES:
            raise ValueError(f"composition must be one of {RULES}, got {composition!r}")
        if isinstance(primitives, TaskNode):
            if composition is not None and composition != primitives.composition:
                raise ValueError(f"composition={composition!r}, but the policy tree composes {primitives.task!r} "
                                 f"by {primitives.composition!r}: leave composition out with a tree")
            composition = primitives.composition
        composition = composition or "hpc"
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.task = make_task(task, reward_shaping=reward_shaping)
        self.spec_task = self.task.spec
        if mode == "meta" and not self.spec_task.is_compound:
            raise ValueError(f"mode='meta' needs a compound task (picking, placing, pick_and_place); "
                             f"{task!r} is a level-1 skill: use mode='flat'")
        if int(decision_interval) != decision_interval or decision_interval < 1:
            raise ValueError(f"decision_interval must be a whole number >= 1, got {decision_interval!r}")
        # policy steps per env step: 30 with composition="binary" is the paper's fixed-horizon
        # skill selection (one primitive chosen for 30 steps)
        self.decision_interval = int(decision_interval)
        self.mode, self.composition, self.deterministic = mode, composition, deterministic
        self.render_mode = render_mode
        self.max_episode_steps = max_episode_steps or self.task.max_steps
        self.feature_slices = self.spec_task.feature_slices

        self._build_key = _build_key(task, mode, primitives, composition, deterministic, render_mode,
                                     reward_shaping, time_step, controller_period, meshcat,
                                     self.task.with_bin)
        built = _IDLE_BUILDS.take(self._build_key)
        if built is None:
            before = set(vars(self))
            self._build(primitives, time_step, controller_period, meshcat)
            built = {name: getattr(self, name) for name in set(vars(self)) - before | {"task"}}
        self.__dict__.update(built)
        self._built_names = tuple(built)
        obs_dim = self.spec_task.observation_dim
        low, high = self.spec_task.observation_bounds()
        self.observation_space = gym.spaces.Box(np.array(low), np.array(high), (obs_dim,), np.float64)
        if mode == "flat":
            self.action_space = gym.spaces.Box(-1.0, 1.0, (self.spec_task.action_dim,), np.float32)
        else:  # the tree's weights: its children's, and the auxiliary's last when it has one
            self.action_space = gym.spaces.Box(0.0, 1.0, (self.num_weights,), np.float32)
        self._steps = 0

    # ---- construction ---------------------------------------------------------------------------
    def _build(self, primitives, time_step, controller_period, meshcat):
        builder = DiagramBuilder()
        st = add_station(builder, time_step=time_step, controller_period=controller_period,
                         action_size=self.spec_task.action_dim, with_bin=self.task.with_bin)
        plant = st.workcell.plant
        features = builder.AddNamedSystem("task_features", TaskFeatures(st.workcell, self.task))
        builder.Connect(plant.get_state_output_port(), features.GetInputPort("plant_state"))
        builder.Connect(plant.get_contact_results_output_port(),
                        features.GetInputPort("contact_results"))
        builder.ExportOutput(features.GetOutputPort("observation"), "observation")
        self.controller, self.num_weights, self.weight_names = None, None, None
        if self.mode == "flat":
            builder.ExportInput(st.action_input, "action")
        else:
            from hpc_drake.hierarchy import tree_from_sources
            from hpc_drake.systems import build_compound_controller

            # the env's action is the top weights; the tree's own top meta-policy is left out
            tree = tree_from_sources(self.spec_task.name, primitives, "input", self.composition)
            self.num_weights, self.weight_names = tree.num_weights, tree.weight_names
            controller = build_compound_controller(
                tree, deterministic=self.deterministic,
                policy_period=None)  # our features change only at policy ticks when read
            self.controller = builder.AddSystem(controller)
            builder.Connect(features.GetOutputPort("observation"),
                            controller.GetInputPort("observation"))
            builder.Connect(controller.GetOutputPort("action"), st.action_input)
            builder.ExportInput(controller.GetInputPort("weights"), "weights")
            self._info_hold = self._hold_controller_info(builder, controller, st.policy_period)
        self.visualizer = self.meshcat = None
        if meshcat is not None and meshcat is not False:
            from pydrake.geometry import MeshcatVisualizer

            self.meshcat = local_meshcat() if meshcat is True else meshcat
            self.visualizer = MeshcatVisualizer.AddToBuilder(builder, st.workcell.scene_graph,
                                                             self.meshcat)
        self._camera = None
        if self.render_mode == "rgb_array":
            from hpc_drake.envs.camera import add_camera

            self._camera = add_camera(builder, st.workcell.scene_graph)
        self.diagram = builder.Build()
        self.diagram.set_name(f"{self.spec_task.name}_env")
        self.station, self.features = st, features
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self._default_context = self.context.Clone()
        self._plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self._features_context = features.GetMyMutableContextFromRoot(self.context)
        if self.controller is not None:
            self._info_hold_context = self._info_hold.GetMyContextFromRoot(self.context)
        self._input = self.diagram.GetInputPort("action" if self.mode == "flat" else "weights")
        self._fixed_input = None  # the FixedInputPortValue, once fixed (_set_input)
        self._observation_port = self.diagram.GetOutputPort("observation")
        self._snapshot_port = features.GetOutputPort("snapshot")
        self._ik_plant = st.control_plant
        self._ik_context = st.control_plant.CreateDefaultContext()
        arm = st.control_plant.GetModelInstanceByName("j2n6s300::arm")
        self._ik_args = (arm, st.control_plant.GetFrameByName("ee", arm))
        self._reach = ReachBound(st.control_plant, *self._ik_args)

    # ---- gymnasium API ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        for _ in range(MAX_RESET_TRIES):
            start = self.task.sample_start(self.np_random)
            q, residual = self._ik(start.ee_position, start.ee_rotation)
            if residual < IK_TOLERANCE and self.task.samples_reach_target:
                residual = self._ik(start.reach_target_position, start.reach_target_rotation)[1]
            if residual < IK_TOLERANCE:
                break
        else:
            raise RuntimeError(f"{self.spec_task.name}: no reachable start pose in {MAX_RESET_TRIES} samples")
        self.context.SetTimeStateAndParametersFrom(self._default_context)
        self.station.reset(self.context, arm_q=q, finger_angle=start.finger_angle,
                           box_pose=None if start.box_held else (start.box_position, start.box_yaw),
                           box_held=start.box_held, held_offset=start.held_offset,
                           destination=start.destination, destination_yaw=start.destination_yaw)
        self.features.set_reach_target(self._features_context, start.reach_target_position,
                                       start.reach_target_rotation)
        if self.controller is not None and not self.deterministic:
            self._seed_controller(int(self.np_random.integers(2**31 - 1)))
        self.simulator.Initialize()
        if start.box_held:  # let the grip settle before the episode starts
            self._set_input(self._idle_action())
            self.simulator.AdvanceTo(SETTLE_STEPS_HELD * self.station.policy_period)
        self._steps = 0
        self.task.begin(self.snapshot())
        return self._observation(), {"is_success": False}

    def step(self, action):
        """One env step: `decision_interval` policy steps (50 ms each) with this action held.

        The reward is the sum over those policy steps; the episode may end inside them.
        """
        action = self._validate_action(action)
        self._set_input(action)
        info = {"weights": action / action.sum()} if self.controller is not None else {}
        reward = 0.0
        for k in range(self.decision_interval):
            self._steps += 1
            try:
                self.simulator.AdvanceTo(self._next_tick())
                state = self._plant_context.get_discrete_state_vector().value()
                if not np.all(np.isfinite(state)):
                    raise RuntimeError("non-finite plant state")
            except RuntimeError as error:  # a failed simulation ends the episode, never the caller
                info.update(is_success=False, sim_error=str(error))
                return np.zeros(self.observation_space.shape), reward, False, True, info
            if k == 0 and self.controller is not None:
                info.update(self._controller_info())
            outcome = self.task.step(self.snapshot())
            reward += outcome.reward
            truncated = not outcome.terminated and self._steps >= self.max_episode_steps
            if outcome.terminated or truncated:
                break
        info.update(outcome.info, is_success=outcome.success)
        return self._observation(), reward, outcome.terminated, truncated, info

    def close(self) -> None:
        """End the env. Its Diagram and contexts go to a pool that the next env made with the
        same arguments takes them from (_IdleBuilds says why), so make + close in a loop does
        not grow the process. The closed env cannot step or render again."""
        built = {name: self.__dict__.pop(name) for name in self._built_names if name in self.__dict__}
        self._built_names = ()
        if built:
            _IDLE_BUILDS.give(self._build_key, built)
        super().close()

    def render(self):
        if self._camera is None:
            return None
        image = self._camera.GetOutputPort("color_image").Eval(
            self._camera.GetMyContextFromRoot(self.context))
        return np.array(image.data[:, :, :3], copy=True)

    def start_recording(self) -> None:
        """Record what follows (steps and resets) for a meshcat replay (needs meshcat=...)."""
        if self.visualizer is None:
            raise ValueError("recording needs the env made with meshcat=True (or a Meshcat)")
        self.visualizer.StartRecording(False)  # record only; no live drawing per step

    def save_recording(self, path) -> Path:
        """Stop recording and write one self-contained HTML replay (opens offline)."""
        if self.visualizer is None:
            raise ValueError("recording needs the env made with meshcat=True (or a Meshcat)")
        self.visualizer.StopRecording()
        self.visualizer.PublishRecording()
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(self.meshcat.StaticHtml())
        os.replace(tmp, path)
        return path

    # ---- helpers --------------------------------------------------------------------------------------
    def _ik(self, position, rotation):
        """(arm q, residual) putting the ee at the pose, from the ready pose's branch; (None, inf)
        without a solve for a pose beyond the arm's reach (the bound only skips solves that would
        fail, so the same starts are accepted)."""
        if not self._reach.may_reach(position, rotation):
            return None, np.inf
        return solve_ik(self._ik_plant, self._ik_context, *self._ik_args,
                        RigidTransform(RotationMatrix(rotation), position), scene.READY_Q)

    def snapshot(self):
        """The world as the task sees it now (a tasks.features.Snapshot: the hand, the fingers,
        the box, the destination, touch): what its rewards and success are computed from."""
        return self._snapshot_port.Eval(self._features_context)

    def _observation(self) -> np.ndarray:
        return np.array(self._observation_port.Eval(self.context), dtype=np.float64)

    def _set_input(self, value: np.ndarray) -> None:
        """Fix the action (or weights) input: the first time with FixValue, then in place (a
        new FixValue allocates a value every step)."""
        if self._fixed_input is None:
            self._fixed_input = self._input.FixValue(self.context, value)
        else:
            self._fixed_input.GetMutableData().get_mutable_value().SetFromVector(value)

    def _idle_action(self) -> np.ndarray:
        if self.mode == "flat":
            return np.zeros(self.action_space.shape)
        return np.ones(self.action_space.shape) / self.action_space.shape[0]

    def _validate_action(self, action) -> np.ndarray:
        action = np.asarray(action, dtype=float)
        if action.shape != self.action_space.shape:
            raise ValueError(f"{self.spec_task.name} ({self.mode}): action must have shape "
                             f"{self.action_space.shape}, got {action.shape}")
        if not np.all(np.isfinite(action)):
            raise ValueError(f"{self.spec_task.name} ({self.mode}): action must be finite, got {action}")
        action = np.clip(action, self.action_space.low, self.action_space.high)
        if self.mode == "meta" and not action.sum() > 0:
            # all zeros lie in the action space Box(0, 1), so they are a valid action: no
            # preference among the primitives, the uniform weights
            return self._idle_action()
        return action

    def _next_tick(self) -> float:
        """The next policy tick, computed as Drake computes its periodic event times (k x
        period): adding the period to the current time drifts in floating point, and then a
        step's tick fell just inside its end instead of at its start, delaying the action."""
        period = self.station.policy_period
        return (round(self.context.get_time() / period) + 1) * period

    def _hold_controller_info(self, builder, controller, policy_period: float):
        """A zero-order hold (C++) of the controller's composed Gaussian and child weights,
        sampled at every policy tick together with the action latch, so from the same cached
        evaluation: `info` reports what the latch applied, and the controller runs once a step.

        Why not read the ports before the step: at a tick the plant steps first (its sampled
        output ports make its step an unrestricted update, handled before the discrete ones),
        so the latch evaluates the controller on the state one plant step later than the
        observation the env returned: reading before the step evaluated it a second time.
        """
        ports = [controller.get_output_port(i) for i in range(controller.num_output_ports())]
        ports = [p for p in ports
                 if p.get_name() in ("action_mean", "action_std") or p.get_name().endswith("_weights")]
        sizes = [p.size() for p in ports]
        mux = builder.AddNamedSystem("controller_info_mux", Multiplexer(sizes))
        for i, port in enumerate(ports):
            builder.Connect(port, mux.get_input_port(i))
        hold = builder.AddNamedSystem("controller_info_hold", ZeroOrderHold(policy_period, sum(sizes)))
        builder.Connect(mux.get_output_port(0), hold.get_input_port())
        ends = np.cumsum(sizes)
        self._info_slices = [(p.get_name(), slice(end - size, end)) for p, size, end in zip(ports, sizes, ends)]
        return hold

    def _controller_info(self) -> dict:
        """What the controller applied at this step's policy tick: composed Gaussian, child weights."""
        held = self._info_hold.get_output_port().Eval(self._info_hold_context)
        return {name: np.array(held[sl]) for name, sl in self._info_slices}

    def _seed_controller(self, seed: int) -> None:
        for system in self.controller.GetSystems():
            if hasattr(system, "set_seed"):
                system.set_seed(system.GetMyMutableContextFromRoot(self.context), seed)


class _IdleBuilds:
    """Built Diagrams (with their simulator, contexts and task) of closed envs, by build key.

    pydrake 1.51 does not free a Diagram that holds Python LeafSystems (they stay alive, and
    their references to the plant keep the whole Diagram alive, 2-3 MB for an env): so a
    closed env's Diagram would never be freed. Reusing it is the same as another episode of
    the same env: a reset restores the stored default context. Builds whose arguments cannot
    be compared (policies given as objects, a Meshcat) are not pooled."""

    MAX_IDLE_PER_KEY = 8  # more envs closed at once than this are let go (and leak as before)

    def __init__(self):
        self._idle: dict[tuple, list[dict]] = {}
        self._lock = threading.Lock()

    def take(self, key) -> dict | None:
        if key is None:
            return None
        with self._lock:
            builds = self._idle.get(key)
            return builds.pop() if builds else None

    def give(self, key, built: dict) -> None:
        if key is None:
            return
        with self._lock:
            builds = self._idle.setdefault(key, [])
            if len(builds) < self.MAX_IDLE_PER_KEY:
                builds.append(built)

    def forget(self) -> None:
        """Drop every idle build: a forked child builds its own (what the parent's held, a
        render engine's graphics context say, is not the child's to use)."""
        self._idle, self._lock = {}, threading.Lock()


_IDLE_BUILDS = _IdleBuilds()
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_IDLE_BUILDS.forget)


def _build_key(task, mode, primitives, composition, deterministic, render_mode, reward_shaping,
               time_step, controller_period, meshcat, with_bin=False):
    """Everything the env's Diagram depends on, hashable; None when that cannot be told."""
    if meshcat is not None and meshcat is not False:
        return None
    sources = _sources_key(primitives) if mode == "meta" else None
    if sources is _UNKNOWN:
        return None
    return (task, mode, sources, composition, bool(deterministic), render_mode, bool(reward_shaping),
            float(time_step), float(controller_period), bool(with_bin))


_UNKNOWN = object()


def _sources_key(source):
    """A policy source (build_compound_controller's `primitives`, at any depth) as a hashable
    key, with the state of the checkpoint files it names or defaults to (a checkpoint written
    again gives another key); a policy tree is its own key (its nodes hash by identity: the
    same tree object, the same policies); _UNKNOWN for torch modules and callables."""
    from hpc_drake import checkpoints

    if isinstance(source, (TaskNode, GaussianLeaf)):
        return ("tree", source)
    if source is None:
        return ("shipped", _files_state(checkpoints.DEFAULT_CHECKPOINT_ROOT))
    if isinstance(source, str) and source in ("scripted", "input"):
        return source
    if isinstance(source, (str, os.PathLike)):
        return ("checkpoint", _files_state(Path(source)), _sources_key(None))
    if isinstance(source, dict):
        items = [(str(child), _sources_key(value)) for child, value in source.items()]
        if any(value is _UNKNOWN for _, value in items):
            return _UNKNOWN
        return ("children", tuple(sorted(items)), _sources_key(None))
    if isinstance(source, CompoundSpec):
        parts = (_sources_key(source.primitives), _sources_key(source.meta_policy))
        return _UNKNOWN if _UNKNOWN in parts else ("compound", *parts, source.composition)
    return _UNKNOWN


def _files_state(directory: Path) -> tuple:
    """(path, modification time, size) of each checkpoint file under `directory`."""
    directory = Path(directory).resolve()
    files = sorted(directory.rglob("policy.*")) if directory.is_dir() else []
    return (str(directory), tuple((str(f), f.stat().st_mtime_ns, f.stat().st_size) for f in files))
