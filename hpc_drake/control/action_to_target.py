"""Policy action -> OSC target pose + gripper command (the authors' action conventions, docs/setup.md).

Ports
  input  action          (7, or 6 for the 6-D reaching skill) in [-1, 1] (clipped)
  input  ee_pose         (7)  current ee pose [x, y, z, qw, qx, qy, qz] (EndEffectorPose)
  output ee_target_pose  (7)  latched target [x, y, z, qw, qx, qy, qz]
  output gripper_command (1)  finger angle command (rad), ramped over the policy step

At each policy tick (every `policy_period`, 20 Hz):
  p_target = p_current + a[0:3] / 25                      (m)
  R_target = exp([a[3:6] / 5]x) R_current                 (rotation vector in world, rad)
  finger_end = clip(finger_end + a[6] / 10, finger_range)   (7-D only; 6-D keeps the gripper)
The finger command then moves linearly from its previous end value to finger_end over the
policy period, in `gripper_substeps` equal steps, reaching it at the next tick: one per plant step
(add_station passes policy_period / time_step, 10 at the 5 ms step; the class default 25 is
one per 2 ms).

Built as a small Diagram so that only one Python call happens per policy tick:
  latch (ActionLatch, Python, 20 Hz): target pose + finger ramp rate (end - previous end) / T
  ramp  (DiscreteTimeIntegrator, C++): gripper_command += rate * T / gripper_substeps
Both outputs are state outputs: reading them costs no Python call.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import DiscreteTimeIntegrator

from hpc_drake.control.osc import POSE_SIZE, validate_pose
from hpc_drake.rotations import rotation_to_quat
from hpc_drake.robot import scene

POSITION_SCALE = 1.0 / 25.0  # m per unit action
ROTATION_SCALE = 1.0 / 5.0  # rad per unit action
GRIPPER_SCALE = 1.0 / 10.0  # rad per unit action
POLICY_PERIOD = 0.05  # s (20 Hz): one policy step, the period of every policy system (hpc_drake.systems)


def pose_to_vector(X: RigidTransform) -> np.ndarray:
    """RigidTransform -> [x, y, z, qw, qx, qy, qz]."""
    return np.concatenate([X.translation(), rotation_to_quat(X.rotation().matrix())])


def apply_action(pose: np.ndarray, action: np.ndarray) -> np.ndarray:
    """The target pose (7,) for current pose (7,) and a pose action (first 6 entries used)."""
    p = pose[:3] + POSITION_SCALE * action[:3]
    quat = pose[3:]
    R = RotationMatrix(Quaternion(quat / math.sqrt(quat.dot(quat))))  # (np.linalg.norm's arithmetic)
    w = ROTATION_SCALE * action[3:6]
    angle = math.sqrt(w.dot(w))
    if angle > 1e-12:
        R = RotationMatrix(AngleAxis(angle, w / angle)) @ R  # world-frame pre-multiplication
    wxyz = R.ToQuaternion().wxyz()  # = rotation_to_quat(R.matrix()), without rebuilding R
    if wxyz[0] < 0:
        wxyz = -wxyz
    return np.concatenate([p, wxyz])


def validate_action(action, size: int) -> np.ndarray:
    action = np.asarray(action, dtype=float)
    if action.shape != (size,):
        raise ValueError(f"action must have {size} entries, got shape {action.shape}")
    if not math.isfinite(np.add.reduce(action)) and not np.all(np.isfinite(action)):  # one sum first
        raise ValueError(f"action must be finite, got {action}")
    return np.minimum(np.maximum(action, -1.0), 1.0)  # np.clip, without its Python wrapper


class ActionLatch(LeafSystem):
    """The Python half of ActionToTarget: latches the target and the finger ramp rate."""

    def __init__(self, action_size: int, policy_period: float, finger_range, initial_finger: float):
        super().__init__()
        self.action_size = action_size
        self.policy_period = policy_period
        self._range = finger_range
        self._action_port = self.DeclareVectorInputPort("action", action_size)
        self._pose_port = self.DeclareVectorInputPort("ee_pose", POSE_SIZE)
        self._target = self.DeclareDiscreteState(np.array([0, 0, 0, 1.0, 0, 0, 0]))
        self._finger_end = self.DeclareDiscreteState([initial_finger])
        self._rate = self.DeclareDiscreteState([0.0])
        self.DeclareStateOutputPort("ee_target_pose", self._target)
        self.DeclareStateOutputPort("gripper_rate", self._rate)
        self.DeclarePeriodicDiscreteUpdateEvent(policy_period, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)

    def _initialize(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._target).SetFromVector(self._pose_port.Eval(context))
        discrete_state.get_mutable_vector(self._rate).SetFromVector([0.0])

    def _update(self, context, discrete_state):
        action = validate_action(self._action_port.Eval(context), self.action_size)
        discrete_state.get_mutable_vector(self._target).SetFromVector(
            apply_action(self._pose_port.Eval(context), action))
        if self.action_size == 7:
            end = context.get_discrete_state(self._finger_end).GetAtIndex(0)
            low, high = self._range  # np.clip on one float, in Python floats
            new_end = min(max(end + GRIPPER_SCALE * float(action[6]), low), high)
            discrete_state.get_mutable_vector(self._finger_end).SetFromVector([new_end])
            # The ramp integrates this rate over the next T, from `end` (where it is now) to
            # new_end: simultaneous discrete updates all read the pre-tick state, so the ramp's
            # update at this tick still uses the previous rate and finishes the previous ramp.
            discrete_state.get_mutable_vector(self._rate).SetFromVector(
                [(new_end - end) / self.policy_period])

    def reset(self, context, pose: np.ndarray, finger: float) -> None:
        context.SetDiscreteState(self._target, pose)
        context.SetDiscreteState(self._finger_end, [finger])
        context.SetDiscreteState(self._rate, [0.0])


class ActionToTarget(Diagram):
    """Policy action -> ee target pose and ramped gripper command; see the module docstring."""

    def __init__(self, action_size: int = 7, policy_period: float = POLICY_PERIOD,
                 gripper_substeps: int = 25, finger_range=(scene.FINGER_RANGE[0], scene.FINGER_COMMAND_MAX)):
        super().__init__()
        if action_size not in (6, 7):
            raise ValueError(f"action_size must be 6 (pose only) or 7 (pose + gripper), got {action_size}")
        if not policy_period > 0:
            raise ValueError(f"policy_period must be > 0, got {policy_period}")
        if int(gripper_substeps) < 1:
            raise ValueError(f"gripper_substeps must be >= 1, got {gripper_substeps}")
        self.action_size = action_size
        self.policy_period = policy_period
        self._range = (float(finger_range[0]), float(finger_range[1]))
        initial = 0.0  # the ramp integrator starts at 0 (open) in a fresh context; see reset()
        builder = DiagramBuilder()
        self._latch = builder.AddSystem(ActionLatch(action_size, policy_period, self._range, initial))
        self._latch.set_name("action_latch")
        self._ramp = builder.AddSystem(DiscreteTimeIntegrator(1, policy_period / int(gripper_substeps)))
        self._ramp.set_name("gripper_ramp")
        builder.Connect(self._latch.GetOutputPort("gripper_rate"), self._ramp.get_input_port())
        builder.ExportInput(self._latch.GetInputPort("action"), "action")
        builder.ExportInput(self._latch.GetInputPort("ee_pose"), "ee_pose")
        builder.ExportOutput(self._latch.GetOutputPort("ee_target_pose"), "ee_target_pose")
        builder.ExportOutput(self._ramp.get_output_port(), "gripper_command")
        builder.BuildInto(self)

    def get_action_input_port(self):
        return self.GetInputPort("action")

    def reset(self, context, ee_pose, finger_command: float) -> None:
        """In this system's `context`: target = ee_pose (7,), finger command (and ramp end) = given.

        The ramp rate is zeroed; the next policy tick latches a new action.
        """
        pose = validate_pose(ee_pose, "ee_pose")
        g = float(np.clip(finger_command, *self._range))
        self._latch.reset(self.GetMutableSubsystemContext(self._latch, context), pose, g)
        self._ramp.set_integral_value(self.GetMutableSubsystemContext(self._ramp, context), [g])
