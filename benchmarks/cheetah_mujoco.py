"""The Drake half-cheetah against MuJoCo's own HalfCheetah-v5 on the same file. Needs `mujoco`
(pip install mujoco imageio: for this comparison only; the project does not depend on it).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/cheetah_mujoco.py [--seeds 3] [--seconds 3]

Prints: total mass (after the file's settotalmass), bodies, actuators, nq / nv, MuJoCo's
collision candidate pairs against Drake's; then, from each env's own reset with the same seed
(the same initial state), a held zero action, a held mid-range action and a sine gait
(open loop, 1 Hz): rootz (the torso height relative to the file's 0.7 m, observation[0]) at a
few times, its largest difference, and the mean forward velocity (the reward's) of each.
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
from hpc_drake.cheetah.tasks import POLICY_PERIOD  # noqa: E402

TIMES = (0.25, 0.5, 1.0, 2.0, 3.0)
FIXED = np.array([0.5, -0.5, 0.3, -0.5, 0.5, -0.3])
ACTIONS = {
    "zero": lambda k: np.zeros(6),
    "fixed": lambda k: FIXED,
    "sine 1 Hz": lambda k: 0.8 * np.sin(2 * np.pi * 1.0 * k * POLICY_PERIOD + np.arange(6) * np.pi / 3),
}


def rollout(env, action, seed: int, steps: int):
    obs, _ = env.reset(seed=seed)
    z, v = [], []
    for k in range(steps):
        obs, _, _, _, info = env.step(action(k))
        z.append(obs[0])
        v.append(info["x_velocity"])
    return np.array(z), np.array(v), obs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    mj_env = gym.make("HalfCheetah-v5").unwrapped
    env = gym.make("hpc_drake/CheetahRun-v0").unwrapped
    m, cheetah = mj_env.model, env.cheetah
    drake_mass = cheetah.plant.CalcTotalMass(cheetah.plant.CreateDefaultContext())
    print(f"total mass: Drake {drake_mass:.4f} kg, MuJoCo {m.body_mass.sum():.4f} kg, the file's "
          f"{cheetah.mjcf.total_mass:.4f} kg (settotalmass; density x volume gives "
          f"{cheetah.mjcf.total_mass / cheetah.mjcf.mass_scale:.4f})")
    print(f"bodies {len(cheetah.mjcf.bodies)} / {m.nbody - 1}, actuators {cheetah.plant.num_actuators()} / {m.nu}, "
          f"nq {cheetah.plant.num_positions()} / {m.nq}, nv {cheetah.plant.num_velocities()} / {m.nv} (Drake / MuJoCo)")
    inspector = cheetah.scene_graph.model_inspector()
    mj_pairs = sum(1 for a in range(m.ngeom) for b in range(a + 1, m.ngeom)
                   if m.geom_bodyid[a] != m.geom_bodyid[b]
                   and (m.geom_contype[a] & m.geom_conaffinity[b] or m.geom_contype[b] & m.geom_conaffinity[a]))
    print(f"collision candidate pairs: Drake {len(inspector.GetCollisionCandidates())}, MuJoCo's rule {mj_pairs}")
    steps = int(round(args.seconds / POLICY_PERIOD))
    index = [int(round(t / POLICY_PERIOD)) - 1 for t in TIMES if t <= args.seconds]
    print(f"\nrootz (m) at {', '.join(f'{t:g}' for t in TIMES if t <= args.seconds)} s; mean over seeds 0-{args.seeds - 1}")
    for name, action in ACTIONS.items():
        runs = [(rollout(env, action, s, steps), rollout(mj_env, action, s, steps)) for s in range(args.seeds)]
        z = np.mean([r[0][0] for r in runs], axis=0)
        mz = np.mean([r[1][0] for r in runs], axis=0)
        dz = max(np.abs(r[0][0] - r[1][0]).max() for r in runs)
        v = np.mean([r[0][1].mean() for r in runs])
        mv = np.mean([r[1][1].mean() for r in runs])
        print(f"{name:>10}: Drake {' '.join(f'{x:7.4f}' for x in z[index])} | MuJoCo "
              f"{' '.join(f'{x:7.4f}' for x in mz[index])} | largest |dz| {dz:.3f} m | mean v "
              f"{v:+.3f} / {mv:+.3f} m/s")


if __name__ == "__main__":
    main()
