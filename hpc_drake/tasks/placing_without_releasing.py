"""Placing over picking's skills (level 2, reaching + grasping): a hierarchy that lacks a skill.

Everything is placing's (start, reaching target, reward, time limit, success rule, features);
only the primitives differ: reaching and grasping, the skills picking composes, and no
releasing. Reaching carries the box to placing's place pose over the destination and holds it
there (4-5 cm above its rest height); grasping closes the fingers on a box and lifts it. The
motion missing is letting go, in states both skills know: the auxiliary primitive's case at its
plainest, a user with a hierarchy's skills and a new task that needs one more motion.

Measured with the fixed primitives (benchmarks/fixed_weights_without_releasing.py): constant
weights place at most 2 of 100 boxes, but letting go is not wholly missing: grasping, given a
box held that low, opens the hand to grasp it again (its gripper mean is negative there and
positive with the box raised 10-20 cm, --grasping-heights), so a switch from reaching to
grasping over the destination places about half of them, and a meta-policy can learn that.
"""

from __future__ import annotations

import numpy as np

from hpc_drake.robot import scene
from hpc_drake.tasks.placing import PlacingTask
from hpc_drake.tasks.spec import get_task

# "Over the destination", where a scripted release or a switch to grasping acts (the benchmark's
# and the tests' rule, not the task's success rule): the box centre within this much of the
# destination in xy, and within this much of its resting height.
OVER_DESTINATION_XY, OVER_DESTINATION_HEIGHT = 0.025, 0.06  # m, m


def box_over_destination(obs) -> bool:
    """Whether an observation of this task has the box over the destination (the two
    thresholds above)."""
    slices = get_task("placing_without_releasing").feature_slices
    obs = np.asarray(obs)
    box, destination = obs[slices["object_position"]], obs[slices["destination"]]
    return bool(np.linalg.norm(box[:2] - destination[:2]) < OVER_DESTINATION_XY
                and box[2] - scene.BOX_REST_Z < OVER_DESTINATION_HEIGHT)


# The scripted release (the measurement's oracle for the missing motion): over the destination a
# sure opening command, tanh^-1(-0.99) with std RELEASE_STD; elsewhere mean 0 with std FREE_STD,
# so that under eq. (2) it adds nothing.
RELEASE_STD, FREE_STD = 0.01, 1e3


def scripted_release(obs) -> tuple[np.ndarray, np.ndarray]:
    """obs -> the pre-tanh (mean, std) of an auxiliary over the gripper alone that opens the
    hand as fast as the action allows once the box is over the destination."""
    if box_over_destination(obs):
        return np.array([-np.arctanh(0.99)]), np.array([RELEASE_STD])
    return np.array([0.0]), np.array([FREE_STD])


class PlacingWithoutReleasingTask(PlacingTask):
    spec = get_task("placing_without_releasing")
