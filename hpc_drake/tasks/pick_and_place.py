"""Pick-and-place (level 3, picking + placing): sparse, +20 on the pick, +180 on the place.

The pick is the box in the hand and off the table (base.is_lifted), not picking's 7 cm lift:
placing carries the box low, 3 cm above the table.

The reaching target follows the stage: the pre-grasp pose until the box is lifted, then the
placing pose above the destination. The hand starts near the ready pose.

Its rewards, start and time limit beside the paper's, and why they differ: docs/paper.md,
section Pick-and-place.
"""

from __future__ import annotations

import numpy as np

from hpc_drake.robot import scene
from hpc_drake.tasks.base import (R_DOWN, EpisodeStart, StepOutcome, Task, grasp_ee_position, is_lifted,
                                  random_rotation_near, sample_box_xy, sample_destination)
from hpc_drake.tasks.picking import pregrasp_target
from hpc_drake.tasks.placing import place_target
from hpc_drake.tasks.releasing import misplaced, placed
from hpc_drake.tasks.spec import get_task

MAX_STEPS = 400
START_POSITION_NOISE = 0.05  # m around the ready ee position
MAX_TILT = 0.2  # rad
PICK_REWARD, PLACE_REWARD = 20.0, 180.0
# Shaping (reward_shaping=True): potential -SHAPING_SCALE x (box to destination, plus the ee to
# its grasp pose until the box is lifted)
SHAPING_SCALE = 20.0


class PickAndPlaceTask(Task):
    spec = get_task("pick_and_place")
    max_steps = MAX_STEPS
    success_bonus = PLACE_REWARD

    def sample_start(self, rng):
        ee = np.asarray(scene.READY_EE_POSITION) + rng.uniform(-1, 1, 3) * START_POSITION_NOISE
        return EpisodeStart(ee_position=ee, ee_rotation=random_rotation_near(R_DOWN, MAX_TILT, rng),
                            box_position=np.array([*sample_box_xy(rng), scene.BOX_REST_Z]),
                            destination=sample_destination(rng))

    def reach_target(self, snap, fixed_position, fixed_rotation):
        if is_lifted(snap.object_position, snap.touch):
            return place_target(snap)
        return pregrasp_target(snap.object_position)

    def potential(self, snap) -> float:
        distance = float(np.linalg.norm(snap.object_position - snap.destination))
        if not is_lifted(snap.object_position, snap.touch):
            distance += float(np.linalg.norm(snap.ee_position - grasp_ee_position(snap.object_position)))
        return -SHAPING_SCALE * distance

    def begin(self, snapshot):
        self.picked = False
        super().begin(snapshot)

    def evaluate(self, snap):
        lift = self.lift_height(snap)
        info = {"picked": self.picked, "lift": lift}
        reward = 0.0
        if not self.picked and is_lifted(snap.object_position, snap.touch):
            self.picked = info["picked"] = True
            reward = PICK_REWARD
        if self.picked and placed(snap):
            return StepOutcome(reward + self.success_reward(), True, True, info)
        if self.picked and misplaced(snap):
            info["failure"] = "misplaced"  # let go and at rest off the destination (or off the table)
            return StepOutcome(reward + self.failure_penalty, True, False, info)
        return StepOutcome(reward, False, False, info)


class PickAndPlaceLevel1Task(PickAndPlaceTask):
    """The same task (start, reach rule, rewards, success) for the meta-policy that composes
    reaching, grasping and releasing directly (the paper's level-1-direct comparison)."""

    spec = get_task("pick_and_place_level1")
