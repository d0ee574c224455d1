"""What a level-2 meta-policy adds: success with fixed weights vs the shipped meta-policy.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/fixed_weights.py [--episodes 20] [--tasks picking placing]

Over the shipped primitives, deterministic episodes on the held-out seeds 100000.. : constant
weights (all on the first primitive, all on the second, half and half) against the shipped
meta-policy (training/checkpoints/<task>/).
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
from hpc_drake.rl.evaluate import evaluate_policy  # noqa: E402
from hpc_drake.tasks.spec import get_task  # noqa: E402

SEED = 100_000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--tasks", nargs="+", default=["picking", "placing"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    for task in args.tasks:
        first, second = get_task(task).children
        env = gym.make(TASK_ENV_IDS[task], mode="meta", deterministic=True)
        meta, _ = load_policy(default_checkpoint_dir(task), kind="meta_policy", task=task)

        def learned(obs):
            with torch.no_grad():
                return meta(torch.as_tensor(obs, dtype=torch.float32)).numpy()

        policies = {f"all {first}": lambda obs: np.array([1.0, 0.0]),
                    f"all {second}": lambda obs: np.array([0.0, 1.0]),
                    "half and half": lambda obs: np.array([0.5, 0.5]),
                    "shipped meta-policy": learned}
        for name, policy in policies.items():
            result = evaluate_policy(env, policy, args.episodes, SEED)
            print(f"{task:8s} {name:22s} success {result['success_rate']:.2f}  "
                  f"mean return {result['mean_return']:7.1f}  mean length {result['mean_length']:6.1f}")
        env.close()


if __name__ == "__main__":
    main()
