"""HPC with the fixed primitives alone on picking_yawed (the box yawed +-45 deg): does it fall short?

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/fixed_weights_yawed.py [--episodes 100]
        [--policies NAME ...] [--json-dir training/eval] [--oracle-yaw] [--task placing_yawed]

The policies of benchmarks/fixed_weights.py for picking (constant weights, the scripted
distance switch, the shipped picking meta-policy), each run on hpc_drake/PickingYawed-v0 in
meta mode over the shipped reaching and grasping, deterministic, on the held-out seeds
100000.. The picking meta-policy reads picking's features: the box's yaw (object_yaw) is
taken out of the observation for it. The policies are independent runs, so they may go in
parallel processes (--policies NAME --parts-dir DIR); each writes its part
(DIR/fixed_weights_picking_yawed.<name>.part.json), and --merge --parts-dir DIR joins them into
<json-dir>/fixed_weights_picking_yawed.json. Without --parts-dir the policies run one after
another and the result is written at the end.

--oracle-yaw asks whether the wrist's turn is all the fixed primitives miss: beside each
policy's weights (scaled by 1 - ORACLE_WEIGHT) a scripted auxiliary over the yaw alone
(AuxiliaryLeaf over "dyaw", weight ORACLE_WEIGHT, std ORACLE_STD: it sets the yaw command)
turns the hand to the nearest face-aligned yaw, read from the observation's object_yaw_in_hand,
as fast as the action allows; written as fixed_weights_picking_yawed_oracle_yaw.json.

--task placing_yawed does the same for placing_yawed (the destination yawed +-45 deg): placing's
policies of benchmarks/fixed_weights.py on hpc_drake/PlacingYawed-v0 over the shipped reaching
and releasing, written as fixed_weights_placing_yawed[_oracle_yaw].json. There the box turns
with the hand, so the oracle turns it by the destination's yaw minus the box's, read from
object_yaw_to_destination (the negative of the feature's angle). With --oracle-yaw one more
policy, "hold until turned", asks whether the turn is done too late: all weight on the first
child (reaching: it carries or approaches, the gripper untouched) until the yaw error is within
HOLD_TOLERANCE, then the scripted meta-policy.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

import hpc_drake  # noqa: E402,F401
from hpc_drake.envs import TASK_ENV_IDS  # noqa: E402
from hpc_drake.rl.evaluate import evaluate_policy, platform_record, write_json  # noqa: E402
from hpc_drake.rl.publish import DEFAULT_SEED  # noqa: E402
from hpc_drake.tasks.spec import feature_indices, get_task  # noqa: E402

import sys  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fixed_weights import policies as picking_policies  # noqa: E402

# variant -> (the task its policies are for, the yaw feature, the sign of the hand's turn that
# zeroes the feature's angle: the box's yaw in the hand falls as the hand turns towards it, the
# box's yaw to the destination rises as the hand, holding it, turns)
VARIANTS = {"picking_yawed": ("picking", "object_yaw_in_hand", 1.0),
            "placing_yawed": ("placing", "object_yaw_to_destination", -1.0)}
ORACLE_WEIGHT, ORACLE_STD = 0.05, 0.01  # precision 500 on the yaw, against grasping's ~50-100
HOLD_TOLERANCE = 0.1  # rad: "hold until turned" hands over within half placing_yawed's 0.2 rad


def oracle_yaw_tree(task: str):
    """The shipped primitives of `task`, the weights from outside, and the scripted yaw auxiliary."""
    from dataclasses import replace

    from hpc_drake.control.action_to_target import ROTATION_SCALE
    from hpc_drake.hierarchy import tree_from_sources
    from hpc_drake.systems.tree import AuxiliaryLeaf

    _, feature, sign = VARIANTS[task]
    yaw_slice = get_task(task).feature_slices[feature]

    def turn(obs):
        cos4d, sin4d = np.asarray(obs)[yaw_slice]
        d = sign * np.arctan2(sin4d, cos4d) / 4.0  # the hand's turn to alignment, [-pi/4, pi/4]
        # the action that turns the hand by d in one policy step, within tanh's range
        return np.array([np.arctanh(np.clip(d / ROTATION_SCALE, -0.99, 0.99))]), np.array([ORACLE_STD])

    node = tree_from_sources(task, None, "input")
    return replace(node, auxiliary=AuxiliaryLeaf(task, turn, "scripted", action_names=("dyaw",)))


def yaw_error(task: str, obs) -> float:
    """|the turn to alignment| (rad) from the observation's yaw feature (cos 4d, sin 4d)."""
    cos4d, sin4d = np.asarray(obs)[get_task(task).feature_slices[VARIANTS[task][1]]]
    return abs(float(np.arctan2(sin4d, cos4d)) / 4.0)


