"""Placing into a bin (level 2, reaching + releasing): a variant its fixed primitives miss, for
the auxiliary primitive.

Everything is placing's (reaching target, reward terms, time limit, success rule) except:
  - four walls BIN_WALL_HEIGHT (12 cm) high stand on the table around the destination region,
    their inner faces BIN_INNER_HALF_WIDTH (13 cm) from its centre, so 8-18 cm from the
    destination (robot.scene; the workcell's bin, welded);
  - the start: placing's, with the box at most START_HEIGHT_HIGH (6 cm) off the table, so
    below the walls' top by 6 cm or more (placing's starts go up to 12 cm: from there uniform
    weights carried 2 of 4 boxes over a wall), redrawn until the held box is outside the bin
    with START_CLEARANCE between the box and the wall's outer face.

Why this variant. On placing_yawed and picking_yawed the fixed primitives fall short in more
than the dims an auxiliary could add: with the wrist turned, grasping does not close and
releasing lets go askew, so even a scripted auxiliary that turns the wrist exactly lifts them
only to 0.16 and 0.36-0.40 (README, "Beyond the paper"). Here what is missing is one motion
in states the primitives know: placing's reaching target carries the box at most 7 cm above
the destination (tasks.placing: PLACE_CLEARANCE + CARRY_RISE), below the walls, so reaching
drives it into a wall, and releasing only lowers it. Neither primitive ever lifts the box
higher, so no weights over them clear the wall; an auxiliary over dz that lifts it while the
wall is in the way hands reaching and releasing a box held upright above a destination, as
they were trained. Measured with the fixed primitives: benchmarks/fixed_weights_bin.py.

No new feature: the bin is the same in every episode (the positions in placing's features
locate it).

Task version 1 (the first): BIN_CENTER_XY = DESTINATION_CENTER, BIN_INNER_HALF_WIDTH 0.13 m,
BIN_WALL_THICKNESS 0.01 m, BIN_WALL_HEIGHT 0.12 m, START_CLEARANCE 0.03 m, START_HEIGHT_HIGH 0.06 m.
"""

from __future__ import annotations

import numpy as np

from hpc_drake.robot import scene
from hpc_drake.tasks import placing
from hpc_drake.tasks.placing import PlacingTask
from hpc_drake.tasks.spec import get_task

TASK_VERSION = 1
START_CLEARANCE = 0.03  # m between the held box and the bin's outer face, at the start (either axis)
START_HEIGHT_HIGH = 0.06  # m: the box centre above its resting height at the start, at most
MAX_START_TRIES = 1000


def outside_bin(box_xy, clearance: float = START_CLEARANCE) -> bool:
    """Whether an unturned box centred at box_xy is clear of the bin's outer faces by
    `clearance` along x or y (the bin is square and unturned)."""
    reach = scene.BIN_INNER_HALF_WIDTH + scene.BIN_WALL_THICKNESS + scene.BOX_SIZE[0] / 2 + clearance
    return bool(np.max(np.abs(np.asarray(box_xy) - np.asarray(scene.BIN_CENTER_XY))) >= reach)


class PlacingBinTask(PlacingTask):
    spec = get_task("placing_bin")
    with_bin = True
    start_height = (placing.START_HEIGHT_LOW, START_HEIGHT_HIGH)

    def sample_start(self, rng):
        for _ in range(MAX_START_TRIES):
            start = super().sample_start(rng)
            if outside_bin(start.box_position[:2]):
                return start
        raise RuntimeError(f"placing_bin: no start outside the bin in {MAX_START_TRIES} draws")
