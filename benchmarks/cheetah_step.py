"""Choose the half-cheetah's plant step (hpc_drake.cheetah.model.DEFAULT_TIME_STEP) by measurement,
or the walker's (hpc_drake.walker.model, with --env hpc_drake/WalkerRun-v0).

At each candidate step (each divides the policy step) the env (CheetahRun-v0, flat) runs,
from the same reset (seeds 0-2), three action sequences held for 50 ms each: zero action (the
fall from the file's 0.7 m and settling on the springs), a fixed mid-range action, and uniform
random actions over the full torque range; each against the same run at 1 ms. Reported: the
largest torso-height (rootz) error over the first second (the random run to 0.5 s: chaotic
after), rootz at rest after 3 s of zero action, the deepest floor penetration of any geometry
at any policy step, and CPU seconds per simulated second.

    PYTHONPATH=. OMP_NUM_THREADS=1 python benchmarks/cheetah_step.py [--steps 0.001 0.0025 0.005 0.01 0.025]
    PYTHONPATH=. OMP_NUM_THREADS=1 python benchmarks/cheetah_step.py --env hpc_drake/WalkerRun-v0 \
        --reference 0.0005 --steps 0.001 0.002 0.004 0.008

The walker falls under the zero and random actions (its episode would terminate; the
benchmark steps on through the fall, which is what the step must resolve too).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import hpc_drake  # noqa: F401  (registers the envs)
from hpc_drake.humanoid.model import lowest_point

SECONDS = 3.0
FIXED = np.array([0.5, -0.5, 0.3, -0.5, 0.5, -0.3])


def actions(kind: str, seed: int, n: int) -> np.ndarray:
    if kind == "zero":
        return np.zeros((n, 6))
    if kind == "fixed":
        return np.tile(FIXED, (n, 1))
    return np.random.default_rng(100 + seed).uniform(-1, 1, (n, 6))


def rollout(env_id: str, time_step: float, kind: str, seed: int):
    env = gym.make(env_id, time_step=time_step).unwrapped
    env.reset(seed=seed)
    n = int(round(SECONDS / env.policy_period))
    z, lowest = [], []
    start = time.process_time()
    for action in actions(kind, seed, n):
        obs, *_ = env.step(action)
        z.append(obs[0])
        lowest.append(lowest_point(env._model, env.context))
    return np.array(z), min(lowest), (time.process_time() - start) / SECONDS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=float, nargs="+", default=[0.0025, 0.005, 0.01, 0.025])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--env", default="hpc_drake/CheetahRun-v0", help="a flat locomotion env with 6 motors")
    parser.add_argument("--reference", type=float, default=0.001, help="the reference plant step (s)")
    args = parser.parse_args()
    kinds = ("zero", "fixed", "random")
    period = gym.make(args.env).unwrapped.policy_period
    horizon = {"zero": int(round(1.0 / period)), "fixed": int(round(1.0 / period)), "random": int(round(0.5 / period))}
    reference = {(k, s): rollout(args.env, args.reference, k, s) for k in kinds for s in range(args.seeds)}
    print(f"reference {args.reference * 1e3:g} ms: rootz at rest (3 s, zero action) "
          f"{np.mean([reference[('zero', s)][0][-1] for s in range(args.seeds)]):.4f} m, deepest penetration "
          f"{-min(r[1] for r in reference.values()) * 1e3:.1f} mm, CPU s / sim s "
          f"{np.mean([r[2] for r in reference.values()]):.3f}")
    print("step_ms  " + "  ".join(f"{k}_err_cm" for k in kinds) + "  rest_z_m  deepest_mm  cpu_s_per_sim_s")
    for step in args.steps:
        errors, rest, deepest, cost = {}, [], [], []
        for kind in kinds:
            worst = 0.0
            for s in range(args.seeds):
                z, low, c = rollout(args.env, step, kind, s)
                worst = max(worst, float(np.abs(z - reference[(kind, s)][0])[:horizon[kind]].max()))
                deepest.append(-low)
                cost.append(c)
                if kind == "zero":
                    rest.append(z[-1])
            errors[kind] = worst
        print(f"{step * 1e3:7.2f}  " + "  ".join(f"{errors[k] * 100:11.2f}" for k in kinds)
              + f"  {np.mean(rest):8.4f}  {max(deepest) * 1e3:10.1f}  {np.mean(cost):15.3f}")


if __name__ == "__main__":
    main()
