"""Placing the box turned to a yawed destination (level 2, reaching + releasing): placing's
counterpart of picking_yawed.

Everything is placing's (start, reaching target, reward terms, time limit, success rule) except:
  - the destination has a yaw, uniform in [-MAX_YAW, MAX_YAW] about the vertical (MAX_YAW =
    45 deg: the box is square in plan, so that is every yaw up to its quarter-turn symmetry);
    the destination marker is turned to it (EpisodeStart.destination_yaw);
  - a placement (releasing's: at the destination, let go, at rest) counts only with the box's
    yaw within ALIGN_TOLERANCE of the destination's, modulo a quarter turn
    (features.box_yaw_to_destination). A placement turned farther ends the episode without
    success ("misoriented placement", reward 0): the box at rest on the table is not picked up
    again by these primitives, so nothing is left to learn after it;
  - a small dense alignment term, ALIGN_WEIGHT exp(-ALIGN_SCALE |yaw error|) per step, beside
    placing's sparse reward. ALIGN_WEIGHT is below the step cost the success bonus is charged
    (0.1 per step, base.Task), so lingering to collect it never pays against placing sooner,
    and over a whole episode (MAX_STEPS 200) it adds at most 10, a twentieth of the bonus.

Why this variant. Releasing tolerates a turned wrist, unlike grasping: the shipped placing
meta-policy with a scripted auxiliary turning the wrist to a random yaw within +-45 deg on the
way placed 9 of 12 episodes (12 of 12 with the yaw held at 0; seeds 300000..300011), while on
picking_yawed a scripted yaw auxiliary lifts the fixed primitives only from 0.06 to 0.16, since
grasping does not close on a turned hand (training/eval/fixed_weights_picking_yawed*.json). So
here the turn is what the fixed primitives miss and what an auxiliary over dyaw can add: none
of reaching's target (placing's place pose points down at yaw 0) or releasing (trained with the
destination unturned) turns the box to the destination. Measured with the fixed primitives
alone: benchmarks/fixed_weights_yawed.py --task placing_yawed.

Observation: placing's features plus `object_yaw_to_destination`, the box's yaw relative to the
destination's as (cos 4d, sin 4d), exactly as picking_yawed's object_yaw_in_hand. The
children's StateSievers select their own features, so reaching and releasing never see it; the
meta-policy and an auxiliary primitive do.

Task version 1 (the first): MAX_YAW = pi/4, ALIGN_TOLERANCE = 0.2 rad, ALIGN_WEIGHT 0.05,
ALIGN_SCALE 4/rad.
"""

from __future__ import annotations

import math

import numpy as np

from hpc_drake.tasks.base import require_within
from hpc_drake.tasks.features import box_yaw_to_destination
from hpc_drake.tasks.placing import PlacingTask
from hpc_drake.tasks.spec import get_task

TASK_VERSION = 1
MAX_YAW = math.pi / 4  # rad
ALIGN_TOLERANCE = 0.2  # rad (11.5 deg) between the box's yaw and the nearest one that fits the destination
ALIGN_WEIGHT, ALIGN_SCALE = 0.05, 4.0  # the dense alignment term (1/rad): below the 0.1 step cost (docstring)


class PlacingYawedTask(PlacingTask):
    spec = get_task("placing_yawed")
    # the auxiliary experiments on this variant trained with placing's flat success bonus
    precision_share = 0.0

    def sample_start(self, rng):
        start = super().sample_start(rng)  # placing's draws first, then the yaw
        start.destination_yaw = float(rng.uniform(-MAX_YAW, MAX_YAW))
        return start

    def evaluate(self, snap):
        misorientation = abs(box_yaw_to_destination(snap))
        return require_within(super().evaluate(snap), "misorientation", misorientation, ALIGN_TOLERANCE,
                              "misoriented placement", float(ALIGN_WEIGHT * np.exp(-ALIGN_SCALE * misorientation)))
