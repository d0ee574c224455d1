"""Picking a yawed box with a face-aligned grasp (level 2, reaching + grasping): a variant the
fixed primitives miss.

Everything is picking's (start, reaching target, reward terms, time limit) except:
  - the box starts yawed uniformly in [-MAX_YAW, MAX_YAW] about the vertical (MAX_YAW = 45 deg:
    the box is square in plan, so that is every yaw it can have, up to its quarter-turn
    symmetry);
  - success is picking's lift (7 cm, touched) with the hand face-aligned to the box: its yaw
    within ALIGN_TOLERANCE of the box's, modulo a quarter turn (features.box_yaw_in_hand). A
    lift with the hand turned farther ends the episode without success ("misaligned grasp",
    reward 0): the box cannot turn in a closed hand, so nothing is left to learn after it;
  - a dense alignment term, dense_scale x ALIGN_WEIGHT exp(-ALIGN_SCALE |misalignment|), beside
    grasping's.

Why this variant. The yaw alone is not enough: the three-finger hand lifts the box turned 45 deg
as well as square (measured: the shipped picking hierarchy 20/20 at a 45 deg yaw, picking's
held-out seeds 100000..100019, before this task existed). What a yawed box needs from the
primitives is a turned wrist, and none of them turns it to the box: the level-1 skills were
trained with the box at yaw 0 (grasping's hand starts within 0.3 rad of pointing down), and
picking's reaching target, the pre-grasp pose above the box, points down at yaw 0 whatever
the box's yaw. A face-aligned grasp (what a fixture or slot the box is placed into next
would need) is therefore outside every compound policy of these primitives: the weights can
only choose between reaching's yaw 0 and grasping's. Measured with the fixed primitives
alone (constant weights, the scripted switch, the shipped picking meta-policy):
training/eval/fixed_weights_picking_yawed.json (benchmarks/fixed_weights_yawed.py).

Observation: picking's features plus `object_yaw_in_hand`, the box's yaw relative to the hand's
as (cos 4d, sin 4d) (tasks.features: continuous, and the same for the four yaws that look
alike). The box's yaw is not among the Appendix B features, and without it the variant is not
learnable at all. The children's StateSievers select their own features, so reaching and
grasping never see it; the meta-policy and an auxiliary primitive (docs/policy_tree.md) do.

Task version 1 (the first): MAX_YAW = pi/4, ALIGN_TOLERANCE = 0.2 rad, ALIGN_WEIGHT 1, ALIGN_SCALE 4/rad.
"""

from __future__ import annotations

import math

import numpy as np

from hpc_drake.tasks.base import require_within
from hpc_drake.tasks.features import box_yaw_in_hand
from hpc_drake.tasks.picking import PickingTask
from hpc_drake.tasks.spec import get_task

TASK_VERSION = 1
MAX_YAW = math.pi / 4  # rad
ALIGN_TOLERANCE = 0.2  # rad (11.5 deg) between the hand's yaw and the nearest face-aligned one
ALIGN_WEIGHT, ALIGN_SCALE = 1.0, 4.0  # the dense alignment term (1/rad): 0.5 at 0.17 rad


class PickingYawedTask(PickingTask):
    spec = get_task("picking_yawed")

    def sample_start(self, rng):
        start = super().sample_start(rng)  # picking's draws first, then the yaw
        start.box_yaw = float(rng.uniform(-MAX_YAW, MAX_YAW))
        return start

    def evaluate(self, snap):
        misalignment = abs(box_yaw_in_hand(snap))
        return require_within(super().evaluate(snap), "misalignment", misalignment, ALIGN_TOLERANCE, "misaligned grasp",
                              float(self.dense_scale * ALIGN_WEIGHT * np.exp(-ALIGN_SCALE * misalignment)))
