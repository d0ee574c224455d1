"""The station: workcell plant + OSC + gripper + ActionToTarget, wired and named.

    action (7 or 6) -> action_to_target -> ee_target_pose -> osc -> joint_torques -> plant (arm)
                                       -> gripper_command -> gripper -> plant (hand desired state)
    plant arm state -> osc.robot_state, ee_pose.robot_state -> action_to_target.ee_pose

`add_station(builder)` adds it to a user's builder and returns `Station` handles (the
`action` input port stays unconnected: connect or export it). `build_station()` builds a
Diagram with `action` exported, plus a `Simulator`-ready context.

Fast resets (docs/drake.md): keep one context; store a copy of a default context once;
per episode `context.SetTimeStateAndParametersFrom(default)` then `station.reset(context, ...)`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from hpc_drake.control.action_to_target import POLICY_PERIOD, ActionToTarget, pose_to_vector
from hpc_drake.control.ee_pose import EndEffectorPose
from hpc_drake.control.gripper import make_gripper
from hpc_drake.control.osc import OperationalSpaceController, OscGains
from hpc_drake.point_contact import DEFAULT_CONTACT_APPROXIMATION
from hpc_drake.robot.model import make_control_plant
from hpc_drake.robot.workcell import DEFAULT_TIME_STEP, Workcell, make_workcell

# OSC at 100 Hz (every 2nd plant step): step responses are the same as at 125-500 Hz to
# ~0.1 mm and ~0.1 deg, and each Python OSC tick costs ~100-150 us inside a simulation (cold
# CPU caches: ~50 us when warm), so the rate is what sets the station's cost.
DEFAULT_CONTROLLER_PERIOD = 0.01  # s


@dataclass
class Station:
    workcell: Workcell
    control_plant: object
    osc: OperationalSpaceController
    action_to_target: ActionToTarget
    ee_pose: EndEffectorPose
    gripper: object
    action_input: object  # InputPort of action_to_target (size action_size)
    time_step: float
    controller_period: float
    policy_period: float
    visualizer: object = None  # MeshcatVisualizer when build_station(meshcat=...)

    @property
    def plant(self):
        return self.workcell.plant

    def plant_context(self, root_context):
        return self.workcell.plant.GetMyMutableContextFromRoot(root_context)

    def reset(self, root_context, arm_q=None, finger_angle=None, box_pose=None,
              box_held: bool = False, destination=None, finger_command=None,
              held_offset=(0.0, 0.0, 0.0), destination_yaw: float = 0.0) -> None:
        """Set the plant state and re-latch the controllers on it (after copying a default).

        arm_q (6,), finger_angle (scalar), box_pose ((p, R) or (p, yaw) or None = leave),
        box_held (place the box in the closed hand instead, `held_offset` (ee frame) off the
        nominal grasp point), destination (3,) or None (turned `destination_yaw` about z);
        finger_command defaults to the finger angle (or to the holding command if box_held).
        The ActionToTarget target becomes the resulting ee pose and the OSC torques are
        recomputed, so the first step starts from rest with gravity compensated.
        """
        wc = self.workcell
        pc = self.plant_context(root_context)
        if arm_q is not None:
            wc.set_arm_q(pc, arm_q)
        if finger_angle is not None:
            wc.set_finger_angles(pc, finger_angle)
        if box_pose is not None:
            wc.set_box_pose(pc, *box_pose)
        if destination is not None:
            wc.set_destination(pc, destination, destination_yaw)
        if box_held:
            hold = wc.set_box_held(pc, held_offset)
            finger_command = hold if finger_command is None else finger_command
        if finger_command is None:
            finger_command = wc.finger_angle(pc)
        p, R = wc.ee_pose(pc)
        from pydrake.math import RigidTransform, RotationMatrix

        a2t_context = self.action_to_target.GetMyMutableContextFromRoot(root_context)
        self.action_to_target.reset(a2t_context, pose_to_vector(RigidTransform(RotationMatrix(R), p)),
                                    finger_command)
        self.osc.reset(self.osc.GetMyMutableContextFromRoot(root_context))


def add_station(builder: DiagramBuilder, time_step: float = DEFAULT_TIME_STEP,
                controller_period: float = DEFAULT_CONTROLLER_PERIOD, action_size: int = 7,
                policy_period: float = POLICY_PERIOD, gripper_substeps: int | None = None,
                gains: OscGains = OscGains(),
                contact_approximation: str = DEFAULT_CONTACT_APPROXIMATION, with_bin: bool = False) -> Station:
    """Add the workcell and its controllers to `builder`; returns handles (see module doc).
    with_bin: the workcell's bin around the destination (tasks.placing_bin)."""
    if controller_period < time_step - 1e-12:
        raise ValueError(f"controller_period ({controller_period}) must be >= the plant time_step ({time_step})")
    if gripper_substeps is None:  # ramp once per plant step: no extra simulator stops
        gripper_substeps = max(1, int(round(policy_period / time_step)))
    wc = make_workcell(builder, time_step=time_step, contact_approximation=contact_approximation,
                       with_bin=with_bin)
    control_plant = make_control_plant()

    osc = builder.AddSystem(OperationalSpaceController(control_plant, period=controller_period, gains=gains))
    osc.set_name("osc")
    ee_pose = builder.AddSystem(EndEffectorPose(control_plant))
    ee_pose.set_name("ee_pose")
    a2t = builder.AddSystem(ActionToTarget(action_size=action_size, policy_period=policy_period,
                                           gripper_substeps=gripper_substeps))
    a2t.set_name("action_to_target")
    gripper = builder.AddSystem(make_gripper())

    plant = wc.plant
    builder.Connect(plant.get_state_output_port(wc.arm), osc.GetInputPort("robot_state"))
    builder.Connect(plant.get_state_output_port(wc.arm), ee_pose.GetInputPort("robot_state"))
    builder.Connect(ee_pose.GetOutputPort("ee_pose"), a2t.GetInputPort("ee_pose"))
    builder.Connect(a2t.GetOutputPort("ee_target_pose"), osc.GetInputPort("ee_target_pose"))
    builder.Connect(osc.GetOutputPort("joint_torques"), plant.get_actuation_input_port(wc.arm))
    builder.Connect(a2t.GetOutputPort("gripper_command"), gripper.get_input_port())
    builder.Connect(gripper.get_output_port(), plant.get_desired_state_input_port(wc.hand))
    # The finger PD actuators take a feed-forward torque too: zero.
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(plant.num_actuators(wc.hand))))
    zero.set_name("finger_feedforward")
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(wc.hand))

    return Station(workcell=wc, control_plant=control_plant, osc=osc, action_to_target=a2t,
                   ee_pose=ee_pose, gripper=gripper, action_input=a2t.GetInputPort("action"),
                   time_step=time_step, controller_period=controller_period,
                   policy_period=policy_period)


def build_station(time_step: float = DEFAULT_TIME_STEP,
                  controller_period: float = DEFAULT_CONTROLLER_PERIOD, action_size: int = 7,
                  meshcat=None, **kwargs):
    """(diagram, station) with the action input exported as diagram input port "action".

    With `meshcat`, a MeshcatVisualizer (named "meshcat_visualizer") is added too and
    returned as station.visualizer.
    """
    builder = DiagramBuilder()
    station = add_station(builder, time_step=time_step, controller_period=controller_period,
                          action_size=action_size, **kwargs)
    builder.ExportInput(station.action_input, "action")
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        station.visualizer = MeshcatVisualizer.AddToBuilder(builder, station.workcell.scene_graph, meshcat)
        station.visualizer.set_name("meshcat_visualizer")
    diagram = builder.Build()
    diagram.set_name("station")
    return diagram, station
