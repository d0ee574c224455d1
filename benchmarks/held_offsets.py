"""Where picks leave the box in the hand: the in-hand offsets placing's starts are sampled from.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/held_offsets.py [--episodes 100] [--seed 400000] [--task picking]

Runs the shipped policy of --task (picking or pick_and_place, meta mode, deterministic) and, at
the first step the box is touched and 4 cm off the table, records the box centre in the ee
frame minus the nominal grasp point (GRASP_POINT_IN_EE). Prints the 5th/50th/95th percentiles
per axis (x along the finger pads, z deeper into the hand) and the share beyond placing's
range. Measured (tasks/placing.py, HELD_OFFSET_*): picking on seeds 400000-400099 and pick-and-place on
400000-400059 gave x -1.3..+1.5 cm and z -1.6..+2.0 cm.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

import hpc_drake  # noqa: E402,F401
from hpc_drake.envs import TASK_ENV_IDS  # noqa: E402
from hpc_drake.hierarchy import policy_tree  # noqa: E402
from hpc_drake.robot import scene  # noqa: E402
from hpc_drake.robot.grasp import GRASP_POINT_IN_EE  # noqa: E402
from hpc_drake.tasks import placing  # noqa: E402
from hpc_drake.tasks.base import in_hand_position  # noqa: E402

LIFT = 0.04  # m above the resting height: the pick is done


def offset_at_lift(env, policy, seed: int):
    """The box's offset from the nominal grasp point (ee frame) when first lifted, else None."""
    obs, _ = env.reset(seed=seed)
    unwrapped = env.unwrapped
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        done = terminated or truncated
        snap = unwrapped.snapshot()
        if snap.touch and snap.object_position[2] > scene.BOX_REST_Z + LIFT:
            return in_hand_position(snap) - np.asarray(GRASP_POINT_IN_EE)
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=400_000)
    parser.add_argument("--task", choices=["picking", "pick_and_place"], default="picking")
    args = parser.parse_args()
    torch.set_num_threads(1)
    env = gym.make(TASK_ENV_IDS[args.task], mode="meta", deterministic=True)
    policy = policy_tree(args.task, "shipped").weights
    offsets = [offset_at_lift(env, policy, args.seed + k) for k in range(args.episodes)]
    offsets = np.array([o for o in offsets if o is not None])
    env.close()
    print(f"{args.task}: {len(offsets)} picks in {args.episodes} episodes (seeds {args.seed}..)")
    low, high = np.array(placing.HELD_OFFSET_LOW), np.array(placing.HELD_OFFSET_HIGH)
    for axis, name in enumerate("xyz"):
        p5, p50, p95 = np.percentile(offsets[:, axis], [5, 50, 95]) * 100
        line = f"  {name}: 5/50/95th percentile {p5:+.2f} {p50:+.2f} {p95:+.2f} cm; "
        if low[axis] == high[axis]:  # y: not sampled, the closing fingers centre the box
            print(line + "placing does not sample it (the fingers set it as they close)")
            continue
        outside = np.mean((offsets[:, axis] < low[axis]) | (offsets[:, axis] > high[axis]))
        print(line + f"outside placing's range [{low[axis] * 100:+.1f}, {high[axis] * 100:+.1f}] cm: {outside:.0%}")


if __name__ == "__main__":
    main()
