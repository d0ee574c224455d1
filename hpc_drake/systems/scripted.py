"""Scripted (predefined) Gaussian primitives and meta-policies.

Each primitive is a callable `obs -> (mean, std)` over its own task's features (spec order,
hpc_drake.tasks.spec) giving the PRE-tanh Gaussian of its action, with a fixed std: usable
anywhere a trained primitive is (PrimitiveSystem, compose, the envs). Each meta-policy is a
callable `obs -> weights` (on the simplex) over its task's features. All are stateless
functions of the observation and accept a single observation (n,) or a batch (..., n).

Action semantics (hpc_drake/control/action_to_target.py): the action a = tanh(mean) moves the
end-effector (EE) target by a[0:3] / 25 m and rotates it by the world-frame rotation vector
a[3:6] / 5 rad; a[6] / 10 is added to the finger angle command (positive closes). For small
values tanh(x) ~ x, so a pre-tanh mean of 25 * k * error moves a fraction k of the position
error per policy step; large errors saturate at 4 cm (0.2 rad) per step.

The geometric constants below depend on the robot workcell (EE frame, hand, table, box) and
are meant to be tuned there; every class takes them as constructor arguments too.
EE frame convention: its z axis points out of the hand toward the fingertips (a tool frame
that points down at the table in the ready pose). The grasp geometry and the box's rest
height come from the workcell (hpc_drake.robot.grasp, hpc_drake.robot.scene).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from hpc_drake.control.action_to_target import POSITION_SCALE, ROTATION_SCALE
from hpc_drake.robot import grasp as robot_grasp
from hpc_drake.rotations import WORLD_DOWN, orientation_error, rotation_from_6d, rotation_vector  # noqa: F401
from hpc_drake.rotations import cross as _cross  # noqa: F401
from hpc_drake.rotations import row_norm as _norm
from hpc_drake.rotations import tool_axis_error
from hpc_drake.robot import scene
from hpc_drake.tasks.base import LIFTED_CLEARANCE, box_lifted, grasp_ee_position
from hpc_drake.tasks.spec import get_task

# --- shared -------------------------------------------------------------------------------
SCRIPTED_STD = 0.3  # pre-tanh std of every scripted primitive's Gaussian (all dims)
# pre-tanh action per metre: 1.5x the error per step, since the OSC covers only part of an
# increment within one step (1 / POSITION_SCALE is one error's worth)
POSITION_GAIN = 1.5 / POSITION_SCALE
ORIENTATION_GAIN = 1.5 / ROTATION_SCALE  # pre-tanh action per radian, likewise
TOOL_AXIS_DOWN = WORLD_DOWN  # target direction of the EE z axis (world)
TOUCH_THRESHOLD = 0.5  # touch feature above this = the hand touches the object
GRIPPER_ACTION = 2.0  # pre-tanh gripper magnitude: tanh(2) = 0.96 -> ~0.1 rad per step

# --- grasping -------------------------------------------------------------------------------
# The workcell's grasp geometry (hpc_drake.robot.grasp, computed against the hand model): the
# box centre sits at GRASP_POINT_IN_EE in the EE frame when held, and the fingers touch it at
# FINGER_CONTACT_ANGLE. The EE goes to object - R_DOWN @ GRASP_POINT_IN_EE, as the tasks'
# grasp_ee_position (hpc_drake.tasks.base) computes it.
APPROACH_HEIGHT = robot_grasp.APPROACH_HEIGHT  # m, hover height of the EE above the grasp pose
DESCEND_XY_TOLERANCE = 0.02  # m, descend only when the EE is this close above the grasp pose
GRASP_TOLERANCE = 0.015  # m, close the fingers when the EE is this close to the grasp pose
# closed = within 0.05 rad of the angle at which the fingers meet the held box
FINGER_CLOSED_ANGLE = robot_grasp.FINGER_CONTACT_ANGLE - 0.05  # rad
LIFT_ACTION = 0.5  # pre-tanh dz while lifting: tanh(0.5) / 25 = 1.8 cm per step

# --- releasing ----------------------------------------------------------------------------
RELEASE_TOLERANCE = 0.02  # m, open when the object is this close to the destination
RETREAT_ACTION = 0.3  # pre-tanh dz once the object is let go (move the hand away, up)

# --- meta-policies ------------------------------------------------------------------------
PICK_SWITCH_DISTANCE = 0.15  # m, EE-to-grasp-pose distance below which grasping takes over
# (the picking task's reaching target is a pre-grasp pose tasks.picking.PREGRASP_HEIGHT above the grasp pose)
PLACE_SWITCH_XY = 0.05  # m, object-to-destination xy distance below which releasing takes over
BLEND_WIDTH = 0.01  # m, width of the logistic blend between two level-1 primitives
OBJECT_REST_Z = scene.BOX_REST_Z  # m, height of the box centre resting on the table
# the box counts as lifted (touched, this far above its rest height) by the tasks' own rule,
# which also switches pick_and_place's reach target from pre-grasp to place



@functools.lru_cache(maxsize=None)
def _layout(task: str) -> tuple[int, tuple[tuple[str, slice], ...]]:
    spec = get_task(task)
    return spec.observation_dim, tuple(spec.feature_slices.items())


def _split(obs: np.ndarray, task: str) -> dict[str, np.ndarray]:
    dim, slices = _layout(task)
    obs = np.asarray(obs, dtype=float)
    if obs.shape[-1:] != (dim,):
        raise ValueError(f"{task}: observation has shape {obs.shape}, expected (..., {dim})")
    return {name: obs[..., sl] for name, sl in slices}


def _logistic(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))  # overflow-free sigmoid


class _ScriptedPrimitive:
    """Base: `task`, `obs_dim`, `act_dim` and a fixed std, like a trained primitive."""

    task: str

    def __init__(self, std: float = SCRIPTED_STD):
        if not std > 0:
            raise ValueError(f"std must be > 0, got {std!r}")
        spec = get_task(self.task)
        self.obs_dim, self.act_dim, self.std = spec.observation_dim, spec.action_dim, float(std)

    def _gaussian(self, mean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return mean, np.full_like(mean, self.std)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(std={self.std})"


class ScriptedReaching(_ScriptedPrimitive):
    """Proportional in pose space toward (p_r, q_r): a 6-D pose increment."""

    task = "reaching"

    def __init__(self, std=SCRIPTED_STD, position_gain=POSITION_GAIN, orientation_gain=ORIENTATION_GAIN):
        super().__init__(std)
        self.position_gain, self.orientation_gain = position_gain, orientation_gain

    def __call__(self, obs):
        f = _split(obs, self.task)
        dp = f["reach_target_position"] - f["ee_position"]
        dr = orientation_error(f["ee_orientation"], f["reach_target_orientation"])
        return self._gaussian(np.concatenate([self.position_gain * dp, self.orientation_gain * dr], -1))


class ScriptedGrasping(_ScriptedPrimitive):
    """Approach above the object, descend, close around it, lift once closed and touching."""

    task = "grasping"

    def __init__(self, std=SCRIPTED_STD, position_gain=POSITION_GAIN, orientation_gain=ORIENTATION_GAIN,
                 approach_height=APPROACH_HEIGHT,
                 descend_xy_tolerance=DESCEND_XY_TOLERANCE, grasp_tolerance=GRASP_TOLERANCE,
                 finger_closed_angle=FINGER_CLOSED_ANGLE, lift_action=LIFT_ACTION,
                 gripper_action=GRIPPER_ACTION):
        super().__init__(std)
        self.position_gain, self.orientation_gain = position_gain, orientation_gain
        self.approach_height = approach_height
        self.descend_xy_tolerance, self.grasp_tolerance = descend_xy_tolerance, grasp_tolerance
        self.finger_closed_angle, self.lift_action = finger_closed_angle, lift_action
        self.gripper_action = gripper_action

    def grasp_point(self, object_position):
        """Where the EE point goes to grasp (grasp_ee_position)."""
        return grasp_ee_position(object_position)

    def phase(self, obs) -> np.ndarray:
        """0 approach (above), 1 descend, 2 close, 3 lift -- per observation."""
        f = _split(obs, self.task)
        if f["ee_position"].ndim == 1:
            return np.array(self._phase_single(f, self.grasp_point(f["object_position"])))
        err = self.grasp_point(f["object_position"]) - f["ee_position"]
        xy = _norm(err[..., :2], keepdims=False)
        dist = _norm(err, keepdims=False)
        touching = f["touch"][..., 0] > TOUCH_THRESHOLD
        closed = f["finger_angle"][..., 0] >= self.finger_closed_angle
        close = (dist < self.grasp_tolerance) | (touching & (xy < self.descend_xy_tolerance))
        return np.select(
            [closed & touching, close, xy < self.descend_xy_tolerance], [3, 2, 1], default=0
        )

    def _phase_single(self, f, grasp) -> int:
        """phase() of one observation, in Python floats (the 1-D fast path; same rules)."""
        e0, e1, e2 = (grasp - f["ee_position"]).tolist()
        xy = math.sqrt(e0 * e0 + e1 * e1)
        dist = math.sqrt(xy * xy + e2 * e2)
        touching = f["touch"][0] > TOUCH_THRESHOLD
        closed = f["finger_angle"][0] >= self.finger_closed_angle
        if closed and touching:
            return 3
        if dist < self.grasp_tolerance or (touching and xy < self.descend_xy_tolerance):
            return 2
        return 1 if xy < self.descend_xy_tolerance else 0

    def _mean_single(self, f) -> np.ndarray:
        grasp = self.grasp_point(f["object_position"])
        phase = self._phase_single(f, grasp)
        if phase == 3:
            move = np.array([0.0, 0.0, self.lift_action])
        else:
            target = grasp - self.approach_height * TOOL_AXIS_DOWN if phase == 0 else grasp
            move = self.position_gain * (target - f["ee_position"])
        turn = self.orientation_gain * tool_axis_error(f["ee_orientation"])
        gripper = self.gripper_action if phase >= 2 else -self.gripper_action
        return np.concatenate([move, turn, [gripper]])

    def __call__(self, obs):
        f = _split(obs, self.task)
        if f["ee_position"].ndim == 1:
            return self._gaussian(self._mean_single(f))
        phase = self.phase(obs)[..., None]
        grasp = self.grasp_point(f["object_position"])
        above = grasp - self.approach_height * TOOL_AXIS_DOWN
        target = np.where(phase == 0, above, grasp)
        move = self.position_gain * (target - f["ee_position"])
        lift = np.broadcast_to(np.array([0.0, 0.0, self.lift_action]), move.shape)
        move = np.where(phase == 3, lift, move)
        turn = self.orientation_gain * tool_axis_error(f["ee_orientation"])
        gripper = np.where(phase >= 2, self.gripper_action, -self.gripper_action)
        return self._gaussian(np.concatenate([move, turn, gripper], -1))


class ScriptedReleasing(_ScriptedPrimitive):
    """Carry the object to the destination (its error drives the EE), open when there."""

    task = "releasing"

    def __init__(self, std=SCRIPTED_STD, position_gain=POSITION_GAIN, orientation_gain=ORIENTATION_GAIN,
                 release_tolerance=RELEASE_TOLERANCE, retreat_action=RETREAT_ACTION,
                 gripper_action=GRIPPER_ACTION):
        super().__init__(std)
        self.position_gain, self.orientation_gain = position_gain, orientation_gain
        self.release_tolerance, self.retreat_action = release_tolerance, retreat_action
        self.gripper_action = gripper_action

    def _mean_single(self, f) -> np.ndarray:
        """One observation, in Python floats where it pays (the 1-D fast path; same rules)."""
        err = f["destination"] - f["object_position"]
        e0, e1, e2 = err.tolist()
        arrived = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2) < self.release_tolerance
        let_go = f["touch"][0] <= TOUCH_THRESHOLD
        move = np.array([0.0, 0.0, self.retreat_action]) if let_go else self.position_gain * err
        turn = self.orientation_gain * tool_axis_error(f["ee_orientation"])
        gripper = -self.gripper_action if (arrived or let_go) else self.gripper_action
        return np.concatenate([move, turn, [gripper]])

    def __call__(self, obs):
        f = _split(obs, self.task)
        if f["destination"].ndim == 1:
            return self._gaussian(self._mean_single(f))
        err = f["destination"] - f["object_position"]
        arrived = _norm(err) < self.release_tolerance
        let_go = f["touch"] <= TOUCH_THRESHOLD  # nothing in the hand: open and move away
        retreat = np.broadcast_to(np.array([0.0, 0.0, self.retreat_action]), err.shape)
        move = np.where(let_go, retreat, self.position_gain * err)
        turn = self.orientation_gain * tool_axis_error(f["ee_orientation"])
        gripper = np.where(arrived | let_go, -self.gripper_action, self.gripper_action)
        return self._gaussian(np.concatenate([move, turn, gripper], -1))


# --- meta-policies ---------------------------------------------------------------------------
@dataclass
class ScriptedPickingMeta:
    """Picking's weights over (reaching, grasping): reaching far from the object, grasping near."""

    switch_distance: float = PICK_SWITCH_DISTANCE
    blend_width: float = BLEND_WIDTH
    task: str = "picking"

    def __call__(self, obs):
        f = _split(obs, self.task)
        grasp = grasp_ee_position(f["object_position"])
        dist = _norm(grasp - f["ee_position"])
        w_grasp = _logistic((self.switch_distance - dist) / self.blend_width)
        return np.concatenate([1.0 - w_grasp, w_grasp], -1)


