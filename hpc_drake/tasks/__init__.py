"""Tasks: the hierarchy spec, features (Appendix B), and the six tasks' reset, reward, success."""

from hpc_drake.tasks.spec import (  # noqa: F401
    ACTION_NAMES,
    FEATURE_SIZES,
    TASKS,
    TaskSpec,
    action_indices,
    feature_slices,
    get_task,
)
