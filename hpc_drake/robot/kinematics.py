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


# A sampled pose this far beyond the bound is certainly out of reach: solve_ik's accepted
# residual (env IK_TOLERANCE, 1e-4) moves the wrist point by far less.
REACH_MARGIN = 1e-3  # m


class ReachBound:
    """An exact outer bound of the ee poses the arm can reach, to skip solve_ik on poses it
    cannot (200 Newton iterations each, ~30 ms, on a miss).

    The origins of joints 2..6 are a chain of rigid segments (a revolute joint's frames share
    their origin), and joint 2's origin turns about joint 1's axis at a fixed distance from it.
    So joint 6's origin (the wrist point, fixed in the ee frame) lies within `radius` = that
    distance + the segments' lengths of `center`, the point on joint 1's axis at joint 2's
    origin, whatever the joint angles and limits. A pose whose wrist point lies farther is
    unreachable; one that passes may still be (solve_ik decides).
    """

    def __init__(self, plant, arm, ee_frame):
        context = plant.CreateDefaultContext()
        joints = [plant.GetJointByName(f"j{i}", arm) for i in range(1, 7)]
        origins = [j.frame_on_child().CalcPoseInWorld(context).translation() for j in joints]
        j1_pose = joints[0].frame_on_parent().CalcPoseInWorld(context)
        axis = j1_pose.rotation().multiply(joints[0].revolute_axis())
        on_axis = j1_pose.translation()
        self.center = on_axis + axis * float(axis @ (origins[1] - on_axis))
        self.radius = float(np.linalg.norm(origins[1] - self.center)
                            + sum(np.linalg.norm(b - a) for a, b in zip(origins[1:-1], origins[2:])))
        self.wrist_in_ee = ee_frame.CalcPoseInWorld(context).inverse().multiply(origins[-1])

    def may_reach(self, position, rotation) -> bool:
        """False when the ee pose (position (3,), rotation matrix (3, 3)) is out of reach."""
        wrist = np.asarray(position, float) + np.asarray(rotation, float) @ self.wrist_in_ee
        return float(np.linalg.norm(wrist - self.center)) <= self.radius + REACH_MARGIN
