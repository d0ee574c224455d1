"""The task structure: each task's features (Appendix B order), action dims and children.

This is the one home of the hierarchy. Level 1 tasks are flat skills; a compound task
lists its primitives (children), which are level-1 skills or compound tasks themselves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Feature name -> size. Orientations use the continuous 6-D representation (the first two
# columns of the rotation matrix, Zhou et al. 2019): no wrap-around jump anywhere, unlike
# roll-pitch-yaw or a rotation vector, and no sign ambiguity, unlike a quaternion.
FEATURE_SIZES: dict[str, int] = {
    "touch": 1,  # i_E
    "ee_position": 3,  # p_E
    "ee_orientation": 6,  # q_E
    "finger_angle": 1,  # theta_g
    "object_position": 3,  # p_obj
    "destination": 3,  # p_d
    "reach_target_position": 3,  # p_r
    "reach_target_orientation": 6,  # q_r
    # not in Appendix B: the box's yaw relative to the hand's, d, as (cos 4d, sin 4d): continuous,
    # and the same for the four yaws of the square box that look alike (tasks.picking_yawed)
    "object_yaw_in_hand": 2,
    # not in Appendix B either: the box's yaw relative to the destination's, the same way
    # (tasks.placing_yawed)
    "object_yaw_to_destination": 2,
}

# Feature name -> (low, high) for the observation space: orientations are unit columns,
# positions lie well inside +-POSITION_BOUND of the robot base.
POSITION_BOUND = 5.0  # m
FEATURE_BOUNDS: dict[str, tuple[float, float]] = {
    "touch": (0.0, 1.0),
    "ee_position": (-POSITION_BOUND, POSITION_BOUND),
    "ee_orientation": (-1.0, 1.0),
    "finger_angle": (0.0, 2.0),  # the finger joint limits
    "object_position": (-POSITION_BOUND, POSITION_BOUND),
    "destination": (-POSITION_BOUND, POSITION_BOUND),
    "reach_target_position": (-POSITION_BOUND, POSITION_BOUND),
    "reach_target_orientation": (-1.0, 1.0),
    "object_yaw_in_hand": (-1.0, 1.0),
    "object_yaw_to_destination": (-1.0, 1.0),
}

ACTION_NAMES: tuple[str, ...] = ("dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper")
POSE_ACTIONS = ACTION_NAMES[:6]


@dataclass(frozen=True)
class TaskSpec:
    name: str
    level: int
    features: tuple[str, ...]
    action_names: tuple[str, ...]
    children: tuple[str, ...] = ()

    @property
    def observation_dim(self) -> int:
        return sum(FEATURE_SIZES[f] for f in self.features)

    @property
    def action_dim(self) -> int:
        return len(self.action_names)

    @property
    def feature_slices(self) -> dict[str, slice]:
        return feature_slices(self.features)

    def observation_bounds(self):
        """(low, high) arrays of the observation space, feature by feature."""
        low = [FEATURE_BOUNDS[f][0] for f in self.features for _ in range(FEATURE_SIZES[f])]
        high = [FEATURE_BOUNDS[f][1] for f in self.features for _ in range(FEATURE_SIZES[f])]
        return low, high

    @property
    def is_compound(self) -> bool:
        return bool(self.children)


def feature_slices(features: tuple[str, ...] | list[str]) -> dict[str, slice]:
    """Feature name -> slice of the observation vector that lists `features` in order."""
    slices, start = {}, 0
    for name in features:
        if name not in FEATURE_SIZES:
            raise ValueError(f"unknown feature {name!r}; known: {sorted(FEATURE_SIZES)}")
        slices[name] = slice(start, start + FEATURE_SIZES[name])
        start += FEATURE_SIZES[name]
    return slices


_COMMON = ("touch", "ee_position", "ee_orientation", "finger_angle", "object_position")
_TARGET = ("reach_target_position", "reach_target_orientation")

TASKS: dict[str, TaskSpec] = {
    spec.name: spec
    for spec in (
        TaskSpec("reaching", 1, ("ee_position", "ee_orientation") + _TARGET, POSE_ACTIONS),
        TaskSpec("grasping", 1, _COMMON, ACTION_NAMES),
        TaskSpec("releasing", 1, _COMMON + ("destination",), ACTION_NAMES),
        TaskSpec("picking", 2, _COMMON + _TARGET, ACTION_NAMES, ("reaching", "grasping")),
        TaskSpec("placing", 2, _COMMON + ("destination",) + _TARGET, ACTION_NAMES, ("reaching", "releasing")),
        TaskSpec("pick_and_place", 3, _COMMON + ("destination",) + _TARGET, ACTION_NAMES, ("picking", "placing")),
        # the paper's comparison: pick-and-place composed from the level-1 skills directly, one
        # meta-policy over all three (no picking/placing level in between)
        TaskSpec("pick_and_place_level1", 2, _COMMON + ("destination",) + _TARGET, ACTION_NAMES,
                 ("reaching", "grasping", "releasing")),
        # picking a yawed box with a face-aligned grasp (tasks.picking_yawed): a variant its level-1
        # skills were not trained for; its one extra feature, object_yaw_in_hand, is for the
        # meta-policy and an auxiliary primitive (the children's sievers leave it out)
        TaskSpec("picking_yawed", 2, _COMMON + ("object_yaw_in_hand",) + _TARGET, ACTION_NAMES,
                 ("reaching", "grasping")),
        # placing the box turned to a yawed destination (tasks.placing_yawed): the same for
        # placing, its extra feature object_yaw_to_destination where picking_yawed has its own
        TaskSpec("placing_yawed", 2, _COMMON + ("destination", "object_yaw_to_destination") + _TARGET,
                 ACTION_NAMES, ("reaching", "releasing")),
        # placing into a bin whose walls rise above what reaching carries the box at
        # (tasks.placing_bin): placing's features (the bin stands around the destination)
        TaskSpec("placing_bin", 2, _COMMON + ("destination",) + _TARGET, ACTION_NAMES, ("reaching", "releasing")),
        # placing over picking's skills (tasks.placing_without_releasing): placing's task and
        # features, but the hierarchy has no releasing skill (grasping lets go where it would regrasp)
        TaskSpec("placing_without_releasing", 2, _COMMON + ("destination",) + _TARGET, ACTION_NAMES,
                 ("reaching", "grasping")),
    )
}


def get_task(name: str) -> TaskSpec:
    """The TaskSpec called `name`; a clear error for an unknown one."""
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; known tasks: {list(TASKS)}") from None


def feature_indices(features_in, features_out) -> np.ndarray:
    """Where `features_out` (each a name of `features_in`) lie in an observation that lists
    `features_in` in order: the index array a siever selects with."""
    slices = feature_slices(tuple(features_in))
    return np.concatenate([np.arange(slices[f].start, slices[f].stop) for f in features_out])


def action_indices(child: str, parent: str) -> list[int]:
    """Which dims of `parent`'s action the child task's action covers, in the child's order."""
    parent_names = get_task(parent).action_names
    return [parent_names.index(a) for a in get_task(child).action_names]


def action_subset_indices(task: str, names, what: str = "action names") -> list[int]:
    """Indices in `task`'s action of `names`, a non-empty selection of its action names in the
    task's order (e.g. an auxiliary primitive's dims): ValueError naming `what` otherwise."""
    action_names = get_task(task).action_names
    names = list(names)
    unknown = [n for n in names if n not in action_names]
    if not names or unknown or len(set(names)) != len(names):
        problem = "is empty" if not names else (f"names {unknown}, not actions of {task!r}" if unknown
                                                 else "repeats a name")
        raise ValueError(f"{what} {names} {problem}: give some of {list(action_names)}, in that order")
    indices = [action_names.index(n) for n in names]
    if indices != sorted(indices):
        raise ValueError(f"{what} {names} are not in {task!r}'s order {list(action_names)}")
    return indices