@dataclass
class ScriptedPlacingMeta:
    """Placing's weights over (reaching, releasing): reaching until the object is above the
    destination (xy), then releasing."""

    switch_xy: float = PLACE_SWITCH_XY
    blend_width: float = BLEND_WIDTH
    task: str = "placing"

    def __call__(self, obs):
        f = _split(obs, self.task)
        xy = _norm(f["destination"][..., :2] - f["object_position"][..., :2])
        w_release = _logistic((self.switch_xy - xy) / self.blend_width)
        return np.concatenate([1.0 - w_release, w_release], -1)


@dataclass
class ScriptedPickAndPlaceMeta:
    """Level 3's weights over (picking, placing): picking until the object is lifted (held and
    LIFTED_CLEARANCE above its rest height) or already near the destination, then placing."""

    object_rest_z: float = OBJECT_REST_Z
    lifted_clearance: float = LIFTED_CLEARANCE
    finger_closed_angle: float = FINGER_CLOSED_ANGLE
    switch_xy: float = PLACE_SWITCH_XY
    task: str = "pick_and_place"

    def __call__(self, obs):
        f = _split(obs, self.task)
        closed = f["finger_angle"] >= self.finger_closed_angle  # held: touched with the fingers closed
        lifted = closed & box_lifted(f["object_position"][..., 2:3], f["touch"] > TOUCH_THRESHOLD,
                                     self.object_rest_z, self.lifted_clearance)
        xy = _norm(f["destination"][..., :2] - f["object_position"][..., :2])
        placing = (lifted | (xy < self.switch_xy)).astype(float)
        return np.concatenate([1.0 - placing, placing], -1)


