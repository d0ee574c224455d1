"""Appendix B features: one snapshot of the world -> a task's observation vector.

The same function builds the observation for the Drake feature system (which the compound
controllers read) and for the Gymnasium env, so the policy and the env never disagree.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from hpc_drake.rotations import rotation_from_6d, rotation_to_6d  # noqa: F401
from hpc_drake.tasks.spec import FEATURE_SIZES, TaskSpec, feature_slices


@dataclass
class Snapshot:
    """What the tasks need to know of the world at one instant (world frame, SI units)."""

    touch: bool
    ee_position: np.ndarray
    ee_rotation: np.ndarray
    finger_angle: float
    object_position: np.ndarray
    object_velocity: np.ndarray
    destination: np.ndarray
    reach_target_position: np.ndarray
    reach_target_rotation: np.ndarray
    # the box's orientation, a unit quaternion [w, x, y, z] (the free body's state)
    object_quaternion: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    # the destination marker's orientation, the same way (yawed only in placing_yawed)
    destination_quaternion: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))

    def feature(self, name: str) -> np.ndarray:
        if name not in _FEATURE_VALUES:
            raise ValueError(f"unknown feature {name!r}; known: {sorted(FEATURE_SIZES)}")
        return np.atleast_1d(np.asarray(_FEATURE_VALUES[name](self), dtype=float))


# feature name -> its value from a snapshot (a float or an array of the feature's size): the
# one definition of each feature, for Snapshot.feature and observation()
_FEATURE_VALUES = {
    "touch": lambda s: 1.0 if s.touch else 0.0,
    "finger_angle": lambda s: s.finger_angle,
    "ee_orientation": lambda s: rotation_to_6d(s.ee_rotation),
    "reach_target_orientation": lambda s: rotation_to_6d(s.reach_target_rotation),
    "ee_position": lambda s: s.ee_position,
    "object_position": lambda s: s.object_position,
    "destination": lambda s: s.destination,
    "reach_target_position": lambda s: s.reach_target_position,
    "object_yaw_in_hand": lambda s: _quarter_turn(box_yaw_in_hand(s)),
    "object_yaw_to_destination": lambda s: _quarter_turn(box_yaw_to_destination(s)),
}


def box_yaw(quaternion) -> float:
    """The yaw (rotation about world z, rad) of an orientation given as [w, x, y, z]."""
    w, x, y, z = np.asarray(quaternion, dtype=float)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def hand_yaw(ee_rotation) -> float:
    """The yaw of the hand: the direction of its x axis on the table (0 pointing down as R_DOWN)."""
    return float(np.arctan2(ee_rotation[1, 0], ee_rotation[0, 0]))


def box_yaw_in_hand(snap) -> float:
    """The box's yaw minus the hand's, wrapped to [-pi/4, pi/4): the square box looks the same
    every quarter turn, so this is how far the hand is turned from the nearest face-aligned grasp."""
    return _wrap_quarter(box_yaw(snap.object_quaternion) - hand_yaw(snap.ee_rotation))


def box_yaw_to_destination(snap) -> float:
    """The box's yaw minus the destination's, wrapped to [-pi/4, pi/4) as box_yaw_in_hand: how
    far the box is turned from the nearest yaw that fits the destination."""
    return _wrap_quarter(box_yaw(snap.object_quaternion) - box_yaw(snap.destination_quaternion))


def _wrap_quarter(delta: float) -> float:
    """`delta` (rad) wrapped to [-pi/4, pi/4): the square box looks the same every quarter turn."""
    return float((delta + np.pi / 4) % (np.pi / 2) - np.pi / 4)


def _quarter_turn(delta: float) -> np.ndarray:
    """(cos 4d, sin 4d): continuous across the wrap at +-pi/4 (4d turns once around)."""
    return np.array([np.cos(4.0 * delta), np.sin(4.0 * delta)])


@functools.lru_cache(maxsize=None)
def _layout(features: tuple[str, ...]):
    slices = feature_slices(features)
    return sum(FEATURE_SIZES[f] for f in features), tuple((_FEATURE_VALUES[f], slices[f]) for f in features)


def observation(spec: TaskSpec, snapshot: Snapshot) -> np.ndarray:
    """The task's observation: its features in Appendix B order, concatenated."""
    dim, layout = _layout(spec.features)
    obs = np.empty(dim)
    for value, sl in layout:  # filled in place: this runs twice per policy step
        obs[sl] = value(snapshot)
    return obs
