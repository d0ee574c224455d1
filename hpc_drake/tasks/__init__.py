"""Tasks: the hierarchy spec, features (Appendix B), and the tasks' reset, reward, success."""

from hpc_drake.tasks.spec import (  # noqa: F401
    ACTION_NAMES,
    FEATURE_SIZES,
    TASKS,
    TaskSpec,
    action_indices,
    feature_slices,
    get_task,
)


def make_task(name: str, **kwargs):
    """A fresh Task object (reset, reward, success) for the task called `name`."""
    from hpc_drake.tasks.grasping import GraspingTask
    from hpc_drake.tasks.pick_and_place import PickAndPlaceLevel1Task, PickAndPlaceTask
    from hpc_drake.tasks.picking import PickingTask
    from hpc_drake.tasks.picking_yawed import PickingYawedTask
    from hpc_drake.tasks.placing import PlacingTask
    from hpc_drake.tasks.placing_bin import PlacingBinTask
    from hpc_drake.tasks.placing_without_releasing import PlacingWithoutReleasingTask
    from hpc_drake.tasks.placing_yawed import PlacingYawedTask
    from hpc_drake.tasks.reaching import ReachingTask
    from hpc_drake.tasks.releasing import ReleasingTask

    classes = {"reaching": ReachingTask, "grasping": GraspingTask, "releasing": ReleasingTask,
               "picking": PickingTask, "placing": PlacingTask, "pick_and_place": PickAndPlaceTask,
               "pick_and_place_level1": PickAndPlaceLevel1Task, "picking_yawed": PickingYawedTask,
               "placing_yawed": PlacingYawedTask, "placing_bin": PlacingBinTask,
               "placing_without_releasing": PlacingWithoutReleasingTask}
    get_task(name)  # a clear error for an unknown name
    return classes[name](**kwargs)
