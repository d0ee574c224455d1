"""Appendix B features: one snapshot of the world -> a task's observation vector.

The same function builds the observation for the Drake feature system (which the compound
controllers read) and for the Gymnasium env, so the policy and the env never disagree.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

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
}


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
