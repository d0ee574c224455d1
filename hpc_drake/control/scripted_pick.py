"""A scripted pick over the station's action interface: approach from above, close, lift.

It drives the same `action` port a policy drives (7-D, 20 Hz), so it exercises the whole
path: ActionToTarget -> OSC -> plant, and the finger PD. Used by the demo and a test.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RotationMatrix

from hpc_drake.control.action_to_target import GRIPPER_SCALE, POSITION_SCALE, ROTATION_SCALE
from hpc_drake.robot import scene
from hpc_drake.robot.grasp import APPROACH_HEIGHT, GRASP_POINT_IN_EE
from hpc_drake.robot.workcell import HOLD_FINGER_COMMAND
from hpc_drake.rotations import rotation_error
from hpc_drake.tasks.grasping import SUCCESS_LIFT
LIFT_HEIGHT = 0.15  # m, box lift above its start
CLOSE_SETTLE = 0.4  # s, after the finger command reaches HOLD_FINGER_COMMAND
POSITION_TOLERANCE = 0.008  # m, a waypoint counts as reached
ANGLE_TOLERANCE = 0.05  # rad


def pose_action(p, R, p_goal, R_goal) -> np.ndarray:
    """The 6-D pose action moving (p, R) towards (p_goal, R_goal) as fast as the limits allow."""
    a = np.empty(6)
    a[:3] = (np.asarray(p_goal) - p) / POSITION_SCALE
    a[3:] = rotation_error(np.asarray(R_goal), R) / ROTATION_SCALE
    return np.clip(a, -1.0, 1.0)


@dataclass
class ScriptedPickPolicy:
    """State machine: pre_grasp -> descend -> close -> lift -> hold. Call act() each step."""

    box_position: np.ndarray
    box_yaw: float = 0.0
    lift_height: float = LIFT_HEIGHT
    phase: str = "pre_grasp"
    phase_time: float = 0.0
    log: list = field(default_factory=list)

    def __post_init__(self):
        self.box_position = np.asarray(self.box_position, float)
        # ee pointing down, its x axis along the box's: the fingers close across the box's y faces
        self.R_goal = (RotationMatrix.MakeZRotation(self.box_yaw) @ RotationMatrix.MakeXRotation(np.pi)).matrix()
        grasp_offset = self.R_goal @ GRASP_POINT_IN_EE  # ee -> grasp point, in world
        self.p_grasp = self.box_position - grasp_offset
        self.p_pre = self.p_grasp + [0, 0, APPROACH_HEIGHT]
        self.p_lift = self.p_grasp + [0, 0, self.lift_height]

    def act(self, p, R, finger_command: float, dt: float) -> np.ndarray:
        self.phase_time += dt
        a = np.zeros(7)
        if self.phase == "pre_grasp":
            a[:6] = pose_action(p, R, self.p_pre, self.R_goal)
            a[6] = -1.0
            if self._reached(p, R, self.p_pre):
                self._next("descend")
        elif self.phase == "descend":
            a[:6] = pose_action(p, R, self.p_grasp, self.R_goal)
            a[:3] = np.clip(a[:3], -0.5, 0.5)  # slower near the box
            a[6] = -1.0
            if self._reached(p, R, self.p_grasp):
                self._next("close")
        elif self.phase == "close":
            a[:6] = pose_action(p, R, self.p_grasp, self.R_goal)
            a[6] = np.clip((HOLD_FINGER_COMMAND - finger_command) / GRIPPER_SCALE, -1.0, 1.0)
            if finger_command >= HOLD_FINGER_COMMAND - 1e-6:
                if self.phase_time > (HOLD_FINGER_COMMAND / GRIPPER_SCALE) * dt + CLOSE_SETTLE:
                    self._next("lift")
        else:  # lift, then hold
            a[:6] = pose_action(p, R, self.p_lift, self.R_goal)
            a[:3] = np.clip(a[:3], -0.5, 0.5)
            if self.phase == "lift" and self._reached(p, R, self.p_lift):
                self._next("hold")
        return a

    def _reached(self, p, R, p_goal) -> bool:
        angle = RotationMatrix(self.R_goal @ R.T).ToAngleAxis().angle()
        return np.linalg.norm(p - p_goal) < POSITION_TOLERANCE and angle < ANGLE_TOLERANCE

    def _next(self, phase: str) -> None:
        self.phase, self.phase_time = phase, 0.0


@dataclass
class PickResult:
    lifted: bool  # box >= success_height above its start and touched, for the whole hold
    max_height: float  # m, highest box centre rise over its start
    hold_height_min: float  # m, lowest rise during the hold phase
    hold_duration: float  # s spent in the hold phase
    final_phase: str
    times: np.ndarray
    box_z: np.ndarray
    touch: np.ndarray


def run_scripted_pick(simulator, diagram, station, box_xy=scene.BOX_DEFAULT_XY, box_yaw: float = 0.0,
                      hold_time: float = 2.0, timeout: float = 15.0, success_height: float = SUCCESS_LIFT,
                      on_step=None) -> PickResult:
    """Reset the station (ready pose, fingers open, box at box_xy) and run the scripted pick.

    `diagram` must have the station's action input exported as "action"; `simulator` runs it.
    `on_step(t, policy)` is called after each policy step (e.g. for logging).
    """
    context = simulator.get_mutable_context()
    wc = station.workcell
    pc = station.plant_context(context)
    context.SetTime(0.0)
    wc.set_box_on_table(pc, box_xy, box_yaw)
    station.reset(context, arm_q=scene.READY_Q, finger_angle=scene.READY_FINGER_ANGLE)
    simulator.Initialize()
    z0 = wc.box_pose(pc)[0][2]
    policy = ScriptedPickPolicy(wc.box_pose(pc)[0], box_yaw)
    action_port = diagram.GetInputPort("action")
    a2t_context = station.action_to_target.GetMyContextFromRoot(context)
    gripper_state = station.action_to_target.GetOutputPort("gripper_command")
    dt = station.policy_period
    times, box_z, touch = [], [], []
    hold_start, hold_min = None, np.inf
    t = context.get_time()
    while t < timeout:
        p, R = wc.ee_pose(pc)
        g = float(gripper_state.Eval(a2t_context)[0])
        action_port.FixValue(context, policy.act(p, R, g, dt))
        t += dt
        simulator.AdvanceTo(t)
        z = wc.box_pose(pc)[0][2]
        times.append(t), box_z.append(z), touch.append(wc.touch(pc))
        if on_step is not None:
            on_step(t, policy)
        if policy.phase == "hold":
            hold_start = t if hold_start is None else hold_start
            hold_min = min(hold_min, z - z0)
            if t - hold_start >= hold_time:
                break
    box_z = np.array(box_z)
    touch_arr = np.array(touch)
    hold_duration = 0.0 if hold_start is None else t - hold_start
    in_hold = np.array(times) >= (hold_start if hold_start is not None else np.inf)
    lifted = bool(hold_start is not None and hold_duration >= hold_time - 1e-9
                  and hold_min >= success_height and touch_arr[in_hold].all())
    return PickResult(lifted=lifted, max_height=float(box_z.max() - z0) if len(box_z) else 0.0,
                      hold_height_min=float(hold_min) if hold_start is not None else float("nan"),
                      hold_duration=hold_duration, final_phase=policy.phase,
                      times=np.array(times), box_z=box_z, touch=touch_arr)
