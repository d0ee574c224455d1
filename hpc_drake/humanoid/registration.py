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
    register_locomotion_ids(HUMANOID_ENV_IDS, "hpc_drake.humanoid.env:HumanoidEnv")


def register_locomotion_ids(env_ids: dict[str, str], entry_point: str) -> None:
    """Register each env id -> task of a locomotion model (the humanoid's, the half-cheetah's,
    the walker's) once."""
    for env_id, task in env_ids.items():
        if env_id not in gym.registry:
            # the env truncates at its time limit itself (as the arm's), no TimeLimit wrapper
            gym.register(env_id, entry_point=entry_point, kwargs={"task": task})
