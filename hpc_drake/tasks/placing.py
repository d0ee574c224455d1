"""Placing (level 2, reaching + releasing): releasing from farther away; sparse reward.

The start: the box held anywhere on the way from the box region to the destination, at any
carrying height from just off the table up -- which covers every state a pick leaves behind,
so the placing compound works as pick-and-place's second stage. The box sits in the hand
where the picks leave it (HELD_OFFSET_*, measured).

Its reaching target is rule-based: the ee pose holding the box PLACE_CLEARANCE above the
destination (higher while far from it).

Its success bonus falls with the distance at which the box comes to rest, by PRECISION_SHARE of
the bonus at releasing's 4 cm tolerance (the check itself is releasing's). Placing is
pick-and-place's second stage, whose arrivals carry a pick's momentum that placing's starts do
not: with the same bonus anywhere within 4 cm, placing let go while the box still moved and off
centre (1.6 cm out, at 0.11 m/s, median) and pick-and-place lost 10-17 of 100 boxes sliding out
of the tolerance. Paying for the centre buys that margin (benchmarks/release_errors.py;
training/README.md, "Why pick-and-place fell short of 0.92").

These choices beside the paper's placing, and why: docs/paper.md, section Placing.
"""

from __future__ import annotations

import numpy as np

from hpc_drake.robot import scene
from hpc_drake.tasks.base import R_DOWN, grasp_ee_position, held_offset, sample_box_xy, sample_destination
from hpc_drake.tasks.releasing import SUCCESS_XY, ReleasingTask, destination_xy_error
from hpc_drake.tasks.spec import get_task

MAX_STEPS = 200
# Start: box xy = a box-region sample moved a fraction in [0, START_MAX_FRACTION] of the way
# to the destination (so at least ~10 cm from it); box centre START_HEIGHT_LOW..HIGH above
# its resting height
START_MAX_FRACTION = 0.75
START_HEIGHT_LOW, START_HEIGHT_HIGH = 0.015, 0.12  # m
MAX_TILT = 0.3  # rad
# Where the box sits in the hand (off the nominal grasp point, ee frame): the range the picks
# leave. Measured at the lift over 158 picks (the shipped picking, seeds 400000-400099, and
# pick-and-place, 400000-400059): x (along the pads) -1.3..+1.5 cm, z -1.6..+2.0 cm (5th-95th
# percentiles). Releasing's wider x range (+-2 cm, from 20 grasping episodes) put a quarter of
# the starts at the pads' edge, where one finger of the pair misses the box: there the box
# slides ~1 cm in the hand holding still, and most of placing's failures were those boxes
# falling out during the carry whatever the weights (training/README.md, placing v3).
HELD_OFFSET_LOW, HELD_OFFSET_HIGH = (-0.015, 0.0, -0.015), (0.015, 0.0, 0.02)  # m
PLACE_CLEARANCE = 0.01  # m
# Far from the destination the place pose is higher: CARRY_SLOPE x the box's xy distance to
# the destination beyond CARRY_FLAT, up to CARRY_RISE. The box comes in from above instead of
# along a straight line that (with the momentum a pick leaves) dragged it over the table short
# of the destination; within CARRY_FLAT the pose is low, so the box is not let go from high up.
CARRY_SLOPE, CARRY_RISE, CARRY_FLAT = 0.5, 0.06, 0.05  # -, m, m
# The success bonus falls linearly with the box's rest distance to the destination (xy), by this
# share of it at releasing's SUCCESS_XY: 200 at the centre, 150 at 2 cm, 100 at the edge
PRECISION_SHARE = 0.5


def place_target(snap):
    """The ee pose (pointing down) that holds the box PLACE_CLEARANCE above the destination
    (higher while far from it), with the box where it sits in the hand now (base.held_offset)."""
    destination = np.asarray(snap.destination, dtype=float)
    distance = float(np.linalg.norm(np.asarray(snap.object_position)[:2] - destination[:2]))
    rise = PLACE_CLEARANCE + min(CARRY_RISE, CARRY_SLOPE * max(0.0, distance - CARRY_FLAT))
    box = destination + [0.0, 0.0, rise]
    return grasp_ee_position(box, R_DOWN, held_offset(snap)), R_DOWN


class PlacingTask(ReleasingTask):
    spec = get_task("placing")
    max_steps = MAX_STEPS
    precision_share = PRECISION_SHARE
    start_height = (START_HEIGHT_LOW, START_HEIGHT_HIGH)

    def sample_start(self, rng):
        destination = sample_destination(rng)
        fraction = rng.uniform(0.0, START_MAX_FRACTION)
        xy = (1 - fraction) * sample_box_xy(rng) + fraction * destination[:2]
        z = scene.BOX_REST_Z + rng.uniform(*self.start_height)
        box = np.array([*xy, z])
        return self.held_start(box, destination, rng, MAX_TILT, HELD_OFFSET_LOW, HELD_OFFSET_HIGH)

    def reach_target(self, snap, fixed_position, fixed_rotation):
        return place_target(snap)

    def evaluate(self, snap):
        outcome = super().evaluate(snap)
        if outcome.success:  # releasing's bonus, less for a box at rest off the centre (module doc)
            outcome.reward -= self.precision_share * self.success_bonus * destination_xy_error(snap) / SUCCESS_XY
        return outcome
