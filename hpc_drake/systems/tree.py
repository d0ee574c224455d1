"""The policy tree: which policy runs each task of a hierarchy, resolved once.

A tree is what build_compound_controller, the envs' meta mode and the demo take. Its nodes
hold numpy callables only (torch modules are adapted once, by blocks.policy_callable), so
the systems never load a checkpoint. How to make a tree (shipped checkpoints, scripted
policies, the `primitives=` forms): hpc_drake.hierarchy, docs/policy_tree.md.

    TaskNode("picking", meta_policy=<obs -> weights> or None (the controller's `weights`
             input), composition="hpc", children=(GaussianLeaf("reaching", <obs -> (mean, std)>),
                                                   GaussianLeaf("grasping", ...)),
             auxiliary=None or AuxiliaryLeaf("picking", <obs -> (mean, std)>))

A node's optional auxiliary is one more Gaussian primitive beside its fixed children, trained
with the node's meta-policy (hpc_drake.rl.composed_sac): it reads the node's own features and
proposes a Gaussian over the node's action dims (all, or the ones named, e.g. only the wrist's
yaw), and the meta-policy's weights then
have one more entry, the auxiliary's, last (children in spec order, then "auxiliary").
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Union

import numpy as np

from hpc_drake.composition import RULES
from hpc_drake.tasks.spec import action_subset_indices, get_task

GaussianPolicy = Callable[[np.ndarray], tuple]  # obs -> pre-tanh (mean, std), numpy float64
WeightsPolicy = Callable[[np.ndarray], np.ndarray]  # obs -> non-negative weights over the children
SCRIPTED, CALLABLE, WEIGHTS_INPUT = "scripted", "callable", "input"  # sources that are not a checkpoint
AUXILIARY = "auxiliary"  # the auxiliary primitive's name: its weight's name, its system's suffix


# eq=False: nodes compare and hash by identity (a policy object need not be hashable), so the
# same tree object is a key for the env's pool of built Diagrams
@dataclass(frozen=True, eq=False)
class _GaussianPolicyLeaf:
    """What both Gaussian leaves are: `policy` maps `task`'s features (spec order) to the
    pre-tanh Gaussian over its actions."""

    task: str
    policy: GaussianPolicy
    source: str = CALLABLE
    detail: str = ""  # e.g. a checkpoint's training steps and evaluation

    def __post_init__(self):
        if not callable(self.policy):
            raise ValueError(f"{type(self).__name__} {self.task!r}: policy must be a callable obs -> (mean, std), "
                             f"got {type(self.policy).__name__}")

    @property
    def features(self) -> tuple[str, ...]:
        return get_task(self.task).features

    @property
    def actions(self) -> tuple[str, ...]:
        return get_task(self.task).action_names


@dataclass(frozen=True, eq=False)
class GaussianLeaf(_GaussianPolicyLeaf):
    """A level-1 skill: `policy` maps the task's features (spec order) to the pre-tanh
    Gaussian over its actions. source: "scripted", "callable" or the checkpoint directory."""

    def __post_init__(self):
        if get_task(self.task).is_compound:
            raise ValueError(f"GaussianLeaf: {self.task!r} is a compound task; it takes a TaskNode")
        super().__post_init__()

    def nodes(self) -> dict:
        return {self.task: self}

    def describe(self) -> str:
        return _describe(self)

    def as_dict(self) -> dict:
        return _as_dict(self)


@dataclass(frozen=True, eq=False)
class AuxiliaryLeaf(_GaussianPolicyLeaf):
    """A compound task's trainable auxiliary primitive (hpc_drake.rl.composed_sac), once trained:
    `policy` maps the compound task's own features (spec order, no siever) to a pre-tanh
    Gaussian over `action_names`, some of the task's actions in its order (empty: all of them),
    as a fixed primitive covers its own. source: "callable" or the meta-policy's checkpoint
    directory, which holds it (hpc_drake.checkpoints)."""

    action_names: tuple[str, ...] = ()

    def __post_init__(self):
        if not get_task(self.task).is_compound:
            raise ValueError(f"AuxiliaryLeaf: {self.task!r} is a level-1 skill; an auxiliary belongs to a compound task")
        object.__setattr__(self, "action_names", tuple(self.action_names) or get_task(self.task).action_names)
        action_subset_indices(self.task, self.action_names, f"AuxiliaryLeaf {self.task!r}: action_names")
        super().__post_init__()

    @property
    def actions(self) -> tuple[str, ...]:
        return self.action_names

    @property
    def action_indices(self) -> list[int]:
        """Which dims of the task's action it covers."""
        return action_subset_indices(self.task, self.action_names)


