"""Gymnasium envs over the Drake diagram, registered as hpc_drake/<Task>-v0 on `import hpc_drake`."""

from __future__ import annotations

import os
import sys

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
    "hpc_drake/PickingYawed-v0": "picking_yawed",  # picking with the box yawed +-45 deg (tasks.picking_yawed)
    "hpc_drake/PlacingYawed-v0": "placing_yawed",  # placing at a destination yawed +-45 deg (tasks.placing_yawed)
    "hpc_drake/PlacingBin-v0": "placing_bin",  # placing into a bin whose walls reaching runs into (tasks.placing_bin)
    # placing over reaching and grasping, without a releasing skill (tasks.placing_without_releasing)
    "hpc_drake/PlacingWithoutReleasing-v0": "placing_without_releasing",
}
TASK_ENV_IDS = {task: env_id for env_id, task in ENV_IDS.items()}


def register_envs() -> None:
    for env_id, task in ENV_IDS.items():
        if env_id not in gym.registry:
            # The env truncates at its task's time limit itself (info carries why), so no
            # TimeLimit wrapper is registered on top.
            gym.register(env_id, entry_point="hpc_drake.envs.task_env:HpcTaskEnv",
                         kwargs={"task": task})
    from hpc_drake.humanoid.registration import register_humanoid_envs

    register_humanoid_envs()  # hpc_drake/HumanoidWalk-v0 ..., CheetahWalk-v0 ..., WalkerWalk-v0 ...


def _torch_on_one_thread_after_fork() -> None:
    """In a forked child (gymnasium's AsyncVectorEnv on Linux forks by default), run torch on
    one thread. Torch's CPU build parallelises with GNU OpenMP, whose thread pool does not
    survive fork: a child's first parallel op (loading a checkpoint's weights is one) waits
    forever for the parent's pool threads. The parent has usually started that pool already:
    the vector env builds one env there first, to read its spaces. One thread per worker
    process is also what a vector of envs wants. Torch is not imported here for this."""
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_torch_on_one_thread_after_fork)
