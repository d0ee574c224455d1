"""Placing (level 2, reaching + releasing): releasing from farther away; sparse reward.

Its reaching target is rule-based: the ee pose holding the box PLACE_CLEARANCE above the
destination.
"""

from __future__ import annotations

import numpy as np

from hpc_drake.tasks.base import R_DOWN, grasp_ee_position, sample_destination, sample_in_ball
from hpc_drake.tasks.releasing import ReleasingTask
from hpc_drake.tasks.spec import get_task

MAX_STEPS = 200
START_RADIUS_LOW, START_RADIUS_HIGH = 0.15, 0.30  # m, box centre from the destination
START_MIN_HEIGHT = 0.04  # m, box centre above the destination at the start
MAX_TILT = 0.3  # rad
PLACE_CLEARANCE = 0.01  # m


def place_target(destination):
    return grasp_ee_position(np.asarray(destination) + [0.0, 0.0, PLACE_CLEARANCE]), R_DOWN


class PlacingTask(ReleasingTask):
    spec = get_task("placing")
    max_steps = MAX_STEPS

    def sample_start(self, rng):
        destination = sample_destination(rng)
        box = sample_in_ball(destination, START_RADIUS_LOW, START_RADIUS_HIGH, rng,
                             z_min=destination[2] + START_MIN_HEIGHT)
        return self.held_start(box, destination, rng, MAX_TILT)

    def reach_target(self, object_position, destination, touch, fixed_position, fixed_rotation):
        return place_target(destination)
