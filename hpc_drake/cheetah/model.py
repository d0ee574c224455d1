"""Gymnasium's half-cheetah (half_cheetah.xml, MuJoCo) as a Drake MultibodyPlant.

`add_half_cheetah(builder)` parses the file with Drake's MJCF parser at run time and completes
it on the plant every model starts from (hpc_drake.point_contact.add_point_contact_plant) with
the humanoid's load-time fixes (hpc_drake.humanoid.model: parse_mjcf, finish_mjcf_plant): the
file's motors (torque = gear x ctrl, ctrl in [-1, 1]), its joint
springs (stiffness 60-240 N m/rad on the six leg hinges; the parser ignores them), explicit
point-contact properties on every geom, the floor plane as the ground half-space at z = 0, and
MuJoCo's collision rule.
What the half-cheetah needs beyond the humanoid's:

- Mass. The file sets `<compiler settotalmass="14">`: MuJoCo computes each body's mass and
  inertia from its geoms (density 1000) and then scales all of them so the total is 14 kg.
  Drake's parser ignores settotalmass (it warns) and built 21.18 kg. Drake has no default
  mass setter (only per-context ones), so the file's text, read at run time, is parsed with
  the <default><geom> density set to 1000 x 14 / 21.18: the same uniform scale of every mass
  and inertia, in every context. The file itself is never copied or written.
- Collision. The body geoms have contype 1, conaffinity 0 and the floor 1, 1: in MuJoCo the
  body parts never touch each other, only the floor. Drake's parser warns that it does not
  implement these bitmasks (it made 27 candidate pairs, 19 of them body-body);
  `filter_collisions_as_mujoco` leaves the 8 geom-floor pairs.
- The root. The torso carries three joints (rootx, rootz slides, rooty hinge), built by the
  parser as a chain through two massless bodies. Unlike the humanoid's multi-joint bodies
  nothing is misplaced: a slide's anchor does not matter, and rooty, the body's last joint, is
  read in the torso's frame, at the torso (0, 0, 0.7) (tests check it against the file). So
  no joint is rebuilt.
- Contact constants. The file's friction 0.4; stiffness and dissipation as the humanoid's
  (a 14 kg body on 2e5 N/m sinks under 1 mm).

Not modelled: MuJoCo's soft joint limits (solreflimit 0.02, solimplimit 0 0.8 0.03: MuJoCo lets
a joint pass its range by a few hundredths of a radian; Drake's limits are stiff
constraints), the soft contact (solref 0.02, solimp 0 0.8 0.01, so MuJoCo's feet sink a few
mm), torsional and rolling friction (the parser warns), and the option tag's 10 ms Euler
step (the plant step is chosen below).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.geometry import SceneGraph
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.primitives import Gain

from hpc_drake.humanoid.mjcf import MJCF_DENSITY_DEFAULT, MjcfModel, gymnasium_xml_path, read_mjcf
from hpc_drake.humanoid.model import contact_properties, finish_mjcf_plant, parse_mjcf, remove_parsed_actuators
from hpc_drake.point_contact import DEFAULT_CONTACT_APPROXIMATION, add_point_contact_plant

XML_NAME = "half_cheetah.xml"
MODEL_NAME = "cheetah"
# The plant step, chosen by measurement (benchmarks/cheetah_step.py: a held zero action, a held
# mid-range action and full-range random actions from the same resets, against 1 ms). At 2.5 ms
# the torso height stays within 0.3 / 0.6 cm of the 1 ms run over the first second of the two
# held actions (random: 4.3 cm over 0.5 s, chaotic), the deepest floor penetration is 8.2 mm (1 ms:
# 8.1), at 0.13 CPU s per simulated s. 5 ms erred 0.9 / 2.0 / 6.3 cm and let a foot sink 31 mm;
# MuJoCo's own 10 ms erred 6.1 / 4.5 / 7.2 cm and sank 44 mm. 2.5 ms divides the 50 ms policy step
# (HalfCheetah-v5's 10 ms x frame_skip 5) into 20 plant steps.
DEFAULT_TIME_STEP = 0.0025  # s
FRICTION = 0.4  # the file's sliding friction (its <default><geom friction>)
# MuJoCo's qpos / qvel order (the file's joint order), which the observation and reset use
JOINT_NAMES = ("rootx", "rootz", "rooty", "bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot")


@dataclass
class PlanarModel:
    """Handles of a planar Gymnasium model in a DiagramBuilder (the plant is finalized): a torso
    on the rootx, rootz slides and the rooty hinge, six motors on the legs (the half-cheetah
    here, the walker in hpc_drake.walker.model)."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    model: ModelInstanceIndex
    mjcf: MjcfModel
    torque_gains: np.ndarray  # (6,) N m per unit action: the motors' gear
    actuation: Gain  # input: action in [-1, 1]^6 (the file's motor order) -> plant actuation
    parse_warnings: tuple[str, ...]
    position_indices: np.ndarray  # plant position index of each joint, in the file's order
    velocity_indices: np.ndarray  # plant velocity index of each joint, in the file's order

    @property
    def actuator_names(self) -> list[str]:
        return [self.plant.get_joint_actuator(i).name() for i in self.plant.GetJointActuatorIndices(self.model)]

    def mujoco_state(self, plant_context) -> tuple[np.ndarray, np.ndarray]:
        """(qpos, qvel) in MuJoCo's order from the plant's state."""
        q = self.plant.GetPositions(plant_context)
        v = self.plant.GetVelocities(plant_context)
        return q[self.position_indices], v[self.velocity_indices]

    def set_mujoco_state(self, plant_context, qpos, qvel) -> None:
        q = np.zeros(self.plant.num_positions())
        v = np.zeros(self.plant.num_velocities())
        q[self.position_indices], v[self.velocity_indices] = qpos, qvel
        self.plant.SetPositions(plant_context, q)
        self.plant.SetVelocities(plant_context, v)