class ScriptedPickAndPlaceLevel1Meta:
    """pick_and_place_level1's weights over (reaching, grasping, releasing): the hierarchy's
    scripted rules flattened -- level 3's stage (picking or placing), and within it that
    level-2 rule's weights over its two skills."""

    task = "pick_and_place_level1"

    def __init__(self):
        self.stage = ScriptedPickAndPlaceMeta(task=self.task)
        self.picking = ScriptedPickingMeta(task=self.task)
        self.placing = ScriptedPlacingMeta(task=self.task)

    def __call__(self, obs):
        placing = self.stage(obs)[..., 1:2]
        pick, place = self.picking(obs), self.placing(obs)
        reach = (1.0 - placing) * pick[..., 0:1] + placing * place[..., 0:1]
        return np.concatenate([reach, (1.0 - placing) * pick[..., 1:2], placing * place[..., 1:2]], -1)


SCRIPTED_PRIMITIVES = {"reaching": ScriptedReaching, "grasping": ScriptedGrasping, "releasing": ScriptedReleasing}
SCRIPTED_META_POLICIES = {
    "picking": ScriptedPickingMeta,
    "placing": ScriptedPlacingMeta,
    "pick_and_place": ScriptedPickAndPlaceMeta,
    "pick_and_place_level1": ScriptedPickAndPlaceLevel1Meta,
    # picking's distance switch; the box's yaw is not among what it reads
    "picking_yawed": lambda: ScriptedPickingMeta(task="picking_yawed"),
    # placing's xy switch; the destination's yaw is not among what it reads
    "placing_yawed": lambda: ScriptedPlacingMeta(task="placing_yawed"),
    # placing's xy switch; the bin's walls are not among what it reads
    "placing_bin": lambda: ScriptedPlacingMeta(task="placing_bin"),
}


def scripted_primitive(task: str) -> _ScriptedPrimitive:
    """A fresh scripted primitive for the level-1 `task`."""
    if task not in SCRIPTED_PRIMITIVES:
        raise ValueError(f"no scripted primitive for {task!r}; have {list(SCRIPTED_PRIMITIVES)}")
    return SCRIPTED_PRIMITIVES[task]()


def scripted_meta_policy(task: str):
    """A fresh scripted meta-policy for the compound `task`."""
    if task not in SCRIPTED_META_POLICIES:
        raise ValueError(f"no scripted meta-policy for {task!r}; have {list(SCRIPTED_META_POLICIES)}")
    return SCRIPTED_META_POLICIES[task]()
