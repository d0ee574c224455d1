"""Small kinematics helpers on the control plant: EE pose, and damped least-squares IK."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable

from hpc_drake.rotations import rotation_error


def solve_ik(plant, context, arm, ee_frame, X_WE_target: RigidTransform, q0,
             iterations: int = 200, tol: float = 1e-7, damping: float = 1e-3):
    """Arm joint angles putting `ee_frame` at X_WE_target, from seed q0 (Newton, DLS).

    Returns (q, residual) where residual is the final |[rotation error; position error]|.
    Joint limits are respected by clipping each iterate.
    """
    lower = plant.GetPositionLowerLimits()[plant.GetJointByName("j1", arm).position_start():][:6]
    upper = plant.GetPositionUpperLimits()[plant.GetJointByName("j1", arm).position_start():][:6]
    v_start = plant.GetJointByName("j1", arm).velocity_start()
    q = np.array(q0, float)
    R_t = X_WE_target.rotation().matrix()
    p_t = X_WE_target.translation()
    err = np.inf
    for _ in range(iterations):
        plant.SetPositions(context, arm, q)
        X = ee_frame.CalcPoseInWorld(context)
        e = np.concatenate([rotation_error(R_t, X.rotation().matrix()), p_t - X.translation()])
        err = float(np.linalg.norm(e))
        if err < tol:
            break
        J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, ee_frame,
                                              np.zeros(3), plant.world_frame(),
                                              plant.world_frame())[:, v_start:v_start + 6]
        dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), e)
        dq *= min(1.0, 0.3 / max(np.abs(dq).max(), 1e-12))  # small steps: stay on one branch
        q = np.clip(q + dq, lower, upper)
    return wrap_continuous(q, lower, upper), err


def wrap_continuous(q, lower, upper):
    """Wrap the unbounded (continuous) joints into [-pi, pi)."""
    q = np.array(q, float)
    free = ~np.isfinite(lower) & ~np.isfinite(upper)
    q[free] = (q[free] + np.pi) % (2 * np.pi) - np.pi
    return q
