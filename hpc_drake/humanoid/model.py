"""Gymnasium's humanoid (humanoid.xml, MuJoCo) as a Drake MultibodyPlant.

`add_humanoid(builder)` parses the file with Drake's MJCF parser at run time (the file is never
copied or edited) and then completes, at load time, what that parser leaves out or maps
differently from MuJoCo:

- Joints of multi-joint bodies. MuJoCo places every joint of a body at its `pos` and `axis`
  in that body's frame, applied in sequence. Drake's parser builds such a body (the hips,
  the abdomen's lwaist, the shoulders: 12 of the 17 hinges) as a chain through massless
  intermediate bodies, and reads every joint but the last in the *parent's* frame: at the
  file's initial pose right_hip_x and right_hip_z sat at the pelvis centre instead of the hip
  (0.11 m away), the shoulder1 joints at the torso origin instead of the shoulder (0.18 m), and
  abdomen_z 0.26 m above its anchor (Drake 1.51; the parser source had not changed by Aug
  2026). Those 12 joints are rebuilt, before finalizing, with both frames at the body's pose
  in its parent x the joint's pos (so the chain composes as MuJoCo's), keeping the parsed
  damping and limits. (`joint_anchors_in_world` is what tests check against the file.)
- Actuators. Drake's parser makes one JointActuator per <motor> with effort limit = the
  ctrlrange (0.4) and the gear as the actuator's gear ratio, which in Drake only scales the
  rotor inertia (it sets rotor inertia = armature / gear^2, so the reflected inertia is the
  file's armature, as in MuJoCo). Drake's actuation input is the joint torque itself, so an
  effort limit of 0.4 would cap every joint at 0.4 N m. MuJoCo's motor torque is gear x ctrl
  with ctrl in ctrlrange: the effort limit is set to gear x max|ctrlrange| (10 to 120 N m), and
  the plant's actuation comes through a gain, `torque_gains` = gear x 0.4: the input of
  `Humanoid.actuation` is the action in [-1, 1]^17, a fraction of each motor's ctrlrange.
- Joint stiffness. MuJoCo's passive joint springs (stiffness, springref 0) are not parsed;
  they are added as RevoluteSprings (they hold the hips and abdomen near zero).
- Self-collision. MuJoCo never collides a body with its parent (filterparent). Drake builds a
  body with several hinge joints (hips, abdomen, shoulders) as a chain through massless
  intermediate bodies, so parent and child are no longer adjacent and Drake's automatic
  adjacent-body filter misses them: at the file's initial pose the pelvis capsule ("butt")
  overlapped both thighs by 9.8 cm, and the torso, lwaist and upper arms were collision
  candidates too. The MuJoCo parent-child pairs are excluded explicitly.
- Contact. The file's floor (a <geom type="plane">) is parsed as a HalfSpace on the world
  body at z = 0 -- the ground half-space -- and every geom, floor included, gets explicit
  point-contact properties (`CONTACT_STIFFNESS`, dissipation for the SAP-family solvers,
  friction 1 as in the file) instead of only the parsed friction, so the contact does not
  depend on the plant's penetration-allowance heuristic. Point contact under a SAP-family
  discrete approximation (`lagged` by default, as the arm's workcell; TAMSI is never used).
- Initial pose. The file's initial configuration (qpos0: torso at z 1.4 m, every joint at 0)
  has both knees at 0, 2 deg outside their range [-160, -2] deg. MuJoCo's soft limit eases
  them back; Drake's limit constraint removed half the violation per plant step, a kick of
  0.0175 rad / step (3.5 rad/s at a 5 ms step, 17 rad/s at 1 ms): in free fall, 0.1 s after
  the start, the knees were bent to -0.14 rad (5 ms) or -0.63 rad (1 ms) where MuJoCo's were at
  -0.04, and the zero-torque collapse ran ahead of MuJoCo's by an amount that depended on the
  step. `initial_positions` is the file's pose with each joint clamped into its limits (the
  knees at -2 deg); from it the zero-torque collapse follows MuJoCo's to about 1 cm while the
  humanoid is on its feet, at any step (docs/humanoid.md).

Not modelled (and why it does not matter here): the two fixed tendons (no stiffness, limit or
actuator in the file, so they have no effect on the dynamics), MuJoCo's condim=1 (frictionless)
body-body contacts (Drake gives them the floor's friction; they are rare), the 1 mm contact
margin, and the option tag's RK4 integrator and 3 ms step (the plant step is chosen below).

The plant step (DEFAULT_TIME_STEP) was chosen by measurement (benchmarks/humanoid_step.py):
see its comment.
"""

