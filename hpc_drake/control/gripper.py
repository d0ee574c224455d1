"""Gripper: one finger-angle command for all three fingers -> the plant's finger PD actuators.

The fingers' PD controllers live in the plant (drake:controller_gains in the model, solved
implicitly by SAP, with the low effort limit of the model clamping the squeeze). This system
only fans the command out to the hand's desired state [q1, q2, q3, v1, v2, v3] = [g, g, g, 0, 0, 0].
It is a MatrixGain (C++), so the per-plant-step evaluation costs no Python call.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.primitives import MatrixGain

NUM_FINGERS = 3


def make_gripper() -> MatrixGain:
    """input u (1: finger angle, rad) -> output y (6: hand desired state). Named "gripper"."""
    D = np.zeros((2 * NUM_FINGERS, 1))
    D[:NUM_FINGERS, 0] = 1.0
    gain = MatrixGain(D)
    gain.set_name("gripper")
    return gain
