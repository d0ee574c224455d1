"""Env speed: steps/s of every env id in each mode, against the bare station. Single thread.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/env_speed.py [--steps 400] [--repeats 3]

For each (id, mode) it resets once, then times `--steps` env steps with random actions
(flat: uniform in [-1, 1]; meta: uniform weights, scripted primitives, sampled composition),
resetting whenever an episode ends (resets are timed too). Prints steps/s (best of the
repeats), the real-time factor (50 ms per step), and the ratio of the env's cost per step to
the bare station (plant + OSC + gripper + ActionToTarget, zero action) stepping the same
simulated time: everything above 1.0 is the env's overhead (features, primitives,
composition, task, gym checks).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from pydrake.systems.analysis import Simulator  # noqa: E402

import hpc_drake  # noqa: E402,F401
from hpc_drake.control.station import build_station  # noqa: E402
from hpc_drake.envs import ENV_IDS  # noqa: E402

POLICY_STEP = 0.05
META_IDS = ("hpc_drake/Picking-v0", "hpc_drake/Placing-v0", "hpc_drake/PickAndPlace-v0")


def station_seconds_per_step(steps: int) -> float:
    diagram, _ = build_station()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.GetInputPort("action").FixValue(context, np.zeros(7))
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(steps * POLICY_STEP)
    return (time.perf_counter() - start) / steps


def env_seconds_per_step(env_id: str, mode: str, steps: int) -> float:
    kwargs = {"mode": mode} if mode == "flat" else {"mode": mode, "primitives": "scripted"}
    env = gym.make(env_id, **kwargs)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        action = rng.uniform(env.action_space.low, env.action_space.high)
        *_, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    station = min(station_seconds_per_step(args.steps) for _ in range(args.repeats))
    print(f"bare station: {1 / station:7.1f} steps/s  ({1e3 * station:.2f} ms per 50 ms step, "
          f"{POLICY_STEP / station:.1f}x real time)")
    print(f"{'env id':30s} {'mode':5s} {'steps/s':>8s} {'x real time':>11s} {'/ station':>9s}")
    cases = [(env_id, "flat") for env_id in ENV_IDS] + [(env_id, "meta") for env_id in META_IDS]
    for env_id, mode in cases:
        cost = min(env_seconds_per_step(env_id, mode, args.steps) for _ in range(args.repeats))
        print(f"{env_id:30s} {mode:5s} {1 / cost:8.1f} {POLICY_STEP / cost:11.1f} {cost / station:9.2f}")


if __name__ == "__main__":
    main()
