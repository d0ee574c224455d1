"""Operational-space controller (abr_control's law) for the Jaco2 arm, as a Drake LeafSystem.

Ports
  input  robot_state     (12) arm [q1..q6, v1..v6] (the plant's state output for the arm)
  input  ee_target_pose  (7)  target [x, y, z, qw, qx, qy, qz] of the ee frame in world
  output joint_torques   (6)  arm joint torques, held between controller ticks

Law (paper-setup-facts.md): with J the ee Jacobian (rows: linear then angular velocity),
  Mx = (J M^-1 J^T)^-1        (pseudo-inverse when J M^-1 J^T is near singular)
  e  = [p - p_target ; -vec(q_target q^-1) sign(w)]   (abr's quaternion error)
  each block of e saturated at vmax*kv/gain (velocity limiting), then times its gain
  u  = -J^T Mx (gains*e + kv J v) - tau_g(q) + (I - J^T Jbar^T)(-kv M v),  Jbar = M^-1 J^T Mx
In Drake's convention M vdot + C = tau_g + tau, so holding against gravity is tau = -tau_g.
The law is evaluated by a periodic discrete update (zero-order hold) and clipped to the
effort limits. The controller owns a context of its own plant (the arm + hand alone).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem

from hpc_drake.robot.model import ARM_INSTANCE, EE_FRAME

POSE_SIZE = 7  # xyz + quaternion wxyz


@dataclass(frozen=True)
class OscGains:
    kp: float = 50.0  # position stiffness (1/s^2)
    ko: float = 180.0  # orientation stiffness on abr's quaternion-vector error
    kv: float = 20.0  # task-space damping (1/s), also the null-space damping
    vmax_linear: float = 0.4  # m/s
    vmax_angular: float = 1.05  # rad/s


def validate_pose(pose, what: str = "ee_target_pose") -> np.ndarray:
    """A finite 7-vector [xyz, quaternion wxyz] with a non-zero quaternion, normalised."""
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (POSE_SIZE,):
        raise ValueError(f"{what} must have 7 numbers [x, y, z, qw, qx, qy, qz], got shape {pose.shape}")
    if not np.all(np.isfinite(pose)):
        raise ValueError(f"{what} must be finite, got {pose}")
    norm = np.linalg.norm(pose[3:])
    if norm < 1e-9:
        raise ValueError(f"{what} quaternion must be non-zero, got {pose[3:]}")
    out = pose.copy()
    out[3:] /= norm
    return out


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions [w, x, y, z]."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def rotation_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion [w, x, y, z] (w >= 0)."""
    from pydrake.math import RotationMatrix

    q = RotationMatrix(R).ToQuaternion()
    wxyz = np.array([q.w(), q.x(), q.y(), q.z()])
    return wxyz if wxyz[0] >= 0 else -wxyz


