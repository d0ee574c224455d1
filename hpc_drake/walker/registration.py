"""Env ids of the walker tasks (registered with the arm's, on `import hpc_drake`)."""

from __future__ import annotations

import gymnasium as gym

# env id -> task name (hpc_drake.walker.tasks)
WALKER_ENV_IDS = {
    "hpc_drake/WalkerWalk-v0": "walker_walk",
    "hpc_drake/WalkerRun-v0": "walker_run",
    "hpc_drake/WalkerJog-v0": "walker_jog",
}


def register_walker_envs() -> None:
    for env_id, task in WALKER_ENV_IDS.items():
        if env_id not in gym.registry:
            # the env truncates at its time limit itself (as the humanoid's), no TimeLimit wrapper
            gym.register(env_id, entry_point="hpc_drake.walker.env:WalkerEnv", kwargs={"task": task})
