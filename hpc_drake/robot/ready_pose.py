"""The named ready pose: found by IK on the control plant (see scene.READY_EE_*)."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from hpc_drake.robot import scene
from hpc_drake.robot.kinematics import solve_ik
from hpc_drake.robot.model import ARM_INSTANCE, EE_FRAME, make_control_plant


def ready_ee_pose() -> RigidTransform:
    return RigidTransform(RollPitchYaw(*scene.READY_EE_RPY), scene.READY_EE_POSITION)


def compute_ready_q(X_WE: RigidTransform | None = None, seed=scene.READY_Q_SEED) -> np.ndarray:
    """Arm joint angles putting the ee frame at X_WE (default: the ready EE pose)."""
    plant = make_control_plant()
    context = plant.CreateDefaultContext()
    arm = plant.GetModelInstanceByName(ARM_INSTANCE)
    q, err = solve_ik(plant, context, arm, plant.GetFrameByName(EE_FRAME, arm),
                      X_WE if X_WE is not None else ready_ee_pose(), seed)
    if err > 1e-6:
        raise RuntimeError(f"IK for the ready pose did not converge (residual {err:.2e})")
    return q