from __future__ import annotations

import logging
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (
    Capsule,
    CollisionFilterDeclaration,
    GeometrySet,
    HalfSpace,
    ProximityProperties,
    Role,
    RoleAssign,
    SceneGraph,
    Sphere,
)
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform
from pydrake.multibody.tree import BodyIndex, FixedOffsetFrame, ModelInstanceIndex, RevoluteJoint, RevoluteSpring
from pydrake.systems.primitives import Gain

from hpc_drake.point_contact import DEFAULT_CONTACT_APPROXIMATION, add_point_contact_plant
from hpc_drake.humanoid.mjcf import HumanoidMjcf, humanoid_xml_path, read_humanoid_mjcf

# The plant step, chosen by measurement (benchmarks/humanoid_step.py: a zero-torque collapse
# from the reset pose, a 0.5 m drop and full-range random actions, each against the same run
# at 1 ms, the action held for 15 ms as the envs hold it). At 5 ms the torso height stays
# within 0.9 cm of the 1 ms run over the first second of all three (3 ms: 0.3 cm; 7.5 ms: 7.5 cm
# on the drop; 15 ms: 2-3 cm and 2.5-3.6 cm floor penetration), the deepest floor penetration
# (the body landing on the floor) is 9-14 mm (1 ms: 7-10 mm), random full torque stays finite,
# and it costs 0.35 CPU s per simulated s against 0.5 at 3 ms and 1.4 at 1 ms. 5 ms divides
# the 15 ms policy step (Humanoid-v5's 3 ms x frame_skip 5) into 3 plant steps. The lagged
# approximation penetrated less than SAP's (relaxation time 0.01 s: 10-23 mm) at the same cost.
DEFAULT_TIME_STEP = 0.005  # s
# Point contact: standing, each foot sphere carries about 21 kg and sinks about 1 mm at this
# stiffness. Damping: a Hunt-Crossley dissipation (lagged, similar) or a relaxation time (sap),
# each about 2000 N s/m at that 1 mm, about half the critical damping of 21 kg on the spring.
CONTACT_STIFFNESS = 2.0e5  # N/m
HUNT_CROSSLEY_DISSIPATION = 10.0  # s/m
RELAXATION_TIME = 0.01  # s
FRICTION = 1.0  # the file's sliding friction (geoms' default and the floor's)
MODEL_NAME = "humanoid"
FLOOR_NAME = "floor"


