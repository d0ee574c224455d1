"""The Jaco2 workcell: MultibodyPlant (discrete, SAP) + SceneGraph with table, box, marker
(and, for placing_bin, a bin around the destination).

`make_workcell(builder)` adds the systems and returns a `Workcell` of handles. Its methods
are the feature queries and reset setters the tasks call on a *plant* context.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import (
    Box,
    CollisionFilterDeclaration,
    GeometrySet,
    ProximityProperties,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, SpatialInertia, UnitInertia
from pydrake.geometry import SceneGraph

from hpc_drake.point_contact import DEFAULT_CONTACT_APPROXIMATION, add_point_contact_plant
from hpc_drake.robot import scene
from hpc_drake.robot.grasp import FINGER_CONTACT_ANGLE, GRASP_POINT_IN_EE
from hpc_drake.robot.model import (
    EE_FRAME,
    FINGER_BODIES,
    FINGER_JOINTS,
    HAND_BODY,
    add_jaco2,
)

# 5 ms (10 plant steps per 50 ms policy step): SAP holds the box at rest and in the grasp as
# at 2-2.5 ms and tracking is the same, at less than half the cost (benchmarks/sim_speed.py:
# plant alone ~1.1 ms vs ~2.0 ms (2.5 ms step) and ~2.5 ms (2 ms step) per 50 ms simulated).
DEFAULT_TIME_STEP = 0.005  # s
# Corner spheres carry the box's contact with the table: point contact gives one point per
# geometry pair, so a box-on-box contact rocks; four+ corner points rest flat and cheaply.
BOX_CORNER_RADIUS = 0.002


def bodies_touch(contact_results, body, others) -> bool:
    """Whether `body` (a BodyIndex) is in point contact with any BodyIndex in `others`."""
    # compared as ints: hashing and comparing BodyIndex objects costs several times more, and
    # this runs twice per policy step
    body, others = int(body), {int(b) for b in others}
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        a, b = int(info.bodyA_index()), int(info.bodyB_index())
        if (a == body and b in others) or (b == body and a in others):
            return True
    return False


@dataclass
class Workcell:
    plant: MultibodyPlant
    scene_graph: SceneGraph
    arm: ModelInstanceIndex
    hand: ModelInstanceIndex
    box: ModelInstanceIndex
    destination_instance: ModelInstanceIndex
    ee_frame: object
    box_body: object
    destination_body: object
    finger_joints: tuple
    hand_bodies: frozenset = field(default_factory=frozenset)  # link_6 + fingers (touch)
    has_bin: bool = False  # make_workcell(with_bin=True): the bin's walls stand on the table

    # ---- feature queries (plant context) -------------------------------------------------
    def arm_q(self, context) -> np.ndarray:
        return self.plant.GetPositions(context, self.arm)

    def ee_pose(self, context) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), rotation matrix (3, 3)) of the ee frame in world."""
        X = self.ee_frame.CalcPoseInWorld(context)
        return X.translation().copy(), X.rotation().matrix().copy()

    def finger_angles(self, context) -> np.ndarray:
        return self.plant.GetPositions(context, self.hand)

    def finger_angle(self, context) -> float:
        """Mean of the three finger joint angles (rad), theta_g."""
        return float(np.mean(self.plant.GetPositions(context, self.hand)))

    def box_pose(self, context) -> tuple[np.ndarray, np.ndarray]:
        X = self.plant.EvalBodyPoseInWorld(context, self.box_body)
        return X.translation().copy(), X.rotation().matrix().copy()

    def box_velocity(self, context) -> np.ndarray:
        """Spatial velocity [w; v] of the box in world (6,)."""
        return self.plant.EvalBodySpatialVelocityInWorld(context, self.box_body).get_coeffs().copy()

    def destination(self, context) -> np.ndarray:
        return self.plant.EvalBodyPoseInWorld(context, self.destination_body).translation().copy()

    def touch(self, context) -> bool:
        """True when any finger or the hand is in contact with the box (contact results)."""
        return bodies_touch(self.plant.get_contact_results_output_port().Eval(context),
                            self.box_body.index(), self.hand_bodies)

    # ---- state setters for resets (plant context) -----------------------------------------
    def set_arm_q(self, context, q) -> None:
        """Arm joint angles (6,), arm velocities zeroed."""
        q = np.asarray(q, float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"arm q must be 6 finite numbers, got {q!r}")
        self.plant.SetPositions(context, self.arm, q)
        self.plant.SetVelocities(context, self.arm, np.zeros(6))

    def set_finger_angles(self, context, angle) -> None:
        """All three fingers to `angle` (scalar) or to 3 angles; finger velocities zeroed."""
        angles = np.broadcast_to(np.asarray(angle, float), (3,)).copy()
        lo, hi = scene.FINGER_RANGE
        if not np.all(np.isfinite(angles)) or np.any(angles < lo) or np.any(angles > hi):
            raise ValueError(f"finger angles must be finite and in [{lo}, {hi}], got {angles}")
        self.plant.SetPositions(context, self.hand, angles)
        self.plant.SetVelocities(context, self.hand, np.zeros(3))

    def set_box_pose(self, context, position, rotation=None) -> None:
        """Box centre position (3,) and rotation (RotationMatrix, 3x3 array, or yaw angle)."""
        p = np.asarray(position, float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"box position must be 3 finite numbers, got {position!r}")
        if rotation is None:
            R = RotationMatrix()
        elif np.isscalar(rotation):
            R = RotationMatrix.MakeZRotation(float(rotation))
        elif isinstance(rotation, RotationMatrix):
            R = rotation
        else:
            R = RotationMatrix(np.asarray(rotation, float))
        self.plant.SetFreeBodyPose(context, self.box_body, RigidTransform(R, p))
        self.plant.SetFreeBodySpatialVelocity(context, self.box_body, _zero_velocity())

    def set_box_on_table(self, context, xy, yaw: float = 0.0) -> None:
        self.set_box_pose(context, [xy[0], xy[1], scene.BOX_REST_Z], yaw)

    def set_destination(self, context, position, yaw: float = 0.0) -> None:
        """The destination marker at `position` (3,), turned `yaw` (rad) about world z."""
        p = np.asarray(position, float)
        if p.shape != (3,) or not np.all(np.isfinite(p)) or not np.isfinite(yaw):
            raise ValueError(f"destination must be 3 finite numbers and a finite yaw, got {position!r}, {yaw!r}")
        self.plant.SetFreeBodyPose(context, self.destination_body,
                                   RigidTransform(RotationMatrix.MakeZRotation(float(yaw)), p))
        self.plant.SetFreeBodySpatialVelocity(context, self.destination_body, _zero_velocity())

    def set_box_held(self, context, offset=(0.0, 0.0, 0.0)) -> float:
        """Put the box between the fingers of the hand as posed in `context`, fingers closed on it.

        Set the arm first. The box centre goes to the grasp point (GRASP_POINT_IN_EE) moved by
        `offset` (ee frame: along the finger pads (x) or deeper into the hand (z), as real
        grasps hold it), its axes along the ee frame's; the fingers go to the angle where they
        touch its faces.
        Returns the finger command that keeps it held (contact angle + squeeze margin); give
        that to the gripper (e.g. ActionToTarget.reset) so the PD squeezes from the first step.
        """
        X_WE = self.ee_frame.CalcPoseInWorld(context)
        offset = np.asarray(offset, dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise ValueError(f"held box offset must be a finite 3-vector, got {offset!r}")
        X_WB = X_WE @ RigidTransform(np.asarray(GRASP_POINT_IN_EE) + offset)
        self.set_box_pose(context, X_WB.translation(), X_WB.rotation())
        # a hair past first contact, so the contact exists (and `touch` is true) from the start
        self.set_finger_angles(context, FINGER_CONTACT_ANGLE + 0.005)
        return HOLD_FINGER_COMMAND


# The gripper command that squeezes a held box: past the contact angle, so the finger PD
# squeezes in proportion to how far it is past contact (a soft spring, see models/jaco2).
HOLD_FINGER_COMMAND = min(FINGER_CONTACT_ANGLE + 0.3, scene.FINGER_COMMAND_MAX)


def _zero_velocity():
    from pydrake.multibody.math import SpatialVelocity

    return SpatialVelocity(np.zeros(3), np.zeros(3))


def _friction(mu: float) -> ProximityProperties:
    props = ProximityProperties()
    props.AddProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
    return props


def make_workcell(builder, time_step: float = DEFAULT_TIME_STEP,
                  contact_approximation: str = DEFAULT_CONTACT_APPROXIMATION,
                  with_bin: bool = False) -> Workcell:
    """Add the workcell's MultibodyPlant + SceneGraph to `builder` (finalized plant).

    Contact: point contact (cheap; hydroelastic is not needed for a rigid 17 g box) solved by
    a SAP-family discrete approximation (`lagged` by default; `sap`, `similar`). Never TAMSI.
    with_bin: four walls around the destination region (tasks.placing_bin; _add_bin). Without
    them the plant is exactly as before the bin existed: every other task's numerics are unchanged.
    """
    plant, scene_graph = add_point_contact_plant(builder, time_step, contact_approximation)

    arm, hand = add_jaco2(plant, RigidTransform(scene.ROBOT_BASE_XYZ))

    # Table: a box welded to the world, its top face at TABLE_TOP_Z.
    size = scene.TABLE_SIZE
    X_WT = RigidTransform([*scene.TABLE_CENTER_XY, scene.TABLE_TOP_Z - size[2] / 2])
    table_id = plant.RegisterCollisionGeometry(plant.world_body(), X_WT, Box(*size), "table",
                                               _friction(scene.TABLE_FRICTION))
    plant.RegisterVisualGeometry(plant.world_body(), X_WT, Box(*size), "table_visual",
                                 np.array([0.72, 0.6, 0.45, 1.0]))

    # The box: a free body. Its box shape touches fingers and hand; its corner spheres rest on
    # the table (the box shape vs the table is filtered out below).
    box = plant.AddModelInstance("box")
    bx, by, bz = scene.BOX_SIZE
    inertia = SpatialInertia.SolidBoxWithDensity(scene.BOX_DENSITY, bx, by, bz)
    box_body = plant.AddRigidBody("box", box, inertia)
    box_shape_id = plant.RegisterCollisionGeometry(box_body, RigidTransform(), Box(bx, by, bz),
                                                   "box_collision", _friction(scene.BOX_FRICTION))
    r = BOX_CORNER_RADIUS
    for i, signs in enumerate(itertools.product((-1, 1), repeat=3)):
        corner = np.array(signs) * (np.array(scene.BOX_SIZE) / 2 - r)
        plant.RegisterCollisionGeometry(box_body, RigidTransform(corner), Sphere(r),
                                        f"box_corner_{i}", _friction(scene.BOX_FRICTION))
    plant.RegisterVisualGeometry(box_body, RigidTransform(), Box(bx, by, bz), "box_visual",
                                 np.array([0.85, 0.2, 0.15, 1.0]))

    # Destination marker: a visual-only free body with gravity disabled for its instance. With
    # no collision and no gravity nothing acts on it, so it stays wherever a reset puts it
    # (set_destination), in the same context as everything else: no rebuild per episode.
    destination = plant.AddModelInstance("destination")
    marker = plant.AddRigidBody("destination_marker", destination,
                                SpatialInertia(1e-3, np.zeros(3), UnitInertia.SolidSphere(0.02)))
    plant.RegisterVisualGeometry(marker, RigidTransform(), Sphere(scene.DESTINATION_RADIUS),
                                 "destination_visual", np.array([0.1, 0.8, 0.2, 0.5]))
    plant.mutable_gravity_field().set_enabled(destination, False)
    if with_bin:
        _add_bin(plant)

    plant.Finalize()

    box_default = RigidTransform([*scene.BOX_DEFAULT_XY, scene.BOX_REST_Z])
    plant.SetDefaultFloatingBaseBodyPose(box_body, box_default)
    plant.SetDefaultFloatingBaseBodyPose(marker, RigidTransform(scene.DESTINATION_CENTER))
    plant.SetDefaultPositions(arm, scene.READY_Q)

    # Filter the box's box shape against the table (corner spheres carry that contact).
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeBetween(GeometrySet(box_shape_id), GeometrySet(table_id)))

    hand_bodies = frozenset([plant.GetBodyByName(HAND_BODY, arm).index()]
                            + [plant.GetBodyByName(n, hand).index() for n in FINGER_BODIES])
    return Workcell(
        plant=plant,
        scene_graph=scene_graph,
        arm=arm,
        hand=hand,
        box=box,
        destination_instance=destination,
        ee_frame=plant.GetFrameByName(EE_FRAME, arm),
        box_body=box_body,
        destination_body=marker,
        finger_joints=tuple(plant.GetJointByName(n, hand) for n in FINGER_JOINTS),
        hand_bodies=hand_bodies,
        has_bin=with_bin,
    )


