"""Env ids of the half-cheetah tasks (registered with the arm's, on `import hpc_drake`)."""

from __future__ import annotations

from hpc_drake.humanoid.registration import register_locomotion_ids

# env id -> task name (hpc_drake.cheetah.tasks)
CHEETAH_ENV_IDS = {
    "hpc_drake/CheetahWalk-v0": "cheetah_walk",
    "hpc_drake/CheetahRun-v0": "cheetah_run",
    "hpc_drake/CheetahJog-v0": "cheetah_jog",
}


def register_cheetah_envs() -> None:
    register_locomotion_ids(CHEETAH_ENV_IDS, "hpc_drake.cheetah.env:CheetahEnv")
