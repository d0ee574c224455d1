"""Policy action -> OSC target pose + gripper command (the action conventions of CONTEXT.md).

Ports
  input  action          (7, or 6 for the 6-D reaching skill) in [-1, 1] (clipped)
  input  ee_pose         (7)  current ee pose [x, y, z, qw, qx, qy, qz] (EndEffectorPose)
  output ee_target_pose  (7)  latched target [x, y, z, qw, qx, qy, qz]
  output gripper_command (1)  finger angle command (rad), ramped over the policy step

At each policy tick (every `policy_period`, 20 Hz):
  p_target = p_current + a[0:3] / 25                      (m)
  R_target = exp([a[3:6] / 5]x) R_current                 (rotation vector in world, rad)
  finger_end = clip(finger_end + a[6] / 10, finger_range)   (7-D only; 6-D keeps the gripper)
The finger command then moves from its previous end value to finger_end in `gripper_substeps`
equal steps over the policy period (it reaches finger_end one sub-step before the next tick).
Both outputs are state outputs: reading them costs no Python call.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.systems.framework import LeafSystem

from hpc_drake.control.osc import POSE_SIZE, rotation_to_quat, validate_pose
from hpc_drake.robot import scene
from hpc_drake.robot.model import ARM_INSTANCE, EE_FRAME

POSITION_SCALE = 1.0 / 25.0  # m per unit action
ROTATION_SCALE = 1.0 / 5.0  # rad per unit action
GRIPPER_SCALE = 1.0 / 10.0  # rad per unit action
POLICY_PERIOD = 0.05  # s (20 Hz)


def pose_to_vector(X: RigidTransform) -> np.ndarray:
    """RigidTransform -> [x, y, z, qw, qx, qy, qz]."""
    return np.concatenate([X.translation(), rotation_to_quat(X.rotation().matrix())])


def vector_to_pose(pose) -> RigidTransform:
    pose = validate_pose(pose, "pose")
    return RigidTransform(Quaternion(pose[3:]), pose[:3])


def apply_action(pose: np.ndarray, action: np.ndarray) -> np.ndarray:
    """The target pose (7,) for current pose (7,) and a pose action (first 6 entries used)."""
    p = pose[:3] + POSITION_SCALE * action[:3]
    R = RotationMatrix(Quaternion(pose[3:] / np.linalg.norm(pose[3:])))
    w = ROTATION_SCALE * action[3:6]
    angle = float(np.linalg.norm(w))
    if angle > 1e-12:
        R = RotationMatrix(AngleAxis(angle, w / angle)) @ R  # world-frame pre-multiplication
    return np.concatenate([p, rotation_to_quat(R.matrix())])


def validate_action(action, size: int) -> np.ndarray:
    action = np.asarray(action, dtype=float)
    if action.shape != (size,):
        raise ValueError(f"action must have {size} entries, got shape {action.shape}")
    if not np.all(np.isfinite(action)):
        raise ValueError(f"action must be finite, got {action}")
    return np.clip(action, -1.0, 1.0)


class ActionToTarget(LeafSystem):
    """Latches the OSC target and ramps the finger command; see the module docstring."""

    def __init__(self, action_size: int = 7, policy_period: float = POLICY_PERIOD,
                 gripper_substeps: int = 5, finger_range=scene.FINGER_RANGE,
                 initial_finger: float = scene.READY_FINGER_ANGLE):
        super().__init__()
        if action_size not in (6, 7):
            raise ValueError(f"action_size must be 6 (pose only) or 7 (pose + gripper), got {action_size}")
        if not policy_period > 0:
            raise ValueError(f"policy_period must be > 0, got {policy_period}")
        if int(gripper_substeps) < 1:
            raise ValueError(f"gripper_substeps must be >= 1, got {gripper_substeps}")
        self.action_size = action_size
        self.policy_period = policy_period
        self._n = int(gripper_substeps)
        self._range = (float(finger_range[0]), float(finger_range[1]))
        self._initial_finger = float(np.clip(initial_finger, *self._range))

        self._action_port = self.DeclareVectorInputPort("action", action_size)
        self._pose_port = self.DeclareVectorInputPort("ee_pose", POSE_SIZE)
        identity = np.array([0, 0, 0, 1.0, 0, 0, 0])
        self._target = self.DeclareDiscreteState(identity)
        self._gripper = self.DeclareDiscreteState([self._initial_finger])
        # [finger_start, finger_end, sub-step counter]
        self._ramp = self.DeclareDiscreteState([self._initial_finger, self._initial_finger, 0.0])
        self.DeclareStateOutputPort("ee_target_pose", self._target)
        self.DeclareStateOutputPort("gripper_command", self._gripper)
        self.DeclarePeriodicDiscreteUpdateEvent(policy_period / self._n, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)

    def get_action_input_port(self):
        return self._action_port

    def _initialize(self, context, discrete_state):
        # target = current pose; gripper keeps its (default or reset) command; counter 0
        pose = self._pose_port.Eval(context)
        discrete_state.get_mutable_vector(self._target).SetFromVector(pose)
        g = context.get_discrete_state(self._gripper).GetAtIndex(0)
        discrete_state.get_mutable_vector(self._ramp).SetFromVector([g, g, 0.0])

    def _update(self, context, discrete_state):
        start, end, count = context.get_discrete_state(self._ramp).CopyToVector()
        k = int(round(count)) % self._n
        if k == 0:  # a policy tick: latch the new target from the action and current pose
            action = validate_action(self._action_port.Eval(context), self.action_size)
            discrete_state.get_mutable_vector(self._target).SetFromVector(
                apply_action(self._pose_port.Eval(context), action))
            start = end
            if self.action_size == 7:
                end = float(np.clip(end + GRIPPER_SCALE * action[6], *self._range))
        command = start + (end - start) * (k + 1) / self._n
        discrete_state.get_mutable_vector(self._gripper).SetFromVector([command])
        discrete_state.get_mutable_vector(self._ramp).SetFromVector([start, end, (k + 1) % self._n])

    def reset(self, context, ee_pose, finger_command: float) -> None:
        """Set this system's state in its `context`: target = ee_pose (7,) and finger command.

        The next periodic update is treated as a policy tick (counter 0).
        """
        pose = validate_pose(ee_pose, "ee_pose")
        g = float(np.clip(finger_command, *self._range))
        context.SetDiscreteState(self._target, pose)
        context.SetDiscreteState(self._gripper, [g])
        context.SetDiscreteState(self._ramp, [g, g, 0.0])
