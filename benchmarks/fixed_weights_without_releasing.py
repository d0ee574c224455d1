"""HPC with the fixed primitives alone on placing_without_releasing (placing over reaching and
grasping): do they fall short, and is letting go all they miss?

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/fixed_weights_without_releasing.py [--episodes 100]
        [--scripted] [--oracle-release] [--grasping-heights] [--json-dir training/eval]

Constant weights over the shipped reaching and grasping (all reaching, all grasping, half and
half), and a switch from all reaching to all grasping while the box is over the destination
(box_over_destination: grasping, given a box held low, opens the hand to grasp it again), on
hpc_drake/PlacingWithoutReleasing-v0 in meta mode, deterministic, on the held-out seeds
100000.., written as fixed_weights_placing_without_releasing.json.

--oracle-release asks whether letting go is all they miss: beside each constant weighting
(scaled by 1 - w) a scripted auxiliary over the gripper alone (AuxiliaryLeaf over "gripper",
weight w for each w in ORACLE_WEIGHTS) opens the hand as fast as the action allows once the box
is over the destination (tasks.placing_without_releasing.box_over_destination: within
OVER_DESTINATION_XY in xy, its centre within OVER_DESTINATION_HEIGHT of its resting height),
with std RELEASE_STD; elsewhere its std is FREE_STD and its mean 0, so it adds nothing
(tasks.placing_without_releasing.scripted_release). Written as
fixed_weights_placing_without_releasing_oracle_release.json.

--scripted: over the scripted reaching and grasping (hpc_drake.systems.scripted) instead of the
shipped ones (the scripted grasping keeps a held box held); the files end in _scripted.

--grasping-heights prints why the switch places boxes: the shipped grasping's gripper mean
(pre-tanh; < 0 opens the hand) for a box held where reaching leaves it over the destination
(after HOLD_STEPS steps of all reaching, the first PROBE_EPISODES held-out starts), and for the
same hand and box raised together by each of PROBE_RAISES.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

import hpc_drake  # noqa: E402,F401
from hpc_drake.rl.evaluate import platform_record, write_json  # noqa: E402
from hpc_drake.rl.publish import DEFAULT_SEED  # noqa: E402
from hpc_drake.robot import scene  # noqa: E402
from hpc_drake.tasks.placing_without_releasing import (FREE_STD, RELEASE_STD, box_over_destination,  # noqa: E402
                                                     scripted_release)
from hpc_drake.tasks.spec import get_task  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fixed_weights import evaluate_all  # noqa: E402

TASK = "placing_without_releasing"
ENV_ID = "hpc_drake/PlacingWithoutReleasing-v0"
ORACLE_WEIGHTS = (0.05, 0.5)
CONSTANT = {"all reaching": (1.0, 0.0), "all grasping": (0.0, 1.0), "half and half": (0.5, 0.5)}
HOLD_STEPS, PROBE_EPISODES = 40, 4
PROBE_RAISES = (-0.02, 0.0, 0.03, 0.06, 0.1, 0.15, 0.2)  # m


def oracle_release_tree(primitives=None):
    """The shipped (or, with primitives="scripted", the scripted) reaching and grasping, the
    weights from outside, and the scripted release."""
    from dataclasses import replace

    from hpc_drake.hierarchy import tree_from_sources
    from hpc_drake.systems.tree import AuxiliaryLeaf

    node = tree_from_sources(TASK, primitives, "input")
    return replace(node, auxiliary=AuxiliaryLeaf(TASK, scripted_release, "scripted", action_names=("gripper",)))


def grasping_heights() -> None:
    """The --grasping-heights table (module doc)."""
    from hpc_drake.checkpoints import default_checkpoint_dir, load_policy
    from hpc_drake.tasks.spec import feature_indices

    env = gym.make(ENV_ID, mode="meta", deterministic=True)
    features, grasping = get_task(TASK).feature_slices, get_task("grasping")
    sieve = feature_indices(get_task(TASK).features, grasping.features)
    policy, _ = load_policy(default_checkpoint_dir("grasping"), kind="primitive", task="grasping")
    raised = [grasping.feature_slices[name].start + 2 for name in ("ee_position", "object_position")]
    print("grasping's gripper mean (pre-tanh, < 0 opens) with the held box raised by " +
          ", ".join(f"{dz:+.2f}" for dz in PROBE_RAISES) + " m")
    for k in range(PROBE_EPISODES):
        obs, _ = env.reset(seed=DEFAULT_SEED + k)
        for _ in range(HOLD_STEPS):
            obs, *_ = env.step(np.array([1.0, 0.0]))
        means = []
        for dz in PROBE_RAISES:
            x = obs[sieve].copy()
            x[raised] += dz
            with torch.no_grad():
                means.append(float(policy(torch.as_tensor(x, dtype=torch.float32)[None])[0][0, -1]))
        lift = float(obs[features["object_position"]][2] - scene.BOX_REST_Z)
        print(f"  seed {DEFAULT_SEED + k}: box {lift:.3f} m above its rest height: " +
              " ".join(f"{m:+.2f}" for m in means))
    env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--oracle-release", action="store_true", help="beside a scripted auxiliary that lets go")
    parser.add_argument("--json-dir", help="write the result there")
    parser.add_argument("--grasping-heights", action="store_true", help="only the grasping probe (module doc)")
    parser.add_argument("--scripted", action="store_true", help="over the scripted reaching and grasping")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.grasping_heights:
        return grasping_heights()
    found = {name: (lambda obs, w=np.array(w): w) for name, w in CONSTANT.items()}
    found["grasping over the destination"] = lambda obs: np.array([0.0, 1.0] if box_over_destination(obs)
                                                                  else [1.0, 0.0])
    if args.oracle_release:
        found = {f"{name}, release at {a}": (lambda obs, w=np.array(w), a=a: np.append((1 - a) * w, a))
                 for name, w in CONSTANT.items() for a in ORACLE_WEIGHTS}  # the switch needs no release
    primitives = "scripted" if args.scripted else None
    env = gym.make(ENV_ID, mode="meta", deterministic=True,
                   primitives=oracle_release_tree(primitives) if args.oracle_release else primitives)
    results = evaluate_all(env, found, args.episodes, TASK, width=34)
    env.close()
    if args.json_dir:
        name_file = (f"fixed_weights_{TASK}" + ("_oracle_release" if args.oracle_release else "")
                     + ("_scripted" if args.scripted else ""))
        described = ("the scripted reaching and grasping (hpc_drake.systems.scripted)" if args.scripted
                     else "the shipped reaching and grasping (training/checkpoints/)")
        if args.oracle_release:
            described += (f", and a scripted auxiliary over the gripper (std {RELEASE_STD} over the destination, "
                          f"{FREE_STD} elsewhere) opening the hand")
        write_json(Path(args.json_dir) / f"{name_file}.json", {
            "task": TASK, "env_id": ENV_ID, "episodes": args.episodes, "seed": DEFAULT_SEED,
            "primitives": described,
            "command": f"benchmarks/fixed_weights_without_releasing.py --episodes {args.episodes} "
                       f"--json-dir {args.json_dir}" + (" --oracle-release" if args.oracle_release else "")
                       + (" --scripted" if args.scripted else ""),
            "results": results, "platform": platform_record()})


if __name__ == "__main__":
    main()