def _add_bin(plant) -> None:
    """The bin: four walls welded to the world around the destination region, standing on the
    table (it is their floor). Welded, they cost no state and never move, whatever pushes them;
    the destination moves inside (scene.DESTINATION_HALF_RANGE), so the walls are
    BIN_INNER_HALF_WIDTH - 5 cm to + 5 cm from it."""
    w, t, h = scene.BIN_INNER_HALF_WIDTH, scene.BIN_WALL_THICKNESS, scene.BIN_WALL_HEIGHT
    cx, cy = scene.BIN_CENTER_XY
    length = 2 * (w + t)  # each wall spans the outer width: the corners are closed
    for i, (x, y, sx, sy) in enumerate(((w + t / 2, 0, t, length), (-w - t / 2, 0, t, length),
                                         (0, w + t / 2, length, t), (0, -w - t / 2, length, t))):
        X_WB, shape = RigidTransform([cx + x, cy + y, scene.TABLE_TOP_Z + h / 2]), Box(sx, sy, h)
        plant.RegisterCollisionGeometry(plant.world_body(), X_WB, shape, f"bin_wall_{i}", _friction(scene.BIN_FRICTION))
        plant.RegisterVisualGeometry(plant.world_body(), X_WB, shape, f"bin_wall_{i}_visual",
                                     np.array([0.45, 0.5, 0.6, 1.0]))