@dataclass
class Humanoid:
    """Handles of the humanoid in a DiagramBuilder (the plant is finalized)."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    model: ModelInstanceIndex
    mjcf: HumanoidMjcf
    torque_gains: np.ndarray  # (17,) N m per unit action: gear x max|ctrlrange|
    actuation: Gain  # input: action in [-1, 1]^17 (file's motor order) -> plant actuation
    parse_warnings: tuple[str, ...]  # what Drake's MJCF parser said it ignored

    @property
    def torso(self):
        return self.plant.GetBodyByName("torso", self.model)

    @property
    def actuator_names(self) -> list[str]:
        return [self.plant.get_joint_actuator(i).name() for i in self.plant.GetJointActuatorIndices(self.model)]


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record):
        self.messages.append(record.getMessage())


@contextmanager
def drake_warnings_collected():
    """Collect (instead of printing) the Drake warnings raised inside: the MJCF parser warns
    about every attribute it ignores (about 50 lines for humanoid.xml, each time), and the
    first context of a SceneGraph with a half-space that deformable contact ignores it
    (there are no deformable bodies here)."""
    logger = logging.getLogger("drake")
    handler, propagate = _Collect(), logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        yield handler.messages
    finally:
        logger.removeHandler(handler)
        logger.propagate = propagate


def contact_properties(friction: float = FRICTION, stiffness: float = CONTACT_STIFFNESS,
                       dissipation: float = HUNT_CROSSLEY_DISSIPATION,
                       relaxation_time: float = RELAXATION_TIME) -> ProximityProperties:
    props = ProximityProperties()
    props.AddProperty("material", "coulomb_friction", CoulombFriction(friction, friction))
    props.AddProperty("material", "point_contact_stiffness", stiffness)
    props.AddProperty("material", "hunt_crossley_dissipation", dissipation)
    props.AddProperty("material", "relaxation_time", relaxation_time)
    return props


def add_humanoid(builder, time_step: float = DEFAULT_TIME_STEP,
                 contact_approximation: str = DEFAULT_CONTACT_APPROXIMATION) -> Humanoid:
    """Add the plant + SceneGraph with the humanoid and its ground to `builder` (finalized)."""
    plant, scene_graph = add_point_contact_plant(builder, time_step, contact_approximation)
    mjcf = read_humanoid_mjcf(humanoid_xml_path())
    model, warnings = parse_mjcf(plant, mjcf, MODEL_NAME)
    remove_parsed_actuators(plant, model, mjcf)  # they depend on the joints rebuilt next
    _rebuild_multi_joint_bodies(plant, model, mjcf)
    gains, actuation = finish_mjcf_plant(builder, plant, scene_graph, model, mjcf, contact_properties())
    return Humanoid(plant, scene_graph, model, mjcf, gains, actuation, warnings)


def parse_mjcf(plant, mjcf: HumanoidMjcf, model_name: str, text: str | None = None
               ) -> tuple[ModelInstanceIndex, tuple[str, ...]]:
    """Drake's MJCF parser on the file `mjcf` was read from (or on `text`, the file's text
    edited: the half-cheetah's), which must define the one model `model_name`. Returns the
    model instance and what the parser warned about (collected, not printed)."""
    with drake_warnings_collected() as warnings:
        parser = Parser(plant)
        (model,) = parser.AddModels(str(mjcf.path)) if text is None else parser.AddModelsFromString(text, "xml")
    if plant.GetModelInstanceName(model) != model_name:
        raise ValueError(f"{mjcf.path}: expected a model named {model_name!r}, "
                         f"got {plant.GetModelInstanceName(model)!r}")
    return model, tuple(warnings)


def finish_mjcf_plant(builder, plant, scene_graph, model, mjcf: HumanoidMjcf, contact: ProximityProperties):
    """What every Gymnasium MJCF model needs after parsing (the module doc's items), shared by
    the humanoid and the half-cheetah (hpc_drake.cheetah.model): the file's motors (the parsed
    ones removed before), its joint springs, Finalize, `contact` on every collision geometry,
    MuJoCo's collision rule, and the action -> torque gain. Returns (gains, the Gain system)."""
    gains = add_file_actuators(plant, model, mjcf)
    add_joint_springs(plant, model, mjcf)
    plant.Finalize()
    # the actuation input is in actuator-index order: it must be the file's motors, in order
    if [plant.get_joint_actuator(i).name() for i in plant.GetJointActuatorIndices(model)] != \
            [m.name for m in mjcf.motors]:
        raise ValueError(f"{mjcf.path}: Drake's actuators are not in the file's motor order")
    set_contact_properties(plant, scene_graph, contact)
    filter_collisions_as_mujoco(plant, scene_graph, model, mjcf)
    actuation = builder.AddNamedSystem("action_to_torque", Gain(gains))
    builder.Connect(actuation.get_output_port(), plant.get_actuation_input_port(model))
    return gains, actuation


