"""Picking (level 2, reaching + grasping): grasping from farther away.

Its reaching target is rule-based: a pre-grasp pose PREGRASP_HEIGHT above the grasp pose.
"""

from __future__ import annotations

from hpc_drake.tasks.base import R_DOWN, grasp_ee_position
from hpc_drake.tasks.grasping import GraspingTask
from hpc_drake.tasks.spec import get_task

MAX_STEPS = 200
START_RADIUS_LOW, START_RADIUS_HIGH = 0.15, 0.35  # m from the grasp pose
MAX_TILT = 0.5  # rad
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
