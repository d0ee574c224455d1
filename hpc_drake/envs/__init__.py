"""Gymnasium envs over the Drake diagram, registered as hpc_drake/<Task>-v0 on `import hpc_drake`."""

from __future__ import annotations

import gymnasium as gym

# env id -> task name (hpc_drake.tasks.spec)
ENV_IDS = {
    "hpc_drake/Reaching-v0": "reaching",
    "hpc_drake/Grasping-v0": "grasping",
    "hpc_drake/Releasing-v0": "releasing",
    "hpc_drake/Picking-v0": "picking",
    "hpc_drake/Placing-v0": "placing",
    "hpc_drake/PickAndPlace-v0": "pick_and_place",
    "hpc_drake/PickAndPlaceLevel1-v0": "pick_and_place_level1",
}
TASK_ENV_IDS = {task: env_id for env_id, task in ENV_IDS.items()}


def register_envs() -> None:
    for env_id, task in ENV_IDS.items():
        if env_id not in gym.registry:
            # The env truncates at its task's time limit itself (info carries why), so no
            # TimeLimit wrapper is registered on top.
            gym.register(env_id, entry_point="hpc_drake.envs.task_env:HpcTaskEnv",
                         kwargs={"task": task})
