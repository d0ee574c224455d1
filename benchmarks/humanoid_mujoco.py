"""The Drake humanoid against MuJoCo's own Humanoid-v5 on the same file. Needs `mujoco`
(pip install mujoco imageio: for this comparison only; the project does not depend on it).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/humanoid_mujoco.py [--seeds 3] [--seconds 3]

Prints: total mass, bodies, actuators, nq / nv; the joints' anchors and axes in world at the
file's initial pose (largest difference); the collision candidate pairs (MuJoCo's rule:
different bodies, not parent and child, contype & conaffinity); the standing height (the
torso height at reset, and with the feet touching the floor at the initial pose); and the
zero-action run from each env's own reset: torso height at a few times, the first unhealthy
step (torso below 1 m, where both envs terminate) and the height it comes to rest at; and how
long episodes last (to the healthy termination) under actions: zero, uniform random each step
and one uniform random action held, at full and at a quarter of the motors' range, the same
action sequences in both envs (`--episodes` each; MuJoCo's action is ours x 0.4).
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

try:
    import mujoco  # noqa: E402
except ImportError:  # pragma: no cover
    raise SystemExit("this benchmark needs mujoco: .venv/bin/python -m pip install mujoco imageio")

from pydrake.systems.framework import DiagramBuilder  # noqa: E402

import hpc_drake  # noqa: E402,F401
from hpc_drake.humanoid.model import add_humanoid, initial_positions, lowest_point  # noqa: E402
from hpc_drake.humanoid.tasks import HEALTHY_Z_RANGE, POLICY_PERIOD  # noqa: E402

TIMES = (0.15, 0.3, 0.45, 0.6, 0.9, 1.5)


def mujoco_candidate_pairs(model) -> int:
    """Geom pairs MuJoCo may collide: different bodies, not parent-child (unless the parent is
    the world), and (contype_a & conaffinity_b) or (contype_b & conaffinity_a)."""
    count = 0
    for a in range(model.ngeom):
        for b in range(a + 1, model.ngeom):
            ba, bb = model.geom_bodyid[a], model.geom_bodyid[b]
            if ba == bb:
                continue
            parent_child = (model.body_parentid[ba] == bb and bb != 0) or (model.body_parentid[bb] == ba and ba != 0)
            if parent_child:
                continue
            if (model.geom_contype[a] & model.geom_conaffinity[b]) or (model.geom_contype[b] & model.geom_conaffinity[a]):
                count += 1
    return count


def zero_action_heights(env, seed: int, seconds: float, z_index) -> np.ndarray:
    env.reset(seed=seed)
    heights = []
    for _ in range(int(round(seconds / POLICY_PERIOD))):
        obs, *_ = env.step(np.zeros(env.action_space.shape))
        heights.append(z_index(env, obs))
    return np.array(heights)


# (label, fraction of the motors' range, a new action each step or one held for the episode)
ACTION_KINDS = (("zero", 0.0, False), ("random, quarter range", 0.25, False), ("random, full range", 1.0, False),
                ("held, quarter range", 0.25, True), ("held, full range", 1.0, True))


def episode_lengths(env, episodes: int, scale: float, hold: bool, seed: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """(lengths, returns) of `episodes` episodes to the healthy termination under uniform actions
    in [-scale, scale] of an env whose action space is [-1, 1]; episode k resets with seed + k."""
    rng = np.random.default_rng(seed)
    lengths, returns = [], []
    for k in range(episodes):
        env.reset(seed=seed + k)
        action = rng.uniform(-1.0, 1.0, env.action_space.shape) * scale
        done, steps, total = False, 0, 0.0
        while not done:
            if not hold:
                action = rng.uniform(-1.0, 1.0, env.action_space.shape) * scale
            _, reward, terminated, truncated, _ = env.step(action.astype(env.action_space.dtype))
            steps, total, done = steps + 1, total + reward, terminated or truncated
        lengths.append(steps)
        returns.append(total)
    return np.array(lengths), np.array(returns)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--episodes", type=int, default=60, help="episodes per action kind (default 60)")
    args = parser.parse_args()

    builder = DiagramBuilder()
    humanoid = add_humanoid(builder)
    diagram = builder.Build()
    plant = humanoid.plant
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    # the envs never terminate early here: a zero-action run is followed past the healthy range
    mj_env = gym.make("Humanoid-v5", terminate_when_unhealthy=False).unwrapped
    m = mj_env.model
    data = mujoco.MjData(m)
    mujoco.mj_forward(m, data)

    massive = [b for b in (plant.get_body(i) for i in plant.GetBodyIndices(humanoid.model)) if b.default_mass() > 0]
    print(f"{'':28s}{'Drake':>12s}{'MuJoCo':>12s}")
    print(f"{'total mass (kg)':28s}{plant.CalcTotalMass(plant_context):12.4f}{m.body_mass.sum():12.4f}")
    print(f"{'bodies with mass':28s}{len(massive):12d}{m.nbody - 1:12d}"
          f"   (Drake {plant.num_bodies() - 1} with the massless intermediate bodies)")
    print(f"{'actuators':28s}{plant.num_actuators():12d}{m.nu:12d}")
    print(f"{'nq / nv':28s}{plant.num_positions():>7d} / {plant.num_velocities():<3d}{m.nq:>7d} / {m.nv:<3d}")

    anchor_error = axis_error = 0.0
    for j in range(m.njnt):
        if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        joint = plant.GetJointByName(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j), humanoid.model)
        X = joint.frame_on_child().CalcPoseInWorld(plant_context)
        anchor_error = max(anchor_error, np.abs(X.translation() - data.xanchor[j]).max())
        axis_error = max(axis_error, np.abs(X.rotation().matrix() @ joint.revolute_axis() - data.xaxis[j]).max())
    print(f"{'joint anchors, axes':28s}  largest difference {anchor_error:.1e} m, {axis_error:.1e}")

    sg_context = humanoid.scene_graph.GetMyContextFromRoot(context)
    inspector = humanoid.scene_graph.get_query_output_port().Eval(sg_context).inspector()
    print(f"{'collision candidate pairs':28s}{len(inspector.GetCollisionCandidates()):12d}{mujoco_candidate_pairs(m):12d}")

    # standing height: at reset; with the feet touching the floor (lowest geometry at z = 0)
    q0 = initial_positions(humanoid)
    plant.SetPositions(plant_context, q0)
    lowest = lowest_point(humanoid, context)
    mj_lowest = min(data.geom_xpos[g][2] - m.geom_size[g][0] for g in range(m.ngeom)
                    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE)
    drake_env = gym.make("hpc_drake/HumanoidWalk-v0", max_episode_steps=10**6).unwrapped
    resets_d = [drake_env.reset(seed=s)[0][0] for s in range(args.seeds)]
    resets_m = [mj_env.reset(seed=s)[0][0] for s in range(args.seeds)]
    print(f"{'torso z at reset (m)':28s}{np.mean(resets_d):12.4f}{np.mean(resets_m):12.4f}   (mean of {args.seeds} seeds)")
    print(f"{'torso z, feet on floor (m)':28s}{q0[6] - lowest:12.4f}{mj_env.init_qpos[2] - mj_lowest:12.4f}"
          f"   (initial pose lowered until the lowest geometry touches z = 0)")

    z_drake = np.mean([zero_action_heights(drake_env, s, args.seconds, lambda e, o: o[0]) for s in range(args.seeds)], 0)
    z_mj = np.mean([zero_action_heights(mj_env, s, args.seconds, lambda e, o: e.data.qpos[2]) for s in range(args.seeds)], 0)
    print(f"zero action from each env's reset, torso z (m), mean of {args.seeds} seeds:")
    for t in [t for t in TIMES if t < args.seconds] + [args.seconds]:
        k = int(round(t / POLICY_PERIOD)) - 1
        print(f"  {'t = %.2f s' % t:26s}{z_drake[k]:12.4f}{z_mj[k]:12.4f}")
    low = HEALTHY_Z_RANGE[0]
    first = [(np.argmax(z < low) + 1) * POLICY_PERIOD for z in (z_drake, z_mj)]
    print(f"  {'first below %.1f m (s)' % low:26s}{first[0]:12.3f}{first[1]:12.3f}")

    # the Drake env's action is a fraction of the motors' range; rescaled, MuJoCo's is the same
    drake_run = gym.make("hpc_drake/HumanoidRun-v0")
    mujoco_run = gym.wrappers.RescaleAction(gym.make("Humanoid-v5"), -1.0, 1.0)
    print(f"episode length in steps (mean +- standard error; return) under actions, {args.episodes} episodes each:")
    for label, scale, hold in ACTION_KINDS:
        (ld, rd), (lm, rm) = (episode_lengths(env, args.episodes, scale, hold) for env in (drake_run, mujoco_run))
        se = [x.std() / np.sqrt(len(x)) for x in (ld, lm)]
        print(f"  {label:26s}{ld.mean():7.1f} +- {se[0]:.1f} ({rd.mean():.0f})   {lm.mean():7.1f} +- {se[1]:.1f} ({rm.mean():.0f})")


if __name__ == "__main__":
    main()
