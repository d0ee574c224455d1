"""Gymnasium's walker2d (walker2d_v5.xml of Walker2d-v5, MuJoCo) as a Drake MultibodyPlant.

`add_walker2d(builder)` parses the file with Drake's MJCF parser at run time (never copied or
edited) and completes it with the humanoid's load-time fixes (hpc_drake.humanoid.model:
parse_mjcf, finish_mjcf_plant): the file's motors (torque = gear x ctrl, ctrl in [-1, 1], gear
100), explicit point-contact properties, the floor plane as the ground half-space at z = 0, and
MuJoCo's collision rule (the body geoms have contype 1, conaffinity 0: they touch the floor
only). What the walker needs beyond them:

- Friction per geom. The file gives the feet 1.9, every other body geom 0.9 and the floor the
  default 0.7. MuJoCo takes the larger of a pair's frictions (so foot-floor 1.9, leg-floor
  0.9); Drake combines a pair's as 2 a b / (a + b). The floor gets FLOOR_FRICTION_FOR_COMBINE
  and each body geom the friction that combines with it to the file's value of that geom
  (`drake_friction`): foot-floor contact slides at exactly 1.9, the rest at 0.9.
- The root. rootx and rootz (slides) and rooty (a hinge at the torso) are built by the parser as
  a chain through two massless bodies, read as MuJoCo reads them: rootz's ref = 1.25 is the
  default position, with the torso 1.25 m up there, so the plant's positions are MuJoCo's
  qpos (tests check it). The parser keeps the legs' damping 0.1 and the motors' armature 0.01
  (as the rotor inertia armature / gear^2 of the actuators add_file_actuators re-adds).

Not modelled: MuJoCo's soft contact and soft joint limits (Drake's are stiff), torsional and
rolling friction (the parser warns), and the option tag's RK4 2 ms step (the plant step is
chosen below, by measurement).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

from pydrake.geometry import ProximityProperties, RoleAssign
from pydrake.multibody.plant import CoulombFriction
from pydrake.multibody.tree import BodyIndex, JointActuatorIndex

from hpc_drake.cheetah.model import PlanarModel, joint_state_indices
from hpc_drake.humanoid.mjcf import MjcfModel, gymnasium_xml_path, read_mjcf
from hpc_drake.humanoid.model import contact_properties, finish_mjcf_plant, parse_mjcf
from hpc_drake.point_contact import DEFAULT_CONTACT_APPROXIMATION, add_point_contact_plant

XML_NAME = "walker2d_v5.xml"
MODEL_NAME = "walker2d"
# The plant step, chosen by measurement (benchmarks/cheetah_step.py --env hpc_drake/WalkerRun-v0
# --reference 0.0005: a held zero action, a held mid-range action and random actions from the
# same resets, against 0.5 ms; the walker falls under the first and the third). At 1 ms the torso
# height stays within 0.6 / 6.5 / 3.6 cm of the 0.5 ms run (zero and fixed over 1 s, random over
# 0.5 s) and the deepest floor penetration is 7.1 mm (0.5 ms: 7.2), at 0.26 CPU s per simulated
# s: 2 ms per 8 ms env step, a seventh of one SAC update. At Walker2d-v5's own 2 ms the errors
# were 3.1 / 18 / 24 cm and a foot sank 12.8 mm (0.18 CPU s per s); 4 and 8 ms erred 17-37 cm.
# 1 ms divides the 8 ms policy step (Walker2d-v5's 2 ms x frame_skip 4) into 8 plant steps.
DEFAULT_TIME_STEP = 0.001  # s
# The floor's friction in Drake (module doc): the pairs come out exact for any value above half
# the largest pair's; at 100 each body geom's own Drake value is about half its pair's.
FLOOR_FRICTION_FOR_COMBINE = 100.0
# MuJoCo's qpos / qvel order (the file's joint order), which the observation and reset use
JOINT_NAMES = ("rootx", "rootz", "rooty", "thigh_joint", "leg_joint", "foot_joint",
               "thigh_left_joint", "leg_left_joint", "foot_left_joint")


@dataclass
class Walker2d(PlanarModel):
    """Handles of the walker (JOINT_NAMES' order)."""

    pair_frictions: dict[str, float]  # body geom name -> its friction against the floor (the file's)


def geom_frictions(mjcf: MjcfModel) -> dict[str, float]:
    """geom name -> its sliding friction in the file (its own attribute, else the default's)."""
    root = ET.parse(mjcf.path).getroot()
    default = root.find("default/geom")
    fallback = default.get("friction") if default is not None else None
    frictions = {}
    for geom in root.find("worldbody").iter("geom"):
        text = geom.get("friction", fallback)
        if text is None:
            raise ValueError(f"{mjcf.path}: geom {geom.get('name')!r} has no friction and there is no default")
        frictions[geom.get("name")] = float(text.split()[0])
    return frictions


def drake_friction(pair: float, other: float = FLOOR_FRICTION_FOR_COMBINE) -> float:
    """The friction a geom needs in Drake so that with `other` it combines to `pair`
    (2 a b / (a + b) = pair, solved for a)."""
    if not 0 < pair < 2 * other:
        raise ValueError(f"a pair friction of {pair} cannot be reached against {other}")
    return pair * other / (2 * other - pair)


def set_geom_frictions(plant, scene_graph, pair_frictions: dict[str, float], floor: str = "floor") -> None:
    """Give each collision geometry the friction that makes its pair with the floor
    `pair_frictions[name]`, the floor FLOOR_FRICTION_FOR_COMBINE; the other contact
    properties stay as set."""
    inspector = scene_graph.model_inspector()
    source = plant.get_source_id()
    seen = set()
    for body_index in range(plant.num_bodies()):
        for geometry in plant.GetCollisionGeometriesForBody(plant.get_body(BodyIndex(body_index))):
            name = inspector.GetName(geometry).split("::")[-1]
            mu = FLOOR_FRICTION_FOR_COMBINE if name == floor else drake_friction(pair_frictions[name])
            props = ProximityProperties(inspector.GetProximityProperties(geometry))
            props.UpdateProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
            scene_graph.AssignRole(source, geometry, props, RoleAssign.kReplace)
            seen.add(name)
    if seen != set(pair_frictions) | {floor}:
        raise ValueError(f"collision geometries {sorted(seen)} are not the file's geoms {sorted(pair_frictions)}")


def add_walker2d(builder, time_step: float = DEFAULT_TIME_STEP,
                 contact_approximation: str = DEFAULT_CONTACT_APPROXIMATION) -> Walker2d:
    """Add the plant + SceneGraph with the walker and its ground to `builder` (finalized)."""
    plant, scene_graph = add_point_contact_plant(builder, time_step, contact_approximation)
    mjcf = read_mjcf(gymnasium_xml_path(XML_NAME))
    if tuple(j.name for j in mjcf.joints) != JOINT_NAMES:
        raise ValueError(f"{mjcf.path}: expected the joints {JOINT_NAMES}, got {[j.name for j in mjcf.joints]}")
    model, warnings = parse_mjcf(plant, mjcf, MODEL_NAME)
    # the file's motors have no names (the parser calls them motor0..5): remove them all, in
    # order; add_file_actuators adds them back named after their joints
    # (GetJointActuatorIndices is empty before Finalize, so by index)
    for index in range(plant.num_actuators()):
        actuator = plant.get_joint_actuator(JointActuatorIndex(index))
        if actuator.model_instance() == model:
            plant.RemoveJointActuator(actuator)
    frictions = geom_frictions(mjcf)
    floor = frictions.pop("floor")
    # MuJoCo's pair friction is the larger of the two geoms'
    pair_frictions = {name: max(mu, floor) for name, mu in frictions.items()}
    gains, actuation = finish_mjcf_plant(builder, plant, scene_graph, model, mjcf, contact_properties(floor))
    set_geom_frictions(plant, scene_graph, pair_frictions)
    return Walker2d(plant, scene_graph, model, mjcf, gains, actuation, warnings,
                    *joint_state_indices(plant, model, JOINT_NAMES), pair_frictions)
