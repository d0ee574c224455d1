"""Registers each task env's Diagram with `hpc-drake diagram` as `<task>_env`.

Level-1 envs are flat (the action drives the station); level-2 and level-3 envs are in meta
mode with the scripted primitives (the env action is the weights). max_depth=1 draws the
compound controller as one block, so the station's wiring stays legible; the controller's
inside is its own diagram (<task>_controller). The humanoid's jog (hpc_drake.humanoid) is
drawn the same way: `humanoid_jog_env` and `humanoid_jog_controller`.
"""

from hpc_drake.diagrams import register
from hpc_drake.tasks.spec import TASKS

ENV_MAX_DEPTH = 1


def _env_diagram(task: str):
    from hpc_drake.envs.task_env import HpcTaskEnv

    compound = TASKS[task].is_compound
    env = HpcTaskEnv(task, mode="meta" if compound else "flat", primitives="scripted" if compound else None)
    return env.diagram


for _task in TASKS:
    register(f"{_task}_env", max_depth=ENV_MAX_DEPTH)(lambda task=_task: _env_diagram(task))


def _humanoid_jog(controller_only: bool):
    """The humanoid's jog env in meta mode over the placeholder primitives (the trained ones
    are not needed to draw the wiring), or its controller alone."""
    from hpc_drake.humanoid.env import HumanoidEnv

    env = HumanoidEnv("humanoid_jog", mode="meta", primitives="placeholder")
    return env.controller if controller_only else env.diagram


register("humanoid_jog_env", max_depth=ENV_MAX_DEPTH)(lambda: _humanoid_jog(False))
register("humanoid_jog_controller", max_depth=2)(lambda: _humanoid_jog(True))