class OperationalSpaceController(LeafSystem):
    """abr_control's OSC over a control plant; see the module docstring for ports and law."""

    def __init__(self, plant, period: float = 0.004, gains: OscGains = OscGains(),
                 arm_instance_name: str = ARM_INSTANCE, ee_frame_name: str = EE_FRAME,
                 singular_det: float = 1e-3, pinv_rcond: float = 5e-3):
        super().__init__()
        if not period > 0:
            raise ValueError(f"controller period must be > 0, got {period}")
        self._plant = plant
        self._context = plant.CreateDefaultContext()  # our own: never the simulated plant's
        self._arm = plant.GetModelInstanceByName(arm_instance_name)
        self._ee = plant.GetFrameByName(ee_frame_name, self._arm)
        self._world = plant.world_frame()
        self._nq = plant.num_positions(self._arm)
        if self._nq != 6 or plant.num_velocities(self._arm) != 6:
            raise ValueError(f"{arm_instance_name} must have 6 positions and velocities")
        start = plant.GetJointByName("j1", self._arm).velocity_start()
        self._vs = slice(start, start + 6)
        # Effort limits, in joint order, read once from the actuators (actuation matrix map).
        B = plant.MakeActuationMatrix()[self._vs]  # (6, nu): arm velocities <- actuators
        limits = plant.GetEffortUpperLimits()
        self._tau_max = np.abs(B) @ limits
        self.gains = gains
        self.period = period
        self._singular_det = singular_det
        self._pinv_rcond = pinv_rcond
        g = np.array([gains.kp] * 3 + [gains.ko] * 3)
        self._gains_vec = g
        # velocity limiting (abr): saturate |e| at vmax*kv/gain per block
        self._sat = np.array([gains.vmax_linear * gains.kv / gains.kp,
                              gains.vmax_angular * gains.kv / gains.ko])
        self._eye = np.eye(6)

        self._state_port = self.DeclareVectorInputPort("robot_state", 12)
        self._target_port = self.DeclareVectorInputPort("ee_target_pose", POSE_SIZE)
        self._torque_state = self.DeclareDiscreteState(6)
        self.DeclareStateOutputPort("joint_torques", self._torque_state)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)

    # ---- the law ---------------------------------------------------------------------------
    def compute_torques(self, robot_state: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Joint torques (6,) for arm state [q, v] (12,) and target pose (7,)."""
        target = validate_pose(target)
        q, v = robot_state[:6], robot_state[6:]
        plant, ctx = self._plant, self._context
        plant.SetPositions(ctx, self._arm, q)
        vs = self._vs
        M = plant.CalcMassMatrix(ctx)[vs, vs]
        Jw = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, self._ee, np.zeros(3),
                                               self._world, self._world)[:, vs]
        J = np.vstack([Jw[3:], Jw[:3]])  # rows [linear; angular] as abr orders them
        tau_g = plant.CalcGravityGeneralizedForces(ctx)[vs]
        X = self._ee.CalcPoseInWorld(ctx)

        # task-space error e = x - x_target (abr), orientation from the quaternion difference
        e = np.empty(6)
        e[:3] = X.translation() - target[:3]
        quat = X.rotation().ToQuaternion()
        q_err = quat_multiply(target[3:], np.array([quat.w(), -quat.x(), -quat.y(), -quat.z()]))
        e[3:] = -q_err[1:] * (1.0 if q_err[0] >= 0 else -1.0)
        for k, block in enumerate((slice(0, 3), slice(3, 6))):  # velocity limiting
            n = np.linalg.norm(e[block])
            if n > self._sat[k]:
                e[block] *= self._sat[k] / n

        Minv_JT = np.linalg.solve(M, J.T)
        Mx_inv = J @ Minv_JT
        if abs(np.linalg.det(Mx_inv)) > self._singular_det:
            Mx = np.linalg.inv(Mx_inv)
        else:  # near a singularity: damp the ill-conditioned directions out
            Mx = np.linalg.pinv(Mx_inv, rcond=self._pinv_rcond)
        u_task = self._gains_vec * e + self.gains.kv * (J @ v)
        u = -J.T @ (Mx @ u_task) - tau_g
        # null-space damping: (I - J^T Jbar^T)(-kv M v), Jbar = M^-1 J^T Mx
        Jbar = Minv_JT @ Mx
        u += (self._eye - J.T @ Jbar.T) @ (-self.gains.kv * (M @ v))
        return np.clip(u, -self._tau_max, self._tau_max)

    def _update(self, context, discrete_state):
        state = self._state_port.Eval(context)
        target = self._target_port.Eval(context)
        discrete_state.get_mutable_vector(self._torque_state).SetFromVector(
            self.compute_torques(state, target))

    # ---- resets ------------------------------------------------------------------------------
    def reset(self, context) -> None:
        """Recompute the held torques from the current inputs (after setting a new state)."""
        torques = self.compute_torques(self._state_port.Eval(context), self._target_port.Eval(context))
        context.SetDiscreteState(self._torque_state, torques)

    @property
    def torque_limits(self) -> np.ndarray:
        return self._tau_max.copy()