@dataclass(frozen=True, eq=False)
class TaskNode:
    """A compound task: `meta_policy` weighs `children` (the task spec's, in its order), whose
    Gaussians are composed by `composition` ("hpc", the paper's eq. (2); "mcp"; "binary").
    meta_policy None: the weights come from outside, the controller's `weights` input (only
    the outermost node may have it). source: "scripted", "callable", "input" or the
    checkpoint directory of the meta-policy. auxiliary: an AuxiliaryLeaf or None; with one,
    the weights (the meta-policy's output, or the `weights` input) have one more entry, last."""

    task: str
    children: tuple
    meta_policy: WeightsPolicy | None = None
    composition: str = "hpc"
    source: str = WEIGHTS_INPUT
    detail: str = ""
    auxiliary: AuxiliaryLeaf | None = None

    def __post_init__(self):
        spec = get_task(self.task)
        if not spec.is_compound:
            raise ValueError(f"TaskNode: {self.task!r} is a level-1 skill; it takes a GaussianLeaf")
        if self.composition not in RULES:
            raise ValueError(f"unknown composition rule {self.composition!r}; expected one of {RULES}")
        object.__setattr__(self, "children", tuple(self.children))
        names = tuple(getattr(c, "task", None) for c in self.children)
        if names != spec.children or not all(isinstance(c, (TaskNode, GaussianLeaf)) for c in self.children):
            raise ValueError(f"TaskNode {self.task!r}: children must be the nodes of {list(spec.children)} in "
                             f"that order, got {list(names)}")
        if self.meta_policy is not None and not callable(self.meta_policy):
            raise ValueError(f"TaskNode {self.task!r}: meta_policy must be a callable obs -> weights or None, "
                             f"got {type(self.meta_policy).__name__}")
        if self.auxiliary is not None and (not isinstance(self.auxiliary, AuxiliaryLeaf)
                                           or self.auxiliary.task != self.task):
            raise ValueError(f"TaskNode {self.task!r}: auxiliary must be an AuxiliaryLeaf of {self.task!r} or None, "
                             f"got {self.auxiliary!r}")
        for child in self.children:
            if isinstance(child, TaskNode) and child.meta_policy is None:
                raise ValueError(f"TaskNode {self.task!r}: a weights input is only for the outermost controller, "
                                 f"not a compound child ({child.task!r} has no meta-policy)")

    @property
    def features(self) -> tuple[str, ...]:
        return get_task(self.task).features

    @property
    def weights_input(self) -> bool:
        return self.meta_policy is None

    @property
    def weight_names(self) -> tuple[str, ...]:
        """What the weights weigh, in order: the children, then "auxiliary" if there is one."""
        return get_task(self.task).children + ((AUXILIARY,) if self.auxiliary is not None else ())

    @property
    def num_weights(self) -> int:
        return len(self.weight_names)

    def weights(self, obs) -> np.ndarray:
        """The meta-policy's weights on `obs` (the task's features), normalised to sum 1: e.g.
        the action of the task's env in meta mode. All zeros are the uniform weights."""
        if self.meta_policy is None:
            raise ValueError(f"{self.task!r}: this node takes its weights as an input; it has no meta-policy")
        w = np.asarray(self.meta_policy(np.asarray(obs, dtype=float)), dtype=float)
        total = w.sum()
        return w / total if total != 0 else np.full(w.shape, 1.0 / w.size)

    def with_weights_input(self) -> "TaskNode":
        """This tree with the top meta-policy replaced by the `weights` input (meta mode's env)."""
        return replace(self, meta_policy=None, source=WEIGHTS_INPUT, detail="")

    def nodes(self) -> dict:
        """task -> node for every task of the tree, breadth first (top, its children, ...)."""
        order, queue = {}, [self]
        while queue:
            node = queue.pop(0)
            if node.task not in order:
                order[node.task] = node
                queue += list(getattr(node, "children", ()))
        return order

    def describe(self) -> str:
        return _describe(self)

    def as_dict(self) -> dict:
        return _as_dict(self)


PolicyTree = Union[TaskNode, GaussianLeaf]


def _label(node) -> str:
    if node.source in (SCRIPTED, CALLABLE):
        return node.source
    if node.source == WEIGHTS_INPUT:
        return "weights input"
    return f"checkpoint {node.source}" + (f" ({node.detail})" if node.detail else "")


def _describe(tree) -> str:
    """A Markdown table: task, level, policy kind, source (the demo's policy table); an
    auxiliary is a row "<task>/auxiliary" after the other rows."""
    rows = ["| task | level | policy | source |", "|---|---|---|---|"]
    for node in tree.nodes().values():
        kind = "meta-policy" if isinstance(node, TaskNode) else "primitive"
        rows.append(f"| {node.task} | {get_task(node.task).level} | {kind} | {_label(node)} |")
    for aux in _auxiliaries(tree):
        over = "" if aux.action_names == get_task(aux.task).action_names else f" over {', '.join(aux.action_names)}"
        rows.append(f"| {aux.task}/{AUXILIARY} | 1 | auxiliary primitive{over} | {_label(aux)} |")
    return "\n".join(rows)


def _auxiliaries(tree) -> list:
    return [node.auxiliary for node in tree.nodes().values()
            if isinstance(node, TaskNode) and node.auxiliary is not None]


def _as_dict(tree) -> dict:
    """JSON-ready: task -> {level, kind, source, detail} (an auxiliary: "<task>/auxiliary", with
    the actions it covers)."""
    table = {node.task: {"level": get_task(node.task).level,
                         "kind": "meta_policy" if isinstance(node, TaskNode) else "primitive",
                         "source": str(node.source), "detail": node.detail}
             for node in tree.nodes().values()}
    for aux in _auxiliaries(tree):
        table[f"{aux.task}/{AUXILIARY}"] = {"level": 1, "kind": "auxiliary", "source": str(aux.source),
                                            "detail": aux.detail, "actions": list(aux.action_names)}
    return table


@dataclass(frozen=True)
class CompoundSpec:
    """A compound child in the `primitives=` dict form (hpc_drake.hierarchy.tree_from_sources):
    its primitives, its meta-policy and composition rule (None: the parent's rule)."""

    primitives: object = None
    meta_policy: object = None
    composition: str | None = None
