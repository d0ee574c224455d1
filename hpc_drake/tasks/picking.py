"""Picking (level 2, reaching + grasping): grasping from farther away, the hand turned away.

Reward and success are grasping's, its dense terms scaled by DENSE_SCALE. The hand starts
START_RADIUS_LOW..START_RADIUS_HIGH from the grasp pose (never below it; starts the arm cannot
reach are resampled by the env), tilted up to MAX_TILT from pointing down: where grasping
alone mostly fails, so that the task needs both primitives (measured with fixed weights:
training/eval/fixed_weights_picking.json, benchmarks/fixed_weights.py).

Its reaching target is rule-based: a pre-grasp pose PREGRASP_HEIGHT above the grasp pose,
pointing down.

These choices beside the paper's picking, and why: docs/paper.md, section Picking.
"""

from __future__ import annotations

from hpc_drake.tasks.base import R_DOWN, grasp_ee_position
from hpc_drake.tasks.grasping import GraspingTask
from hpc_drake.tasks.spec import get_task

MAX_STEPS = 200
START_RADIUS_LOW, START_RADIUS_HIGH = 0.45, 0.65  # m from the grasp pose
MAX_TILT = 1.2  # rad
PREGRASP_HEIGHT = 0.12  # m above the grasp pose: one of grasping's own starts (robot.grasp.APPROACH_HEIGHT says why not 0.10)
DENSE_SCALE = 0.1  # grasping's dense terms at a smaller scale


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
