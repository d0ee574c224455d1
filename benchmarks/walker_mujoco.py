"""The Drake walker against MuJoCo's own Walker2d-v5 on the same file. Needs `mujoco`
(pip install mujoco imageio: for this comparison only; the project does not depend on it).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/walker_mujoco.py [--seeds 3]

Prints total mass, bodies, actuators, nq / nv of both; then, from each seed's reset with MuJoCo
set to Drake's state (Drake clamps the thighs and legs into their ranges, which end at 0; MuJoCo's
soft limits let the reset noise start them up to 5 mrad outside), a held zero action, a held
mid-range action and an open-loop sine (1.5 Hz): the torso height at a few times, its largest
difference over the first 0.5 s, the step at which each env terminates (the walker falls in all
three) and the mean forward velocity up to there.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

try:
    import mujoco  # noqa: E402,F401
except ImportError:  # pragma: no cover
    raise SystemExit("this benchmark needs mujoco: .venv/bin/python -m pip install mujoco imageio")

import hpc_drake  # noqa: E402,F401
from hpc_drake.walker.tasks import POLICY_PERIOD  # noqa: E402

STEPS = 250  # 2 s
FIXED = np.array([0.5, -0.5, 0.3, -0.5, 0.5, -0.3])
ACTIONS = {
    "zero": lambda k: np.zeros(6),
    "fixed": lambda k: FIXED,
    "sine 1.5 Hz": lambda k: 0.8 * np.sin(2 * np.pi * 1.5 * k * POLICY_PERIOD + np.arange(6) * np.pi / 3),
}


def rollout(env, action):
    z, v, end = [], [], None
    for k in range(STEPS):
        obs, _, terminated, _, info = env.step(action(k))
        z.append(obs[0])
        if end is None:
            v.append(info["x_velocity"])
            end = k + 1 if terminated else None
    return np.array(z), float(np.mean(v)), end


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    mj_env = gym.make("Walker2d-v5").unwrapped
    env = gym.make("hpc_drake/WalkerRun-v0").unwrapped
    m, walker = mj_env.model, env.walker
    print(f"total mass: Drake {walker.plant.CalcTotalMass(walker.plant.CreateDefaultContext()):.4f} kg, "
          f"MuJoCo {m.body_mass.sum():.4f} kg; bodies {m.nbody - 1}, actuators {m.nu} / "
          f"{walker.plant.num_actuators()}, nq {m.nq} / {walker.plant.num_positions()}, "
          f"nv {m.nv} / {walker.plant.num_velocities()}")
    half = int(round(0.5 / POLICY_PERIOD))
    marks = [int(round(t / POLICY_PERIOD)) - 1 for t in (0.25, 0.5, 1.0)]
    print("action        seed  z Drake at 0.25/0.5/1 s   z MuJoCo             max |dz| 0.5 s  "
          "terminated (step) Drake / MuJoCo  mean v Drake / MuJoCo")
    for name, action in ACTIONS.items():
        for seed in range(args.seeds):
            env.reset(seed=seed)
            mj_env.reset(seed=seed)
            mj_env.set_state(*walker.mujoco_state(env._plant_context))
            z, v, end = rollout(env, action)
            mj_z, mj_v, mj_end = rollout(mj_env, action)
            print(f"{name:12s}  {seed:4d}  {np.array2string(z[marks], precision=3):22s}  "
                  f"{np.array2string(mj_z[marks], precision=3):20s} {np.abs(z - mj_z)[:half].max() * 100:8.2f} cm  "
                  f"{end} / {mj_end}{'':24s}{v:.3f} / {mj_v:.3f}")


if __name__ == "__main__":
    main()
