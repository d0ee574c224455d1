"""Rotation maths, in one place: the 6-D orientation features, rotation vectors and angles,
the tool axis error, quaternions, random tilts.

The batched functions take (..., 3, 3) / (..., 6) arrays; a single rotation takes a fast path
in Python floats (same maths). They are written with plain arithmetic: np.cross and
np.linalg.norm cost tens of microseconds each on small arrays, and the scripted policies call
these several times per policy step.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RotationMatrix

WORLD_DOWN = np.array([0.0, 0.0, -1.0])


def rotation_to_6d(rotation: np.ndarray) -> np.ndarray:
    """The first two columns of a rotation matrix, column after column (6 numbers)."""
    rotation = np.asarray(rotation, dtype=float)
    return np.concatenate([rotation[:, 0], rotation[:, 1]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (3)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def row_norm(x: np.ndarray, keepdims: bool = True) -> np.ndarray:
    """The Euclidean norm over the last axis."""
    return np.sqrt(np.sum(x * x, axis=-1, keepdims=keepdims))


def rotation_from_6d(six: np.ndarray) -> np.ndarray:
    """(..., 6) = [R[:, 0], R[:, 1]] -> (..., 3, 3) rotation matrix (Gram-Schmidt)."""
    six = np.asarray(six, dtype=float)
    if six.ndim == 1:
        return np.array(_rotation_from_6d_single(*six.tolist()))
    c0, c1 = six[..., 0:3], six[..., 3:6]
    r0 = c0 / row_norm(c0)
    c1 = c1 - np.sum(r0 * c1, axis=-1, keepdims=True) * r0
    r1 = c1 / row_norm(c1)
    return np.stack([r0, r1, cross(r0, r1)], axis=-1)


def _rotation_from_6d_single(a0, a1, a2, b0, b1, b2):
    """One observation's rotation, in Python floats (the 1-D fast path; same maths)."""
    n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    a0, a1, a2 = a0 / n, a1 / n, a2 / n
    d = a0 * b0 + a1 * b1 + a2 * b2
    b0, b1, b2 = b0 - d * a0, b1 - d * a1, b2 - d * a2
    n = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
    b0, b1, b2 = b0 / n, b1 / n, b2 / n
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    return [[a0, b0, c0], [a1, b1, c1], [a2, b2, c2]]


def _rotation_vector_single(m) -> list[float]:
    """One rotation (nested lists) -> rotation vector, Shepperd's method in Python floats."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
    trace = m00 + m11 + m22
    best = max(trace, m00, m11, m22)
    s = math.sqrt(max(1.0 + 2.0 * best - trace, 1e-12))
    if best == trace:
        w, x, y, z = s / 2, (m21 - m12) / (2 * s), (m02 - m20) / (2 * s), (m10 - m01) / (2 * s)
    elif best == m00:
        w, x, y, z = (m21 - m12) / (2 * s), s / 2, (m01 + m10) / (2 * s), (m02 + m20) / (2 * s)
    elif best == m11:
        w, x, y, z = (m02 - m20) / (2 * s), (m01 + m10) / (2 * s), s / 2, (m12 + m21) / (2 * s)
    else:
        w, x, y, z = (m10 - m01) / (2 * s), (m02 + m20) / (2 * s), (m12 + m21) / (2 * s), s / 2
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    sin_half = math.sqrt(x * x + y * y + z * z)
    if sin_half <= 1e-12:
        return [2.0 * x, 2.0 * y, 2.0 * z]
    scale = 2.0 * math.atan2(sin_half, w) / sin_half
    return [x * scale, y * scale, z * scale]


def rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation -> (..., 3) rotation vector (axis * angle, angle in [0, pi])."""
    rotation = np.asarray(rotation, dtype=float)
    if rotation.ndim == 2:
        return np.array(_rotation_vector_single(rotation.tolist()))
    # Via the quaternion (Shepperd's method: divide by the largest of 4 candidates).
    m = rotation
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    candidates = np.stack([trace, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], axis=-1)
    choice = np.argmax(candidates, axis=-1)
    q = np.empty(m.shape[:-2] + (4,))  # (w, x, y, z)
    s = np.sqrt(np.maximum(1.0 + 2.0 * np.take_along_axis(candidates, choice[..., None], -1)[..., 0] - trace, 1e-12))
    qw = [s / 2, (m[..., 2, 1] - m[..., 1, 2]) / (2 * s), (m[..., 0, 2] - m[..., 2, 0]) / (2 * s),
          (m[..., 1, 0] - m[..., 0, 1]) / (2 * s)]
    qx = [(m[..., 2, 1] - m[..., 1, 2]) / (2 * s), s / 2, (m[..., 0, 1] + m[..., 1, 0]) / (2 * s),
          (m[..., 0, 2] + m[..., 2, 0]) / (2 * s)]
    qy = [(m[..., 0, 2] - m[..., 2, 0]) / (2 * s), (m[..., 0, 1] + m[..., 1, 0]) / (2 * s), s / 2,
          (m[..., 1, 2] + m[..., 2, 1]) / (2 * s)]
    qz = [(m[..., 1, 0] - m[..., 0, 1]) / (2 * s), (m[..., 0, 2] + m[..., 2, 0]) / (2 * s),
          (m[..., 1, 2] + m[..., 2, 1]) / (2 * s), s / 2]
    for k, rows in enumerate((qw, qx, qy, qz)):
        q[..., k] = np.choose(choice, rows)
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)  # w >= 0: angle in [0, pi]
    vec = q[..., 1:]
    sin_half = row_norm(vec)
    angle = 2.0 * np.arctan2(sin_half, q[..., :1])
    # angle / sin(angle/2) -> 2 as the angle -> 0
    scale = np.where(sin_half > 1e-12, angle / np.maximum(sin_half, 1e-12), 2.0)
    return vec * scale


