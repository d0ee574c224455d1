"""HPC with the fixed primitives alone on placing_bin (walls around the destination): do they fall short?

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/fixed_weights_bin.py [--episodes 100]
        [--policies NAME ...] [--oracle-lift] [--json-dir training/eval]

Placing's policies of benchmarks/fixed_weights.py (constant weights, the scripted xy switch,
the shipped placing meta-policy: placing_bin has placing's features) on hpc_drake/PlacingBin-v0
in meta mode over the shipped reaching and releasing, deterministic, on the held-out seeds
100000.., written as fixed_weights_placing_bin.json.

--oracle-lift asks whether a lift over the wall is all the fixed primitives miss: beside each
policy's weights (scaled by 1 - ORACLE_WEIGHT) a scripted auxiliary over dz alone (AuxiliaryLeaf
over "dz", weight ORACLE_WEIGHT) raises the box as fast as the action allows while it is outside
the bin's inner faces and its bottom below the walls' top + LIFT_CLEARANCE, with std ORACLE_STD
(it sets the height); elsewhere its std is FREE_STD, so it adds nothing and the fixed primitives
move the box as they would. Written as fixed_weights_placing_bin_oracle_lift.json.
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
from hpc_drake.tasks.spec import get_task  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fixed_weights import evaluate_all, policies as placing_policies  # noqa: E402

TASK = "placing_bin"
ORACLE_WEIGHT, ORACLE_STD, FREE_STD = 0.05, 0.01, 1e3
LIFT_CLEARANCE = 0.03  # m between the box's bottom and the walls' top while it crosses them


def wall_in_the_way(obs) -> bool:
    """The box outside the bin's inner faces (less its half-size) with its bottom below the
    walls' top + LIFT_CLEARANCE."""
    box = np.asarray(obs)[get_task(TASK).feature_slices["object_position"]]
    inside = (np.max(np.abs(box[:2] - np.asarray(scene.BIN_CENTER_XY)))
              < scene.BIN_INNER_HALF_WIDTH - scene.BOX_SIZE[0] / 2)
    low = box[2] - scene.BOX_SIZE[2] / 2 < scene.TABLE_TOP_Z + scene.BIN_WALL_HEIGHT + LIFT_CLEARANCE
    return bool(low and not inside)


def oracle_lift_tree():
    """The shipped reaching and releasing, the weights from outside, and the scripted lift."""
    from dataclasses import replace

    from hpc_drake.hierarchy import tree_from_sources
    from hpc_drake.systems.tree import AuxiliaryLeaf

    def lift(obs):
        if wall_in_the_way(obs):
            return np.array([np.arctanh(0.99)]), np.array([ORACLE_STD])
        return np.array([0.0]), np.array([FREE_STD])

    node = tree_from_sources(TASK, None, "input")
    return replace(node, auxiliary=AuxiliaryLeaf(TASK, lift, "scripted", action_names=("dz",)))


def _normalised(weights) -> np.ndarray:
    weights = np.asarray(weights, float)
    return weights / weights.sum() if weights.sum() > 0 else np.full(len(weights), 1.0 / len(weights))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--policies", nargs="+", help="which (default: all)")
    parser.add_argument("--oracle-lift", action="store_true", help="beside a scripted auxiliary that lifts over the wall")
    parser.add_argument("--json-dir", help="write the result there")
    args = parser.parse_args()
    torch.set_num_threads(1)
    found = placing_policies("placing")
    if args.oracle_lift:
        found = {name: (lambda obs, policy=policy: np.append((1 - ORACLE_WEIGHT) * _normalised(policy(obs)),
                                                             ORACLE_WEIGHT))
                 for name, policy in found.items()}
    names = args.policies or list(found)
    unknown = sorted(set(names) - set(found))
    if unknown:
        raise SystemExit(f"unknown policies {unknown}; known: {list(found)}")
    env = gym.make("hpc_drake/PlacingBin-v0", mode="meta", deterministic=True,
                   **({"primitives": oracle_lift_tree()} if args.oracle_lift else {}))
    results = evaluate_all(env, {name: found[name] for name in names}, args.episodes, TASK)
    env.close()
    if args.json_dir:
        name_file = f"fixed_weights_{TASK}" + ("_oracle_lift" if args.oracle_lift else "")
        primitives = "the shipped reaching and releasing (training/checkpoints/)"
        if args.oracle_lift:
            primitives += (f", and a scripted auxiliary over dz (weight {ORACLE_WEIGHT}, std {ORACLE_STD} while a wall "
                           f"is in the way, {FREE_STD} elsewhere) lifting the box over the walls")
        write_json(Path(args.json_dir) / f"{name_file}.json", {
            "task": TASK, "env_id": "hpc_drake/PlacingBin-v0", "episodes": args.episodes, "seed": DEFAULT_SEED,
            "primitives": primitives,
            "command": f"benchmarks/fixed_weights_bin.py --episodes {args.episodes} --json-dir {args.json_dir}"
                       + (" --oracle-lift" if args.oracle_lift else "") + (
                           f" --policies {' '.join(repr(n) for n in names)}" if args.policies else ""),
            "results": results, "platform": platform_record()})


if __name__ == "__main__":
    main()