def hold_until_turned(task: str, then):
    """All weight on the first child until the yaw error is within HOLD_TOLERANCE, then `then`."""
    def policy(obs):
        return np.array([1.0, 0.0]) if yaw_error(task, obs) > HOLD_TOLERANCE else then(obs)
    return policy


def policies(task: str) -> dict:
    """name -> obs (`task`'s features) -> weights over its children: the policies for the task
    it varies (picking or placing), which read that task's features."""
    base = VARIANTS[task][0]
    yawed, plain = get_task(task), get_task(base)
    keep = feature_indices(yawed.features, plain.features)
    found = {}
    for name, policy in picking_policies(base).items():
        found[name] = (lambda obs, policy=policy: policy(np.asarray(obs)[keep]))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--policies", nargs="+", help="which (default: all)")
    parser.add_argument("--json-dir", help="write the result (or this run's part) there")
    parser.add_argument("--parts-dir", help="write each policy's part here (parallel runs) / --merge reads them")
    parser.add_argument("--merge", action="store_true", help="join the parts of --parts-dir into --json-dir")
    parser.add_argument("--oracle-yaw", action="store_true", help="beside a scripted auxiliary that turns the wrist")
    parser.add_argument("--task", choices=list(VARIANTS), default="picking_yawed")
    args = parser.parse_args()
    torch.set_num_threads(1)
    found = policies(args.task)
    name_file = f"fixed_weights_{args.task}" + ("_oracle_yaw" if args.oracle_yaw else "")
    if args.oracle_yaw:
        found["hold until turned"] = hold_until_turned(args.task, found["scripted meta-policy"])
        found = {name: (lambda obs, policy=policy: np.append((1 - ORACLE_WEIGHT) * _normalised(policy(obs)),
                                                             ORACLE_WEIGHT))
                 for name, policy in found.items()}
    if args.merge:
        results = {}
        for name in found:
            part = Path(args.parts_dir) / f"{name_file}.{name.replace(' ', '_')}.part.json"
            if part.is_file():
                results[name] = json.loads(part.read_text())["result"]
        _write(args, results, name_file)
        return
    names = args.policies or list(found)
    unknown = sorted(set(names) - set(found))
    if unknown:
        raise SystemExit(f"unknown policies {unknown}; known: {list(found)}")
    env = gym.make(TASK_ENV_IDS[args.task], mode="meta", deterministic=True,
                   **({"primitives": oracle_yaw_tree(args.task)} if args.oracle_yaw else {}))
    results = {}
    for name in names:
        result = evaluate_policy(env, found[name], args.episodes, DEFAULT_SEED,
                                 on_episode=lambda k, ret, length, info, name=name: print(
                                     f"  {name} episode {k}: success {bool(info.get('is_success'))}, "
                                     f"length {length}", flush=True))
        result = {k: v for k, v in result.items() if k != "returns"}
        print(f"{args.task} {name:22s} success {result['success_rate']:.2f}  mean return {result['mean_return']:7.1f}  "
              f"mean length {result['mean_length']:6.1f}", flush=True)
        results[name] = result
        if args.parts_dir:
            write_json(Path(args.parts_dir) / f"{name_file}.{name.replace(' ', '_')}.part.json",
                       {"policy": name, "result": result})
    env.close()
    if args.json_dir and not args.parts_dir:
        _write(args, results, name_file)


def _normalised(weights) -> np.ndarray:
    weights = np.asarray(weights, float)
    return weights / weights.sum() if weights.sum() > 0 else np.full(len(weights), 1.0 / len(weights))


def _write(args, results: dict, name_file: str) -> None:
    oracle = " --oracle-yaw" if args.oracle_yaw else ""
    task = "" if args.task == "picking_yawed" else f" --task {args.task}"
    first, second = get_task(args.task).children
    primitives = f"the shipped {first} and {second} (training/checkpoints/)"
    if args.oracle_yaw:
        aligned = ("the hand to the nearest face-aligned yaw" if args.task == "picking_yawed"
                   else "the held box to the nearest yaw that fits the destination")
        primitives += f", and a scripted auxiliary over dyaw (weight {ORACLE_WEIGHT}, std {ORACLE_STD}) turning {aligned}"
    write_json(Path(args.json_dir) / f"{name_file}.json", {
        "task": args.task, "env_id": TASK_ENV_IDS[args.task], "episodes": args.episodes, "seed": DEFAULT_SEED,
        "primitives": primitives,
        "command": f"benchmarks/fixed_weights_yawed.py --episodes {args.episodes} --json-dir {args.json_dir}{oracle}{task}"
                   + (" (here one process per policy, --policies NAME --parts-dir DIR, then --merge --parts-dir DIR)"
                      if args.merge else ""),
        "results": results, "platform": platform_record()})


if __name__ == "__main__":
    main()