def body_pose_in_parent(mjcf: HumanoidMjcf, body: str) -> RigidTransform:
    pos, quat = mjcf.body_pose[body]
    return RigidTransform(Quaternion(np.asarray(quat) / np.linalg.norm(quat)), np.asarray(pos))


def remove_parsed_actuators(plant, model, mjcf: HumanoidMjcf) -> None:
    """Remove the parser's actuators (add_file_actuators adds the file's motors back, in order)."""
    for actuator in [plant.GetJointActuatorByName(m.name, model) for m in mjcf.motors]:
        plant.RemoveJointActuator(actuator)


def _rebuild_multi_joint_bodies(plant, model, mjcf: HumanoidMjcf) -> None:
    """Re-add the joints of every body with several hinges (see the module doc); its
    actuators must have been removed (remove_parsed_actuators)."""
    for body in mjcf.bodies:
        joints = mjcf.joints_of(body)
        if len(joints) < 2:
            continue
        X_PB = body_pose_in_parent(mjcf, body)
        for k, spec in enumerate(joints):
            if spec.type != "hinge":
                raise ValueError(f"{mjcf.path}: body {body!r} combines a {spec.type} joint with others")
            old = plant.GetJointByName(spec.name, model)
            parent, child = old.parent_body(), old.child_body()
            damping = old.default_damping()
            lower, upper = old.position_lower_limits(), old.position_upper_limits()
            plant.RemoveJoint(old)
            X_BJ = RigidTransform(np.asarray(spec.pos))
            # every intermediate body's frame is the parent's at q = 0; the last is the body's
            X_CJ = X_BJ if k == len(joints) - 1 else X_PB @ X_BJ
            on_parent = plant.AddFrame(FixedOffsetFrame(f"{spec.name}_on_parent", parent.body_frame(), X_PB @ X_BJ))
            on_child = plant.AddFrame(FixedOffsetFrame(f"{spec.name}_on_child", child.body_frame(), X_CJ))
            joint = plant.AddJoint(RevoluteJoint(spec.name, on_parent, on_child, np.asarray(spec.axis), damping))
            joint.set_position_limits(lower, upper)


def add_file_actuators(plant, model, mjcf: HumanoidMjcf) -> np.ndarray:
    """The file's motors in its order: effort limit gear x max|ctrlrange| (MuJoCo's torque is
    gear x ctrl), reflected inertia the joint's armature (as the parser sets it: rotor inertia
    armature / gear^2). Returns the gains gear x max|ctrlrange|."""
    armature = {j.name: j.armature for j in mjcf.joints}
    gains = []
    for motor in mjcf.motors:
        limit = motor.gear * max(abs(motor.ctrl_range[0]), abs(motor.ctrl_range[1]))
        if not np.isfinite(limit):
            raise ValueError(f"{mjcf.path}: motor {motor.name!r} has no finite ctrlrange")
        actuator = plant.AddJointActuator(motor.name, plant.GetJointByName(motor.joint, model), limit)
        actuator.set_default_gear_ratio(motor.gear)
        actuator.set_default_rotor_inertia(armature[motor.joint] / motor.gear**2)
        gains.append(limit)
    return np.array(gains)


def initial_positions(humanoid: Humanoid) -> np.ndarray:
    """The plant's positions (Drake order) at the file's initial pose, joints clamped into
    their limits (see the module doc)."""
    plant = humanoid.plant
    q = plant.GetDefaultPositions()
    return np.clip(q, plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits())


def joint_anchors_in_world(mjcf: HumanoidMjcf) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """hinge name -> (anchor, unit axis) in world at the file's initial pose, from the file
    alone (what MuJoCo calls xanchor and xaxis after mj_forward at qpos0)."""
    X_W = {"world": RigidTransform()}
    for body in mjcf.bodies:  # parents come first
        X_W[body] = X_W[mjcf.body_parent[body]] @ body_pose_in_parent(mjcf, body)
    return {j.name: (X_W[j.body] @ np.asarray(j.pos), X_W[j.body].rotation() @ np.asarray(j.axis))
            for j in mjcf.joints if j.type == "hinge"}


