"""EndEffectorPose: arm state -> ee pose [x, y, z, qw, qx, qy, qz] (forward kinematics)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from hpc_drake.control.osc import POSE_SIZE
from hpc_drake.robot.model import ARM_INSTANCE, EE_FRAME


class EndEffectorPose(LeafSystem):
    """input robot_state (12: arm q, v) -> output ee_pose (7). Owns a control-plant context.

    Evaluated lazily: in the station only ActionToTarget reads it, once per policy tick.
    """

    def __init__(self, plant, arm_instance_name: str = ARM_INSTANCE, ee_frame_name: str = EE_FRAME):
        super().__init__()
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._arm = plant.GetModelInstanceByName(arm_instance_name)
        self._ee = plant.GetFrameByName(ee_frame_name, self._arm)
        self._state_port = self.DeclareVectorInputPort("robot_state", 12)
        self.DeclareVectorOutputPort("ee_pose", POSE_SIZE, self._calc,
                                     {self.input_port_ticket(self._state_port.get_index())})

    def pose(self, q) -> np.ndarray:
        self._plant.SetPositions(self._context, self._arm, q)
        X = self._ee.CalcPoseInWorld(self._context)
        quat = X.rotation().ToQuaternion()
        wxyz = np.array([quat.w(), quat.x(), quat.y(), quat.z()])
        if wxyz[0] < 0:
            wxyz = -wxyz
        return np.concatenate([X.translation(), wxyz])

    def _calc(self, context, output):
        output.SetFromVector(self.pose(self._state_port.Eval(context)[:6]))
