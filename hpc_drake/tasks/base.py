"""What every task shares: how an episode starts, the per-step outcome, common geometry."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hpc_drake.robot import scene
from hpc_drake.robot.grasp import GRASP_POINT_IN_EE
from hpc_drake.rotations import random_rotation_near, rotation_angle  # noqa: F401  (the tasks' imports)
from hpc_drake.tasks.features import Snapshot
from hpc_drake.tasks.spec import TaskSpec

# The end effector pointing down at the table: ee z = -world z, ee x = world x.
R_DOWN = np.diag([1.0, -1.0, -1.0])
# The box counts as lifted when it is touched and this far above its resting height (below
# the 3 cm at which placing holds it over the destination, so carrying it stays "lifted")
LIFTED_CLEARANCE = 0.015  # m
MAX_HELD_OFFSET = 0.04  # m: held_offset trusts a measured in-hand offset this far off nominal


def sample_in_ball(center, radius_low: float, radius_high: float, rng, z_min: float) -> np.ndarray:
    """A point at a distance in [radius_low, radius_high] of `center`, above z_min (rejection)."""
    center = np.asarray(center, dtype=float)
    for _ in range(1000):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        point = center + direction * rng.uniform(radius_low, radius_high)
        if point[2] >= z_min:
            return point
    raise RuntimeError("sample_in_ball: no point above z_min; the ranges are inconsistent")


def grasp_ee_position(object_position, ee_rotation=R_DOWN, offset=GRASP_POINT_IN_EE) -> np.ndarray:
    """Where the ee origin must be for the box at `object_position` to sit at `offset` in the
    ee frame (by default the nominal grasp point)."""
    return np.asarray(object_position) - ee_rotation @ np.asarray(offset)


def in_hand_position(snap: Snapshot) -> np.ndarray:
    """Where the box centre sits in the ee frame, as measured (uncapped)."""
    return snap.ee_rotation.T @ (snap.object_position - snap.ee_position)


def held_offset(snap: Snapshot) -> np.ndarray:
    """Where the box centre sits in the ee frame (a real grasp holds it up to ~3 cm off the
    nominal GRASP_POINT_IN_EE), as measured, its deviation from nominal capped at
    MAX_HELD_OFFSET. Measured whether touched or not: switching to the nominal point when the
    fingers let go made the place pose jump down by the deviation, and the hand then knocked
    the box it had just put down."""
    offset = in_hand_position(snap)
    nominal = np.asarray(GRASP_POINT_IN_EE, dtype=float)
    deviation = offset - nominal  # a touch at the fingers' outside is no grasp: cap the correction
    norm = float(np.linalg.norm(deviation))
    return nominal + deviation * min(1.0, MAX_HELD_OFFSET / norm) if norm > 0 else nominal


def box_lifted(object_z, touching, rest_z: float = scene.BOX_REST_Z, clearance: float = LIFTED_CLEARANCE):
    """THE lifted rule: the box touched and `clearance` above its resting height. Elementwise
    on arrays (the scripted level-3 meta-policy's batches)."""
    return touching & (object_z > rest_z + clearance)


def is_lifted(object_position, touch) -> bool:
    """The box is in the hand and off the table (the pick of pick-and-place; its reach rule)."""
    return bool(box_lifted(object_position[2], bool(touch)))


def sample_box_xy(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(scene.BOX_SPAWN_LOW, scene.BOX_SPAWN_HIGH)


def sample_destination(rng: np.random.Generator) -> np.ndarray:
    center = np.asarray(scene.DESTINATION_CENTER)
    half = np.asarray(scene.DESTINATION_HALF_RANGE)
    return center + rng.uniform(-half, half)


@dataclass
class EpisodeStart:
    """How the world starts. The env turns it into plant state (IK for `ee_pose`)."""

    ee_position: np.ndarray  # the arm is placed by IK so the ee frame is here ...
    ee_rotation: np.ndarray  # ... with this orientation
    box_position: np.ndarray  # box centre (ignored when box_held)
    destination: np.ndarray
    box_held: bool = False  # place the box in the closed hand instead ...
    held_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))  # ... this far off the grasp point (ee frame)
    finger_angle: float = 0.0
    reach_target_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    reach_target_rotation: np.ndarray = field(default_factory=lambda: R_DOWN.copy())
    box_yaw: float = 0.0  # rad about world z (ignored when box_held); every task but picking_yawed: 0
    destination_yaw: float = 0.0  # rad about world z, of the destination marker; every task but placing_yawed: 0


