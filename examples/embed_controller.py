"""Embed the pick-and-place controller (levels 3, 2 and 1) in your own Drake diagram.

    station (plant + OSC) --plant state, contacts--> task_features --observation--> controller
        ^                                                                               |
        +------------------------------------ action -----------------------------------+

Uses the shipped checkpoints in training/checkpoints/ where they exist, scripted policies
elsewhere (hpc_drake.hierarchy.policy_tree). Run: .venv/bin/python examples/embed_controller.py
"""

import argparse

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from hpc_drake.control.station import add_station
from hpc_drake.envs.features_system import TaskFeatures
from hpc_drake.hierarchy import policy_tree
from hpc_drake.robot import scene
from hpc_drake.robot.kinematics import solve_ik
from hpc_drake.systems import POLICY_PERIOD, build_compound_controller
from hpc_drake.tasks import make_task
from hpc_drake.tasks.releasing import destination_xy_error, placed


def main(seconds: float = 12.0, seed: int = 0) -> dict:
    builder = DiagramBuilder()
    station = add_station(builder)  # Jaco2 workcell, OSC, gripper; its `action` input is ours to drive
    plant = station.plant
    task = make_task("pick_and_place")
    features = builder.AddNamedSystem("task_features", TaskFeatures(station.workcell, task))
    builder.Connect(plant.get_state_output_port(), features.GetInputPort("plant_state"))
    builder.Connect(plant.get_contact_results_output_port(), features.GetInputPort("contact_results"))

    tree = policy_tree("pick_and_place", "auto")  # which policy runs each task, loaded once
    print(tree.describe())
    # the controller latches its observation once per policy step (50 ms, its default)
    controller = builder.AddSystem(build_compound_controller(tree, policy_period=POLICY_PERIOD))
    builder.Connect(features.GetOutputPort("observation"), controller.GetInputPort("observation"))
    builder.Connect(controller.GetOutputPort("action"), station.action_input)
    weights_log = builder.AddSystem(VectorLogSink(2, publish_period=POLICY_PERIOD))  # level 3: picking, placing
    builder.Connect(controller.GetOutputPort("weights"), weights_log.get_input_port())
    diagram = builder.Build()

    # A start state as the env samples it: the arm by IK, the box and the destination on the table.
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    start = task.sample_start(np.random.default_rng(seed))
    arm = station.control_plant.GetModelInstanceByName("j2n6s300::arm")
    q, _ = solve_ik(station.control_plant, station.control_plant.CreateDefaultContext(), arm,
                    station.control_plant.GetFrameByName("ee", arm),
                    RigidTransform(RotationMatrix(start.ee_rotation), start.ee_position), scene.READY_Q)
    station.reset(context, arm_q=q, box_pose=(start.box_position, 0.0), destination=start.destination)

    simulator.AdvanceTo(seconds)

    snapshot = features.GetOutputPort("snapshot").Eval(features.GetMyContextFromRoot(context))
    weights = weights_log.FindLog(context).data().T  # (samples, 2)
    result = {"placed": placed(snapshot), "xy_error": destination_xy_error(snapshot), "weights": weights,
              "start": start}
    print(f"after {seconds:.1f} s: box placed = {result['placed']} "
          f"({100 * result['xy_error']:.1f} cm from the destination); "
          f"level-3 weights (picking, placing) at the end = {np.round(weights[-1], 3)}")
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=12.0, help="simulated time (default 12 s)")
    parser.add_argument("--seed", type=int, default=0, help="start-state seed (default 0)")
    args = parser.parse_args()
    main(args.seconds, args.seed)
