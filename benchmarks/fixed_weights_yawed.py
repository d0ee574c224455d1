"""HPC with the fixed primitives alone on picking_yawed (the box yawed +-45 deg): does it fall short?

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/fixed_weights_yawed.py [--episodes 100]
        [--policies NAME ...] [--json-dir training/eval]

The policies of benchmarks/fixed_weights.py for picking (constant weights, the scripted
distance switch, the shipped picking meta-policy), each run on hpc_drake/PickingYawed-v0 in
meta mode over the shipped reaching and grasping, deterministic, on the held-out seeds
100000.. The picking meta-policy reads picking's features: the box's yaw (object_yaw) is
taken out of the observation for it. The policies are independent runs, so they may go in
parallel processes (--policies NAME --parts-dir DIR); each writes its part
(DIR/fixed_weights_picking_yawed.<name>.part.json), and --merge --parts-dir DIR joins them into
<json-dir>/fixed_weights_picking_yawed.json. Without --parts-dir the policies run one after
another and the result is written at the end.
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
from hpc_drake.rl.evaluate import evaluate_policy, platform_record, write_json  # noqa: E402
from hpc_drake.rl.publish import DEFAULT_SEED  # noqa: E402
from hpc_drake.tasks.spec import get_task  # noqa: E402

import sys  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fixed_weights import policies as picking_policies  # noqa: E402

TASK, ENV_ID, NAME = "picking_yawed", "hpc_drake/PickingYawed-v0", "fixed_weights_picking_yawed"


def policies() -> dict:
    """name -> obs (picking_yawed's features) -> weights over (reaching, grasping)."""
    yawed, picking = get_task(TASK), get_task("picking")
    keep = np.concatenate([np.arange(yawed.feature_slices[f].start, yawed.feature_slices[f].stop)
                           for f in picking.features])
    found = {}
    for name, policy in picking_policies("picking").items():
        found[name] = (lambda obs, policy=policy: policy(np.asarray(obs)[keep]))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--policies", nargs="+", help="which (default: all)")
    parser.add_argument("--json-dir", help="write the result (or this run's part) there")
    parser.add_argument("--parts-dir", help="write each policy's part here (parallel runs) / --merge reads them")
    parser.add_argument("--merge", action="store_true", help="join the parts of --parts-dir into --json-dir")
    args = parser.parse_args()
    torch.set_num_threads(1)
    found = policies()
    if args.merge:
        results = {}
        for name in found:
            part = Path(args.parts_dir) / f"{NAME}.{name.replace(' ', '_')}.part.json"
            if part.is_file():
                results[name] = json.loads(part.read_text())["result"]
        _write(args, results)
        return
    names = args.policies or list(found)
    unknown = sorted(set(names) - set(found))
    if unknown:
        raise SystemExit(f"unknown policies {unknown}; known: {list(found)}")
    env = gym.make(ENV_ID, mode="meta", deterministic=True)
    results = {}
    for name in names:
        result = evaluate_policy(env, found[name], args.episodes, DEFAULT_SEED,
                                 on_episode=lambda k, ret, length, info, name=name: print(
                                     f"  {name} episode {k}: success {bool(info.get('is_success'))}, "
                                     f"length {length}", flush=True))
        result = {k: v for k, v in result.items() if k != "returns"}
        print(f"{TASK} {name:22s} success {result['success_rate']:.2f}  mean return {result['mean_return']:7.1f}  "
              f"mean length {result['mean_length']:6.1f}", flush=True)
        results[name] = result
        if args.parts_dir:
            write_json(Path(args.parts_dir) / f"{NAME}.{name.replace(' ', '_')}.part.json",
                       {"policy": name, "result": result})
    env.close()
    if args.json_dir and not args.parts_dir:
        _write(args, results)


def _write(args, results: dict) -> None:
    write_json(Path(args.json_dir) / f"{NAME}.json", {
        "task": TASK, "env_id": ENV_ID, "episodes": args.episodes, "seed": DEFAULT_SEED,
        "primitives": "the shipped reaching and grasping (training/checkpoints/)",
        "command": f"benchmarks/fixed_weights_yawed.py --episodes {args.episodes} --json-dir {args.json_dir} "
                   f"(here one process per policy, --policies NAME --parts-dir DIR, then --merge --parts-dir DIR)",
        "results": results, "platform": platform_record()})


if __name__ == "__main__":
    main()
