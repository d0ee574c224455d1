"""Env ids of the humanoid tasks (registered with the arm's, on `import hpc_drake`)."""

from __future__ import annotations

import gymnasium as gym

# env id -> task name (hpc_drake.humanoid.tasks)
HUMANOID_ENV_IDS = {
    "hpc_drake/HumanoidWalk-v0": "humanoid_walk",
    "hpc_drake/HumanoidRun-v0": "humanoid_run",
    "hpc_drake/HumanoidJog-v0": "humanoid_jog",
}


def register_humanoid_envs() -> None:
    """The humanoid's ids, the half-cheetah's and the walker's (hpc_drake.cheetah, hpc_drake.walker:
    the lighter models)."""
    from hpc_drake.cheetah.registration import register_cheetah_envs
    from hpc_drake.walker.registration import register_walker_envs

    register_cheetah_envs()
    register_walker_envs()
    for env_id, task in HUMANOID_ENV_IDS.items():
        if env_id not in gym.registry:
            # the env truncates at its time limit itself (as the arm's), no TimeLimit wrapper
            gym.register(env_id, entry_point="hpc_drake.humanoid.env:HumanoidEnv", kwargs={"task": task})