@dataclass
class StepOutcome:
    reward: float
    terminated: bool
    success: bool
    info: dict = field(default_factory=dict)


def require_within(outcome: StepOutcome, name: str, error: float, tolerance: float, failure: str,
                   dense_reward: float) -> StepOutcome:
    """A yawed variant's rule on top of its base task's outcome: `error` is recorded as
    info[name]; a success with `error` beyond `tolerance` ends the episode without success
    (reward 0, info["failure"] = failure); a step that goes on gets `dense_reward` added."""
    outcome.info[name] = error
    if outcome.success and error > tolerance:
        return StepOutcome(0.0, True, False, {**outcome.info, "failure": failure})
    if not outcome.terminated:
        outcome.reward += dense_reward
    return outcome


class Task:
    """A task: its spec, time limit, reset distribution, reach-target rule, reward and success.

    A task instance is stateful over one episode (start values, whether the box was lifted);
    `begin` is called with the first snapshot of every episode.
    """

    spec: TaskSpec
    max_steps: int
    #: the task samples its own reaching target (reaching): the env checks that it is reachable
    samples_reach_target: bool = False
    #: the workcell has the bin around the destination (tasks.placing_bin)
    with_bin: bool = False
    #: success bonus minus a per-step cost, as the authors: +200 - 0.1 * steps taken
    success_bonus: float = 200.0
    step_cost: float = 0.1
    failure_penalty: float = -20.0

    def __init__(self, reward_shaping: bool = False):
        self.reward_shaping = reward_shaping
        self.steps = 0
        self.start: Snapshot | None = None

    # --- reset ---------------------------------------------------------------------------
    def sample_start(self, rng: np.random.Generator) -> EpisodeStart:
        raise NotImplementedError

    def begin(self, snapshot: Snapshot) -> None:
        self.steps = 0
        self.start = snapshot
        self.last_potential = self.potential(snapshot)

    # --- the reaching target the task shows its primitives (rule-based in compounds) ------
    def reach_target(self, snap: Snapshot, fixed_position, fixed_rotation):
        """(p_r, R_r) shown as reach_target_* features: a pure function of the world in `snap`
        (its reach_target_* fields are not read), computed by the Drake feature system.
        Reaching: the sampled target, `fixed_*`."""
        return fixed_position, fixed_rotation

    # --- one step -----------------------------------------------------------------------------
    def step(self, snapshot: Snapshot) -> StepOutcome:
        self.steps += 1
        outcome = self.evaluate(snapshot)
        if self.reward_shaping:  # potential-based (Ng et al. 1999): the success check is unchanged
            now = self.potential(snapshot)
            outcome.reward += now - self.last_potential
            outcome.info["shaping"], self.last_potential = now - self.last_potential, now
        return outcome

    def evaluate(self, snapshot: Snapshot) -> StepOutcome:
        raise NotImplementedError

    def potential(self, snapshot: Snapshot) -> float:
        """The shaping potential (higher = closer to success); 0 = no shaping for this task."""
        return 0.0

    def success_reward(self) -> float:
        return self.success_bonus - self.step_cost * self.steps

    # --- shared checks ----------------------------------------------------------------------
    def lift_height(self, snapshot: Snapshot) -> float:
        return float(snapshot.object_position[2] - self.start.object_position[2])
