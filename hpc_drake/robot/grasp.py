"""Where the fingers close: the grasp point in the ee frame and the finger contact angle.

The constants are computed by `compute_grasp()` (signed-distance queries between the finger
capsules and the box placed at the grasp point) and checked by tests/test_workcell.py.
"""

from __future__ import annotations

import numpy as np

# Box centre in the ee frame when held: on the ee z axis (the approach direction), DEPTH in
# front of the ee origin. The box faces are aligned with the ee axes; the thumb (finger_1)
# presses the face at ee -y, fingers 2 and 3 the face at ee +y.
# The fingertips close at ee z ~ 0.034 (their contact points with the box, compute_grasp), so
# any depth that keeps that inside the box's faces works; 0.025 puts the contacts 9 mm below
# the box centre and keeps the fingertips ~2 cm above the table when the box stands on it.
GRASP_DEPTH = 0.025  # m, along ee z (the box spans ee z in [-0.005, 0.055])
# The single thumb and the finger pair sit at different radii: this shift towards the thumb
# makes all three touch at the same angle (balance_y_offset()).
GRASP_Y_OFFSET = -0.00208
GRASP_POINT_IN_EE = np.array([0.0, GRASP_Y_OFFSET, GRASP_DEPTH])
FINGER_CONTACT_ANGLE = 0.6232  # rad: all three fingers touch the held box (compute_grasp)
FINGERTIP_CONTACT_Z_IN_EE = 0.034  # m: where along ee z the fingertips meet the box
# The scripted grasps (systems.scripted.ScriptedGrasping, control.scripted_pick) hover the ee
# this far straight above its grasp pose, then descend. The picking task's reaching target,
# tasks.picking.PREGRASP_HEIGHT (0.12), is another number on purpose: it is a feature the
# trained policies saw, and each value is what its shipped results were measured with.
APPROACH_HEIGHT = 0.10  # m


def compute_grasp(depth: float = GRASP_DEPTH, y_offset: float = GRASP_Y_OFFSET,
                  tol: float = 1e-5):
    """Per-finger contact angles (3,) and the contact points in ee, for a box at the grasp point.

    Builds a throw-away plant (arm + hand + a free box), puts the arm at q = 0 and the box at
    (0, y_offset, depth) in ee; bisects each finger's angle to signed distance 0.
    """
    from pydrake.geometry import Box
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.multibody.tree import SpatialInertia
    from pydrake.systems.framework import DiagramBuilder

    from hpc_drake.robot import scene
    from hpc_drake.robot.model import EE_FRAME, FINGER_BODIES, add_jaco2

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    arm, hand = add_jaco2(plant)
    body = plant.AddRigidBody("box", plant.AddModelInstance("box"),
                              SpatialInertia.SolidBoxWithDensity(100, *scene.BOX_SIZE))
    box_id = plant.RegisterCollisionGeometry(body, RigidTransform(), Box(*scene.BOX_SIZE), "box",
                                             _props())
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    pc = plant.GetMyMutableContextFromRoot(context)
    sgc = scene_graph.GetMyContextFromRoot(context)
    ee = plant.GetFrameByName(EE_FRAME, arm)
    X_WE = ee.CalcPoseInWorld(pc)
    plant.SetFreeBodyPose(pc, body, X_WE @ RigidTransform([0.0, y_offset, depth]))
    inspector = scene_graph.model_inspector()
    finger_geoms = [inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(
        plant.GetBodyByName(n, hand).index()), _proximity()) for n in FINGER_BODIES]

    def distance(i, angle):
        q = plant.GetPositions(pc, hand)
        q[i] = angle
        plant.SetPositions(pc, hand, q)
        query = scene_graph.get_query_output_port().Eval(sgc)
        best = None
        for g in finger_geoms[i]:
            r = query.ComputeSignedDistancePairClosestPoints(g, box_id)
            if best is None or r.distance < best.distance:
                best = r
        return best

    angles, points = np.zeros(3), np.zeros((3, 3))
    for i in range(3):
        lo, hi = 0.0, 2.0
        while hi - lo > tol:
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if distance(i, mid).distance > 0 else (lo, mid)
        angles[i] = (lo + hi) / 2
        r = distance(i, angles[i])
        X_WG = inspector.GetPoseInFrame(r.id_A)  # finger geometry in its body frame
        X_WF = plant.EvalBodyPoseInWorld(pc, plant.GetBodyByName(FINGER_BODIES[i], hand))
        p_W = X_WF @ X_WG @ r.p_ACa
        points[i] = X_WE.inverse() @ p_W
        q = plant.GetPositions(pc, hand)
        q[i] = 0.0
        plant.SetPositions(pc, hand, q)
    return angles, points


def balance_y_offset(depth: float = GRASP_DEPTH, iterations: int = 20) -> float:
    """The box y offset (in ee) at which the thumb and the finger pair touch at the same angle."""
    lo, hi = -0.006, 0.006
    for _ in range(iterations):
        mid = (lo + hi) / 2
        angles, _ = compute_grasp(depth, mid)
        lo, hi = (lo, mid) if angles[0] > angles[1] else (mid, hi)
    return (lo + hi) / 2


def _proximity():
    from pydrake.geometry import Role

    return Role.kProximity


def _props():
    from pydrake.geometry import ProximityProperties

    return ProximityProperties()
