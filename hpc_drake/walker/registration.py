"""Env ids of the walker tasks (registered with the arm's, on `import hpc_drake`)."""

from __future__ import annotations

from hpc_drake.humanoid.registration import register_locomotion_ids

# env id -> task name (hpc_drake.walker.tasks)
WALKER_ENV_IDS = {
    "hpc_drake/WalkerWalk-v0": "walker_walk",
    "hpc_drake/WalkerRun-v0": "walker_run",
    "hpc_drake/WalkerJog-v0": "walker_jog",
}


def register_walker_envs() -> None:
    register_locomotion_ids(WALKER_ENV_IDS, "hpc_drake.walker.env:WalkerEnv")