def orientation_error(current_6d: np.ndarray, target_6d: np.ndarray) -> np.ndarray:
    """World-frame rotation vector of R_target R_current^T (rotates current onto target)."""
    r_cur, r_tgt = rotation_from_6d(current_6d), rotation_from_6d(target_6d)
    return rotation_vector(r_tgt @ np.swapaxes(r_cur, -1, -2))


def _tool_axis_error_single(six, target_axis) -> np.ndarray:
    rotation = _rotation_from_6d_single(*six.tolist())
    z0, z1, z2 = rotation[0][2], rotation[1][2], rotation[2][2]
    t0, t1, t2 = (float(v) for v in target_axis)
    a0, a1, a2 = z1 * t2 - z2 * t1, z2 * t0 - z0 * t2, z0 * t1 - z1 * t0
    sin = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    angle = math.atan2(sin, z0 * t0 + z1 * t1 + z2 * t2)
    if sin > 1e-9:
        return np.array([a0 / sin * angle, a1 / sin * angle, a2 / sin * angle])
    return np.array([rotation[0][0] * angle, rotation[1][0] * angle, rotation[2][0] * angle])


def tool_axis_error(current_6d: np.ndarray, target_axis: np.ndarray = WORLD_DOWN) -> np.ndarray:
    """World-frame rotation vector of the smallest rotation taking the EE z axis to target_axis.

    The yaw about the tool axis is left free (the observation holds no object orientation).
    """
    current_6d = np.asarray(current_6d, dtype=float)
    if current_6d.ndim == 1:
        return _tool_axis_error_single(current_6d, target_axis)
    rotation = rotation_from_6d(current_6d)
    z = rotation[..., :, 2]
    target = np.broadcast_to(target_axis, z.shape)
    axis = cross(z, target)
    sin = row_norm(axis)
    cos = np.sum(z * target, axis=-1, keepdims=True)
    angle = np.arctan2(sin, cos)
    # antiparallel (sin ~ 0, cos < 0): any axis perpendicular to z; take the EE x axis
    unit = np.where(sin > 1e-9, axis / np.maximum(sin, 1e-9), rotation[..., :, 0])
    return unit * angle


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """The angle (rad) of the rotation between two rotation matrices."""
    cos = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


def random_rotation_near(R: np.ndarray, max_angle: float, rng: np.random.Generator) -> np.ndarray:
    """R tilted by a uniformly random axis and an angle uniform in [0, max_angle]."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(0.0, max_angle)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    tilt = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    return tilt @ R


def rotation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """World-frame rotation vector w with exp([w]x) R = R_target."""
    angle_axis = RotationMatrix(R_target @ R.T).ToAngleAxis()
    return angle_axis.angle() * angle_axis.axis()


def rotation_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion [w, x, y, z] (w >= 0)."""
    q = RotationMatrix(R).ToQuaternion()
    wxyz = np.array([q.w(), q.x(), q.y(), q.z()])
    return wxyz if wxyz[0] >= 0 else -wxyz
