"""Loading the project's Jaco2 model (models/jaco2/j2n6s300.sdf) into a MultibodyPlant."""

from __future__ import annotations

from pathlib import Path

from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

MODEL_PATH = Path(__file__).resolve().parents[2] / "models" / "jaco2" / "j2n6s300.sdf"

# Model instances created by the nested SDF models: the arm (6 torque-driven joints) and the
# hand (3 fingers with plant-side PD actuators), so each has its own state and input ports.
ARM_INSTANCE = "j2n6s300::arm"
HAND_INSTANCE = "j2n6s300::hand"
ARM_JOINTS = ("j1", "j2", "j3", "j4", "j5", "j6")
FINGER_JOINTS = ("finger_1_joint", "finger_2_joint", "finger_3_joint")
FINGER_BODIES = ("finger_1", "finger_2", "finger_3")
HAND_BODY = "link_6"
EE_FRAME = "ee"


def add_jaco2(plant: MultibodyPlant, X_WB: RigidTransform | None = None,
              model_name: str = "j2n6s300") -> tuple[ModelInstanceIndex, ModelInstanceIndex]:
    """Parse the arm + hand into `plant`, weld its base at X_WB; returns (arm, hand) instances."""
    if not MODEL_PATH.exists():
        raise FileNotFoundError(f"Jaco2 model not found at {MODEL_PATH}; run models/jaco2/generate_sdf.py")
    parser = Parser(plant)
    if model_name != "j2n6s300":
        parser.SetAutoRenaming(True)
    parser.AddModels(str(MODEL_PATH))
    arm = plant.GetModelInstanceByName(ARM_INSTANCE)
    hand = plant.GetModelInstanceByName(HAND_INSTANCE)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", arm),
                     X_WB if X_WB is not None else RigidTransform())
    return arm, hand


def make_control_plant(X_WB: RigidTransform | None = None) -> MultibodyPlant:
    """The arm + hand alone (no scene), finalized: the model the controllers compute with.

    A continuous plant is enough for kinematics/dynamics queries and avoids contact setup.
    """
    plant = MultibodyPlant(0.0)
    add_jaco2(plant, X_WB)
    plant.Finalize()
    return plant
