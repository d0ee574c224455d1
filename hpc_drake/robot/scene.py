"""Scene constants: the one home of the workcell's numbers (the tasks sample from these).

World frame: origin at the robot base, on the table top; +z up; +x is "in front of the robot"
(towards the box); +y is to the robot's left. The authors' setup (docs/setup.md) puts
the box "about 0.65 m in front of the base, +-0.1 m around the centre line": here that is
x = 0.65, y in [-0.1, 0.1]. Its destination "about (0.4, 0.3) m from the base" is read as
x = 0.4 (in front), y = 0.3 (to the left), +-0.05 m.
"""

from __future__ import annotations

import math

import numpy as np

# --- robot and table -------------------------------------------------------------------
ROBOT_BASE_XYZ = (0.0, 0.0, 0.0)  # the arm's base sits on the table top at the world origin
TABLE_TOP_Z = 0.0
TABLE_SIZE = (1.4, 1.4, 0.05)  # m; wide enough for the box region and the destination
TABLE_CENTER_XY = (0.35, 0.0)
TABLE_FRICTION = 0.8

# --- the box (the authors' setup, docs/setup.md) -----------------------------------------
BOX_SIZE = (0.054, 0.054, 0.06)  # m (half-sizes 0.027, 0.027, 0.03)
BOX_DENSITY = 100.0  # kg/m^3
BOX_MASS = BOX_DENSITY * math.prod(BOX_SIZE)  # 0.0175 kg
BOX_FRICTION = 0.95
BOX_REST_Z = TABLE_TOP_Z + BOX_SIZE[2] / 2  # centre height of the box resting on the table
# Box spawn region (box centre, xy, uniform); its yaw is 0 (faces aligned with world axes)
BOX_SPAWN_LOW = (0.63, -0.10)
BOX_SPAWN_HIGH = (0.67, 0.10)
BOX_DEFAULT_XY = (0.65, 0.0)

# --- the destination (a visual-only marker) ----------------------------------------------
DESTINATION_CENTER = (0.40, 0.30, BOX_REST_Z + 0.02)  # where the box centre is let go
DESTINATION_HALF_RANGE = (0.05, 0.05, 0.0)
DESTINATION_RADIUS = 0.02  # marker sphere (visual only)

# --- the bin (placing_bin only): four walls standing on the table around the destination region -
# The walls rise above every height placing's reaching target carries the box at (at most
# placing.PLACE_CLEARANCE + placing.CARRY_RISE = 7 cm above the destination), so the fixed
# primitives drive the box into a wall; inside, a destination anywhere in its +-5 cm range
# leaves 8 cm or more to a wall: room for the open fingers around a box let go within 4 cm of it.
BIN_CENTER_XY = DESTINATION_CENTER[:2]
BIN_INNER_HALF_WIDTH = 0.13  # m, centre to the inner face of each wall
BIN_WALL_THICKNESS = 0.01  # m
BIN_WALL_HEIGHT = 0.12  # m above the table top
BIN_FRICTION = 0.5

# --- the ready pose ------------------------------------------------------------------------
# End effector above the table between the box region and the destination, pointing down
# (ee z axis = -world z), ee x axis = world x; fingers open. READY_Q = compute_ready_q()
# rounded (see hpc_drake/robot/ready_pose.py; tests check they agree).
READY_EE_POSITION = (0.45, 0.0, 0.30)
READY_EE_RPY = (math.pi, 0.0, 0.0)
READY_FINGER_ANGLE = 0.0
READY_Q = np.array([-0.17459, -0.46526, 1.50129, 2.74693, 1.38912, -0.56926])
READY_Q_SEED = (0.0, 0.5, 2.5, 0.0, 0.0, 0.0)  # IK seed that selects the elbow-up branch

# --- fingers -----------------------------------------------------------------------------------
FINGER_RANGE = (0.0, 2.0)  # rad, joint limits of the model
# The finger angle COMMAND (the gripper action integrates into it) stops short of the joint
# limit: the fingers touch the box at 0.62 rad, and a command far past that squeezes so hard
# (kp x 1.4 rad) that the box squirts out of the three-finger grip when carried fast.
FINGER_COMMAND_MAX = 1.0  # rad
