"""Picking (level 2, reaching + grasping): grasping from farther away, the hand turned away.

The paper's picking is grasping "except for its initial pose, as it starts farther away from
the object"; grasping starts within 0.15 m of the grasp pose (the paper: of the object) and
within 0.3 rad of pointing down. Picking starts where grasping alone mostly fails, so that
the task needs both primitives: the hand START_RADIUS_LOW..START_RADIUS_HIGH from the grasp
pose (never below it; starts the arm cannot reach are resampled by the env) and tilted up to
MAX_TILT from pointing down, which reaching has to undo on the way to the pre-grasp pose.
Measured with the shipped level-1 primitives over 100 held-out episodes
(training/eval/fixed_weights_picking.json, benchmarks/fixed_weights.py): all-grasping
weights succeed in a minority of episodes, all-reaching never (it has no gripper action),
and the scripted switch from reaching to grasping at 0.15 m in nearly all. The earlier
starts (0.15-0.35 m, 0.5 rad) were solved by all-grasping weights 0.97 of the time, and the
meta-policy learned to give reaching no weight at all.

Its reaching target is rule-based: a pre-grasp pose PREGRASP_HEIGHT above the grasp pose.
"""

from __future__ import annotations

from hpc_drake.tasks.base import R_DOWN, grasp_ee_position
from hpc_drake.tasks.grasping import GraspingTask
from hpc_drake.tasks.spec import get_task

MAX_STEPS = 200
START_RADIUS_LOW, START_RADIUS_HIGH = 0.45, 0.65  # m from the grasp pose
MAX_TILT = 1.2  # rad
PREGRASP_HEIGHT = 0.12  # m above the grasp pose (the authors' 0.12 m pre-grasp distance)
DENSE_SCALE = 0.1  # grasping's dense terms at a smaller scale, as the authors


def pregrasp_target(object_position):
    return grasp_ee_position(object_position) + [0.0, 0.0, PREGRASP_HEIGHT], R_DOWN


class PickingTask(GraspingTask):
    spec = get_task("picking")
    max_steps = MAX_STEPS
    start_radius = (START_RADIUS_LOW, START_RADIUS_HIGH)
    start_tilt = MAX_TILT
    dense_scale = DENSE_SCALE

    def reach_target(self, snap, fixed_position, fixed_rotation):
        return pregrasp_target(snap.object_position)