def joint_state_indices(plant, model, names) -> tuple[np.ndarray, np.ndarray]:
    """(position, velocity) indices in the plant's state of the single-dof joints `names`."""
    joints = [plant.GetJointByName(name, model) for name in names]
    return np.array([j.position_start() for j in joints]), np.array([j.velocity_start() for j in joints])


@dataclass
class HalfCheetah(PlanarModel):
    """Handles of the half-cheetah (JOINT_NAMES' order)."""


def half_cheetah_text_with_total_mass(mjcf: MjcfModel) -> str:
    """The file's text with its default geom density scaled to MuJoCo's settotalmass (module doc)."""
    if any(g.density_set for g in mjcf.geoms if g.body != "world"):
        raise ValueError(f"{mjcf.path}: a geom sets its own density or mass; settotalmass by density needs none")
    root = ET.parse(mjcf.path).getroot()
    default_geom = root.find("default/geom")
    if default_geom is None:
        raise ValueError(f"{mjcf.path}: expected a <default><geom> element")
    default_geom.set("density", repr(MJCF_DENSITY_DEFAULT * mjcf.mass_scale))
    return ET.tostring(root, encoding="unicode")


def add_half_cheetah(builder, time_step: float = DEFAULT_TIME_STEP,
                     contact_approximation: str = DEFAULT_CONTACT_APPROXIMATION) -> HalfCheetah:
    """Add the plant + SceneGraph with the half-cheetah and its ground to `builder` (finalized)."""
    plant, scene_graph = add_point_contact_plant(builder, time_step, contact_approximation)
    mjcf = read_mjcf(gymnasium_xml_path(XML_NAME))
    if tuple(j.name for j in mjcf.joints) != JOINT_NAMES:
        raise ValueError(f"{mjcf.path}: expected the joints {JOINT_NAMES}, got {[j.name for j in mjcf.joints]}")
    model, warnings = parse_mjcf(plant, mjcf, MODEL_NAME, text=half_cheetah_text_with_total_mass(mjcf))
    remove_parsed_actuators(plant, model, mjcf)
    gains, actuation = finish_mjcf_plant(builder, plant, scene_graph, model, mjcf, contact_properties(FRICTION))
    return HalfCheetah(plant, scene_graph, model, mjcf, gains, actuation, warnings,
                       *joint_state_indices(plant, model, JOINT_NAMES))
