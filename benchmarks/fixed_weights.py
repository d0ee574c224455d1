"""What a level-2 meta-policy adds: success with fixed weights vs the scripted and learned ones.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/fixed_weights.py [--episodes 100]
        [--tasks picking placing] [--json-dir training/eval] [--no-constant]

Over the shipped primitives, deterministic episodes on the held-out seeds 100000.. : constant
weights (all on the first primitive, all on the second, half and half), the scripted
meta-policy (hpc_drake.systems.scripted: a switch at a distance), and the shipped meta-policy
(training/checkpoints/<task>/) where there is one. With --json-dir, writes
fixed_weights_<task>.json there. --no-constant leaves out the constant weights (on
pick-and-place each of their episodes runs to the 400-step limit: 3 x 40k steps for 100
episodes).
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

import hpc_drake  # noqa: E402,F401
from hpc_drake.checkpoints import default_checkpoint_dir, load_policy  # noqa: E402
from hpc_drake.envs import TASK_ENV_IDS  # noqa: E402
from hpc_drake.rl.evaluate import evaluate_policy, write_json  # noqa: E402
from hpc_drake.rl.publish import DEFAULT_SEED  # noqa: E402
from hpc_drake.systems.scripted import scripted_meta_policy  # noqa: E402
from hpc_drake.tasks.spec import get_task  # noqa: E402


def policies(task: str, constant: bool = True) -> dict:
    first, second = get_task(task).children
    found = {}
    if constant:
        found = {f"all {first}": lambda obs: np.array([1.0, 0.0]),
                 f"all {second}": lambda obs: np.array([0.0, 1.0]),
                 "half and half": lambda obs: np.array([0.5, 0.5])}
    found["scripted meta-policy"] = scripted_meta_policy(task)
    if (default_checkpoint_dir(task) / "policy.json").exists():
        meta, _ = load_policy(default_checkpoint_dir(task), kind="meta_policy", task=task)

        def learned(obs):
            with torch.no_grad():
                return meta(torch.as_tensor(obs, dtype=torch.float32)).numpy()

        found["shipped meta-policy"] = learned
    return found


def evaluate_all(env, policies: dict, episodes: int, task: str, width: int = 22) -> dict:
    """Each named policy on `episodes` held-out episodes (seeds DEFAULT_SEED..), a line each:
    name -> evaluate_policy's result without the per-episode returns."""
    results = {}
    for name, policy in policies.items():
        result = evaluate_policy(env, policy, episodes, DEFAULT_SEED)
        results[name] = {k: v for k, v in result.items() if k != "returns"}
        print(f"{task} {name:{width}s} success {result['success_rate']:.2f}  mean return {result['mean_return']:7.1f}  "
              f"mean length {result['mean_length']:6.1f}  outcomes {result.get('outcomes')}", flush=True)
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--tasks", nargs="+", default=["picking", "placing"])
    parser.add_argument("--json-dir", help="write fixed_weights_<task>.json here")
    parser.add_argument("--no-constant", action="store_true", help="only the scripted and shipped meta-policies")
    args = parser.parse_args()
    torch.set_num_threads(1)
    for task in args.tasks:
        env = gym.make(TASK_ENV_IDS[task], mode="meta", deterministic=True)
        results = {}
        for name, policy in policies(task, constant=not args.no_constant).items():
            result = evaluate_policy(env, policy, args.episodes, DEFAULT_SEED)
            results[name] = {k: v for k, v in result.items() if k != "returns"}
            print(f"{task:8s} {name:22s} success {result['success_rate']:.2f}  "
                  f"mean return {result['mean_return']:7.1f}  mean length {result['mean_length']:6.1f}", flush=True)
        env.close()
        if args.json_dir:
            write_json(os.path.join(args.json_dir, f"fixed_weights_{task}.json"),
                       {"task": task, "episodes": args.episodes, "seed": DEFAULT_SEED,
                        "command": f"benchmarks/fixed_weights.py --episodes {args.episodes} --tasks {task} "
                                   f"--json-dir {args.json_dir}" + (" --no-constant" if args.no_constant else ""),
                        "results": results})


if __name__ == "__main__":
    main()
