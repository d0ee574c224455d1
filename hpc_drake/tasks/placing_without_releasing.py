"""Placing over picking's skills (level 2, reaching + grasping): a hierarchy that lacks a skill.

Everything is placing's (start, reaching target, reward, time limit, success rule, features);
only the primitives differ: reaching and grasping, the skills picking composes, and no
releasing. Reaching carries the box to placing's place pose, PLACE_CLEARANCE above the
destination, and holds it there; grasping closes the fingers on a box and lifts it. Nothing
in the hierarchy opens the hand over the destination, so no weights over these primitives
place a box: the one motion missing is letting go, in states both skills know (the box held
upright above the table). This is the auxiliary primitive's case at its plainest: a user who
has a hierarchy's skills and a new task that needs one more motion adds a trainable auxiliary
to the compound instead of training a releasing skill first.
"""

from __future__ import annotations

from hpc_drake.tasks.placing import PlacingTask
from hpc_drake.tasks.spec import get_task


class PlacingWithoutReleasingTask(PlacingTask):
    spec = get_task("placing_without_releasing")
