"""Simulation speed: plant alone vs the full station, per 50 ms of simulated time. Single thread.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/sim_speed.py [--time-step 0.005]
        [--controller-period 0.01] [--repeats 7] [--seconds 2]

Prints, best and median over the repeats, in this process's CPU time (the machine is shared:
noise is expected):
  plant      the workcell plant alone (arm held by a fixed gravity-compensation torque,
             fingers open, box on the table), per 50 ms simulated
  station    plant + OSC + gripper + ActionToTarget + EE pose, stepped like an env: one
             action per 50 ms policy step (zero action = hold the ready pose)
  pick       the station running the scripted pick (contacts, finger motion), per step
and the ratio station / plant and the real-time factor 50 ms / station.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402

from hpc_drake.control.station import build_station  # noqa: E402
from hpc_drake.control.scripted_pick import run_scripted_pick  # noqa: E402
from hpc_drake.robot.workcell import make_workcell  # noqa: E402

POLICY_STEP = 0.05


def plant_only(time_step: float, seconds: float) -> float:
    """Seconds of wall time per 50 ms simulated, plant alone."""
    builder = DiagramBuilder()
    wc = make_workcell(builder, time_step=time_step)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    pc = wc.plant.GetMyMutableContextFromRoot(context)
    tau_g = wc.plant.CalcGravityGeneralizedForces(pc)
    arm_v = slice(wc.plant.GetJointByName("j1", wc.arm).velocity_start(),
                  wc.plant.GetJointByName("j1", wc.arm).velocity_start() + 6)
    wc.plant.get_actuation_input_port(wc.arm).FixValue(pc, -tau_g[arm_v])
    wc.plant.get_actuation_input_port(wc.hand).FixValue(pc, np.zeros(3))
    wc.plant.get_desired_state_input_port(wc.hand).FixValue(pc, np.zeros(6))
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    simulator.AdvanceTo(0.1)  # warm up
    steps = int(round(seconds / POLICY_STEP))
    start = time.process_time()
    for _ in range(steps):
        simulator.AdvanceTo(context.get_time() + POLICY_STEP)
    return (time.process_time() - start) / steps


def station_hold(time_step: float, controller_period: float, seconds: float) -> float:
    diagram, station = build_station(time_step=time_step, controller_period=controller_period)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    port = diagram.GetInputPort("action")
    port.FixValue(context, np.zeros(7))
    simulator.Initialize()
    simulator.AdvanceTo(0.1)
    steps = int(round(seconds / POLICY_STEP))
    action = np.zeros(7)
    start = time.process_time()
    for _ in range(steps):
        port.FixValue(context, action)  # as an env does each step
        simulator.AdvanceTo(context.get_time() + POLICY_STEP)
    return (time.process_time() - start) / steps


def station_pick(time_step: float, controller_period: float) -> tuple[float, bool]:
    diagram, station = build_station(time_step=time_step, controller_period=controller_period)
    simulator = Simulator(diagram)
    diagram.GetInputPort("action").FixValue(simulator.get_mutable_context(), np.zeros(7))
    start = time.process_time()
    result = run_scripted_pick(simulator, diagram, station)
    return (time.process_time() - start) / len(result.times), result.lifted


def summary(name: str, values: list[float]) -> str:
    best, med = min(values), statistics.median(values)
    return f"{name:8s} best {best * 1e3:6.2f} ms  median {med * 1e3:6.2f} ms  per 50 ms step"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--time-step", type=float, default=0.005)
    parser.add_argument("--controller-period", type=float, default=0.01)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--no-pick", action="store_true", help="skip the scripted-pick workload")
    args = parser.parse_args()

    print(f"time_step {args.time_step} s, controller_period {args.controller_period} s, "
          f"{args.repeats} repeats of {args.seconds} s simulated; OMP_NUM_THREADS="
          f"{os.environ.get('OMP_NUM_THREADS')}")
    plant, station, pick, lifted = [], [], [], []
    for _ in range(args.repeats):
        plant.append(plant_only(args.time_step, args.seconds))
        station.append(station_hold(args.time_step, args.controller_period, args.seconds))
        if not args.no_pick:
            cost, ok = station_pick(args.time_step, args.controller_period)
            pick.append(cost)
            lifted.append(ok)
    print(summary("plant", plant))
    print(summary("station", station))
    if pick:
        print(summary("pick", pick) + f"  (lifted in {sum(lifted)}/{len(lifted)})")
    for label, agg in (("best", min), ("median", statistics.median)):
        s, p = agg(station), agg(plant)
        line = f"{label:6s}: station/plant ratio {s / p:4.2f}, real-time factor {POLICY_STEP / s:5.1f}x"
        if pick:
            line += f" (pick {POLICY_STEP / agg(pick):5.1f}x)"
        print(line)


if __name__ == "__main__":
    main()