def add_joint_springs(plant, model, mjcf: HumanoidMjcf) -> None:
    """MuJoCo's passive joint springs (stiffness about springref), which the parser ignores."""
    for joint in mjcf.joints:
        if joint.stiffness > 0 and joint.type == "hinge":
            plant.AddForceElement(RevoluteSpring(plant.GetJointByName(joint.name, model),
                                                 joint.springref, joint.stiffness))
        elif joint.stiffness > 0:
            raise ValueError(f"{mjcf.path}: a spring on {joint.type} joint {joint.name!r} is not supported")


def set_contact_properties(plant, scene_graph, properties: ProximityProperties) -> None:
    """Explicit point-contact `properties` on every collision geometry (the floor included)."""
    inspector = scene_graph.model_inspector()
    source = plant.get_source_id()
    floors = []
    for body_index in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(body_index))
        for geometry in plant.GetCollisionGeometriesForBody(body):
            scene_graph.AssignRole(source, geometry, properties, RoleAssign.kReplace)
            if isinstance(inspector.GetShape(geometry), HalfSpace):
                floors.append((body, geometry))
    # the ground: the file's floor plane, a half-space on the world body with its top at z = 0
    if len(floors) != 1 or floors[0][0].index() != plant.world_body().index():
        raise ValueError(f"expected the file's floor as the one half-space on the world, got {len(floors)}")
    X_WG = inspector.GetPoseInFrame(floors[0][1])
    if not (np.allclose(X_WG.translation(), 0.0) and np.allclose(X_WG.rotation().matrix()[:, 2], [0, 0, 1])):
        raise ValueError(f"the floor half-space is not the plane z = 0: {X_WG}")


def filter_collisions_as_mujoco(plant, scene_graph, model, mjcf: HumanoidMjcf) -> None:
    """MuJoCo's collision rule between bodies (MjcfModel.geoms_collide): no contact between a
    body and its parent (filterparent, see the module doc), nor between bodies whose geoms'
    contype / conaffinity bitmasks exclude each other (half_cheetah.xml's body geoms collide
    with the floor only). Per body pair: a pair whose geoms the rule splits is not supported."""
    declaration = CollisionFilterDeclaration()
    names = ["world", *mjcf.bodies]
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            verdicts = {mjcf.geoms_collide(ga, gb) for ga in mjcf.geoms if ga.body == a
                        for gb in mjcf.geoms if gb.body == b}
            if len(verdicts) > 1:
                raise ValueError(f"{mjcf.path}: MuJoCo collides only some geoms of bodies {a!r} and {b!r}")
            if verdicts == {False}:
                bodies = [plant.world_body() if n == "world" else plant.GetBodyByName(n, model) for n in (a, b)]
                declaration.ExcludeBetween(*[GeometrySet(plant.GetCollisionGeometriesForBody(x)) for x in bodies])
    scene_graph.collision_filter_manager().Apply(declaration)


def lowest_point(humanoid: Humanoid, root_context) -> float:
    """The lowest point (world z) of a model's collision geometry (spheres, capsules); any
    handle with a `scene_graph` (the half-cheetah's too)."""
    sg = humanoid.scene_graph
    query = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(root_context))
    inspector = query.inspector()
    lowest = np.inf
    for geometry in inspector.GetAllGeometryIds(Role.kProximity):
        if inspector.GetFrameId(geometry) == inspector.world_frame_id():
            continue  # the floor
        shape, X_WG = inspector.GetShape(geometry), query.GetPoseInWorld(geometry)
        if isinstance(shape, Capsule):  # along its z axis
            ends = [X_WG @ np.array([0.0, 0.0, s * shape.length() / 2]) for s in (-1, 1)]
            lowest = min(lowest, min(e[2] for e in ends) - shape.radius())
        elif isinstance(shape, Sphere):
            lowest = min(lowest, X_WG.translation()[2] - shape.radius())
        else:
            raise ValueError(f"unexpected collision shape {type(shape).__name__} ({inspector.GetName(geometry)})")
    return float(lowest)

