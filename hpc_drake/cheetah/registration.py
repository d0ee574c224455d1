"""Env ids of the half-cheetah tasks (registered with the arm's, on `import hpc_drake`)."""

from __future__ import annotations

import gymnasium as gym

# env id -> task name (hpc_drake.cheetah.tasks)
CHEETAH_ENV_IDS = {
    "hpc_drake/CheetahWalk-v0": "cheetah_walk",
    "hpc_drake/CheetahRun-v0": "cheetah_run",
    "hpc_drake/CheetahJog-v0": "cheetah_jog",
}


def register_cheetah_envs() -> None:
    for env_id, task in CHEETAH_ENV_IDS.items():
        if env_id not in gym.registry:
            # the env truncates at its time limit itself (as the humanoid's), no TimeLimit wrapper
            gym.register(env_id, entry_point="hpc_drake.cheetah.env:CheetahEnv", kwargs={"task": task})
