"""The Drake systems of the HPC hierarchy and the builder of a task's compound controller.

`build_compound_controller(tree)` (or `(task, primitives=..., meta_policy=...)`) is the public
entry point; see hpc_drake/systems/compound.py. The policy tree it takes: hpc_drake/systems/tree.py,
made by hpc_drake.hierarchy.
"""

from hpc_drake.systems.blocks import (  # noqa: F401
    POLICY_PERIOD,
    ActionSquash,
    GaussianComposer,
    MetaPolicySystem,
    PolicyStepLatch,
    PrimitiveSystem,
    StateSiever,
    latch_inputs,
)
from hpc_drake.systems.compound import build_compound_controller, controller_diagrams  # noqa: F401
from hpc_drake.systems.scripted import (  # noqa: F401
    ScriptedGrasping,
    ScriptedPickAndPlaceLevel1Meta,
    ScriptedPickAndPlaceMeta,
    ScriptedPickingMeta,
    ScriptedPlacingMeta,
    ScriptedReaching,
    ScriptedReleasing,
    scripted_meta_policy,
    scripted_primitive,
)
from hpc_drake.systems.tree import AuxiliaryLeaf, CompoundSpec, GaussianLeaf, PolicyTree, TaskNode  # noqa: F401

__all__ = [
    "POLICY_PERIOD", "ActionSquash", "GaussianComposer", "MetaPolicySystem", "PolicyStepLatch",
    "PrimitiveSystem", "StateSiever", "latch_inputs", "CompoundSpec", "GaussianLeaf", "PolicyTree", "TaskNode",
    "build_compound_controller", "controller_diagrams",
    "ScriptedReaching", "ScriptedGrasping", "ScriptedReleasing", "ScriptedPickingMeta",
    "ScriptedPlacingMeta", "ScriptedPickAndPlaceMeta", "ScriptedPickAndPlaceLevel1Meta",
    "scripted_primitive", "scripted_meta_policy",
]
