"""Operational-space controller (abr_control's law) for the Jaco2 arm, as a Drake LeafSystem.

Ports
  input  robot_state     (12) arm [q1..q6, v1..v6] (the plant's state output for the arm)
  input  ee_target_pose  (7)  target [x, y, z, qw, qx, qy, qz] of the ee frame in world
  output joint_torques   (6)  arm joint torques, held between controller ticks

Law (abr_control's, as the authors use it: docs/setup.md): with J the ee Jacobian (rows: linear
then angular velocity),
  Mx = (J M^-1 J^T)^-1        (pseudo-inverse when J M^-1 J^T is near singular)
  e  = [p - p_target ; -vec(q_target q^-1) sign(w)]   (abr's quaternion error)
  each block of e saturated at vmax*kv/gain (velocity limiting), then times its gain
  u  = -J^T Mx (gains*e + kv J v) - tau_g(q) + (I - J^T Jbar^T)(-kv M v),  Jbar = M^-1 J^T Mx
In Drake's convention M vdot + C = tau_g + tau, so holding against gravity is tau = -tau_g.
The law is evaluated by a periodic discrete update (zero-order hold) and clipped to the
effort limits. The controller owns a context of its own plant (the arm + hand alone).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem

from hpc_drake.robot.model import ARM_INSTANCE, EE_FRAME

POSE_SIZE = 7  # xyz + quaternion wxyz

# numpy's LAPACK gufuncs without np.linalg's Python wrappers: inside a simulation the plant
# evicts the CPU caches between controller ticks and the wrappers then cost ~40 us a call.
try:
    from numpy.linalg import _umath_linalg as _lapack

    def _solve(a, b):
        return _lapack.solve1(a, b, signature="dd->d")

    def _det(a):
        return _lapack.det(a, signature="d->d")
except (ImportError, AttributeError):  # a numpy without them: the public (slower) API
    _solve, _det = np.linalg.solve, np.linalg.det


@dataclass(frozen=True)
class OscGains:
    kp: float = 150.0  # position stiffness (1/s^2); the authors: 50, see the README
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


class OperationalSpaceController(LeafSystem):
    """abr_control's OSC over a control plant; see the module docstring for ports and law.

    `period` is the update period (s). The station runs it every
    station.DEFAULT_CONTROLLER_PERIOD (0.01 s, 100 Hz); this class's own default, 0.004 s
    (250 Hz), applies only where no period is given (the station always gives one)."""

    def __init__(self, plant, period: float = 0.004, gains: OscGains = OscGains(),
                 arm_instance_name: str = ARM_INSTANCE, ee_frame_name: str = EE_FRAME,
                 singular_det: float = 300.0, pinv_rcond: float = 5e-3):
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
        self._tau_min = -self._tau_max
        self.gains = gains
        self.period = period
        self._singular_det = singular_det
        self._pinv_rcond = pinv_rcond
        g = np.array([gains.kp] * 3 + [gains.ko] * 3)
        self._gains_vec = g
        # velocity limiting (abr): saturate |e| at vmax*kv/gain per block
        self._sat = np.array([gains.vmax_linear * gains.kv / gains.kp,
                              gains.vmax_angular * gains.kv / gains.ko])
        self._sat_floats = tuple(self._sat.tolist())
        self._eye = np.eye(6)
        self._zero3 = np.zeros(3)
        self._rows = np.array([3, 4, 5, 0, 1, 2])  # Drake's [angular; linear] -> [linear; angular]
        self.last_singular = False

        self._state_port = self.DeclareVectorInputPort("robot_state", 12)
        self._target_port = self.DeclareVectorInputPort("ee_target_pose", POSE_SIZE)
        self._torque_state = self.DeclareDiscreteState(6)
        self.DeclareStateOutputPort("joint_torques", self._torque_state)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)

    # ---- the law ---------------------------------------------------------------------------
    def compute_torques(self, robot_state: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Joint torques (6,) for arm state [q, v] (12,) and target pose (7,).

        Called at every controller tick (100 Hz in the station), so the scalar work (the
        quaternion error, the velocity limiting) is done on Python floats: numpy's per-call
        cost on 3- and 4-vectors was most of the law's time. Same operations, same order."""
        target = np.asarray(target, dtype=float)
        if target.shape != (POSE_SIZE,):
            validate_pose(target)  # raises, naming the shape
        px, py, pz, qw, qx, qy, qz = target.tolist()
        if not math.isfinite(px + py + pz + qw + qx + qy + qz):  # cheap check first
            validate_pose(target)  # the full message (raises unless a sum overflowed)
        n_t = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        if n_t < 1e-9:
            validate_pose(target)
        q, v = robot_state[:6], robot_state[6:]
        plant, ctx = self._plant, self._context
        plant.SetPositions(ctx, self._arm, q)
        vs = self._vs
        M = plant.CalcMassMatrix(ctx)[vs, vs]
        J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, self._ee, self._zero3,
                                              self._world, self._world)[self._rows, vs]
        # (rows reordered to [linear; angular] as abr orders them)
        tau_g = plant.CalcGravityGeneralizedForces(ctx)[vs]
        X = self._ee.CalcPoseInWorld(ctx)

        # task-space error e = x - x_target (abr), orientation from the quaternion difference
        x0, x1, x2 = X.translation().tolist()
        e0, e1, e2 = x0 - px, x1 - py, x2 - pz
        # q_err = q_target * conj(q): its vector part, sign-fixed to the short way round
        tw, tx, ty, tz = qw / n_t, qx / n_t, qy / n_t, qz / n_t
        w, x, y, z = X.rotation().ToQuaternion().wxyz().tolist()
        x, y, z = -x, -y, -z
        ew = tw * w - tx * x - ty * y - tz * z
        sign = 1.0 if ew < 0 else -1.0
        e3 = sign * (tw * x + tx * w + ty * z - tz * y)
        e4 = sign * (tw * y - tx * z + ty * w + tz * x)
        e5 = sign * (tw * z + tx * y - ty * x + tz * w)
        # velocity limiting: each block's norm saturated
        sat_p, sat_r = self._sat_floats
        n = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        if n > sat_p:
            f = sat_p / n
            e0, e1, e2 = e0 * f, e1 * f, e2 * f
        n = math.sqrt(e3 * e3 + e4 * e4 + e5 * e5)
        if n > sat_r:
            f = sat_r / n
            e3, e4, e5 = e3 * f, e4 * f, e5 * f
        u_task = self._gains_vec * np.array([e0, e1, e2, e3, e4, e5]) + self.gains.kv * (J @ v)

        # abr's near-singular test on det(J M^-1 J^T) = det(J)^2 / det(M)
        det_J = _det(J)
        self.last_singular = not det_J * det_J / _det(M) > self._singular_det
        if not self.last_singular:
            # J square and invertible: -J^T Mx u_task = -M J^-1 u_task exactly, and the
            # null-space filter (I - J^T Jbar^T) is exactly zero: one 6x6 solve.
            u = -M @ _solve(J, u_task) - tau_g
        else:  # near a singularity: abr's full law with the pseudo-inverse
            Minv_JT = np.linalg.solve(M, J.T)
            # damped inverse (rather than abr's pinv, which drops the weak directions and
            # left the arm stuck at the elbow/wrist singularities in the random-target test)
            Mx_inv = J @ Minv_JT
            Mx = np.linalg.inv(Mx_inv + self._pinv_rcond * np.trace(Mx_inv) / 6 * self._eye)
            u = -J.T @ (Mx @ u_task) - tau_g
            Jbar = Minv_JT @ Mx
            u += (self._eye - J.T @ Jbar.T) @ (-self.gains.kv * (M @ v))
        # clipped to the effort limits (np.clip's Python wrapper costs more than the law's arithmetic)
        np.minimum(np.maximum(u, self._tau_min, out=u), self._tau_max, out=u)
        return u

    def _update(self, context, discrete_state):
        discrete_state.set_value(self.compute_torques(self._state_port.Eval(context),
                                                      self._target_port.Eval(context)))

    # ---- resets ------------------------------------------------------------------------------
    def reset(self, context) -> None:
        """Recompute the held torques from the current inputs (after setting a new state)."""
        torques = self.compute_torques(self._state_port.Eval(context), self._target_port.Eval(context))
        context.SetDiscreteState(self._torque_state, torques)

    @property
    def torque_limits(self) -> np.ndarray:
        return self._tau_max.copy()
