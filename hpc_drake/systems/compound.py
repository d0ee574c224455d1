"""build_compound_controller: a task's whole policy hierarchy as one (nested) Drake Diagram.

For a compound task T with children c_1..c_P (hpc_drake.tasks.spec):

    observation -> [latch] -> c_i siever -> c_i (PrimitiveSystem, or the child's own nested
    controller Diagram) -> (mean_i, std_i) -> T composer <- weights (T meta-policy, or the
    `weights` input port) -> action_mean, action_std -> T action squash -> action

Inside, each (mean, std) pair travels as one packed port `gaussian` = [mean, std] (the
children's `gaussian` outputs into the composer's `<c_i>_gaussian` inputs, the composer's into
the squash): half the port evaluations per policy step of separate mean and std ports. The
`action_mean` / `action_std` outputs are slices of it.

Only the outermost Diagram latches its inputs once per policy step (PolicyStepLatch, see
blocks.py); nested children are built with policy_period=None and run on the latched signal
with no extra delay. Before its first sample the latch holds neutral_observation(task) (and
uniform weights); after restoring a default context, latch_inputs(diagram, context) latches
the current inputs at once.

The policies come from a policy tree (hpc_drake.systems.tree), resolved once: pass one
(hpc_drake.hierarchy.policy_tree, tree_from_sources), or a task name with `primitives=` /
`meta_policy=` in any of the forms hpc_drake.hierarchy documents, which are resolved into one.
A node without a meta-policy gives the Diagram an input port `weights`.

A node with an auxiliary primitive (TaskNode.auxiliary, trained by hpc_drake.rl.composed_sac)
gets one more PrimitiveSystem, `<T>_auxiliary`, on the node's whole observation (no siever:
it reads the compound task's own features) and over the action dims it names (all of T's
by default; AuxiliaryLeaf.action_names); the composer
has one more input, `auxiliary_gaussian`, and the weights (meta-policy output or `weights`
input) one more entry, last. The composition is the same compose() code: the auxiliary is
one more primitive to it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from hpc_drake.composition import RULES
from hpc_drake.systems.blocks import (
    POLICY_PERIOD,
    ActionSquash,
    GaussianComposer,
    MetaPolicySystem,
    PolicyStepLatch,
    PrimitiveSystem,
    StateSiever,
)
from hpc_drake.systems.tree import AUXILIARY, GaussianLeaf, TaskNode
from hpc_drake.tasks.spec import action_indices, get_task


def build_compound_controller(task, primitives=None, meta_policy=None, composition: str | None = None,
                              deterministic: bool = True, *, policy_period: float | None = POLICY_PERIOD,
                              seed: int = 0, name: str | None = None, squash: bool = True) -> Diagram:
    """The controller Diagram of a policy tree, or of a task's name and its policy sources
    (`primitives=`, `meta_policy=`, `composition=` (default "hpc"): see hpc_drake.hierarchy).
    A tree holds its own sources and rules, so with one the three must not be given.

    Input ports: `observation` (the task's features, spec order) and, when the tree's top
    node has no meta-policy (meta_policy="input"), `weights`. Output ports: `action`
    (tanh-squashed, in [-1, 1]), `action_mean`, `action_std` (the composed pre-tanh
    Gaussian), `weights` (normalised, over the task's children) and, for each compound child
    c, `<c>_weights` (and deeper levels' `<c>_<grandchild>_weights`). policy_period: the
    policy step (s) at which the inputs are latched; None latches nothing (the inputs must
    then change only once per policy step). deterministic=False samples the composed Gaussian
    once per policy step, seeded by `seed`. A level-1 task gives its one primitive (weights =
    [1]). squash=False leaves out the ActionSquash and the `action` port and exports
    `gaussian` ([action_mean, action_std]): a compound child's composed Gaussian is all its
    parent reads (each Python system costs at every plant step, see StateSiever).
    """
    if isinstance(task, (TaskNode, GaussianLeaf)):
        given = {k: v for k, v in (("primitives", primitives), ("meta_policy", meta_policy),
                                   ("composition", composition)) if v is not None}
        if given:
            raise ValueError(f"a policy tree holds its policies and composition rules: do not pass "
                             f"{', '.join(given)} with it")
        tree = task
    else:
        from hpc_drake.hierarchy import tree_from_sources  # resolves the sources: checkpoints live above

        if composition is not None and composition not in RULES:
            raise ValueError(f"unknown composition rule {composition!r}; expected one of {RULES}")
        tree = tree_from_sources(task, primitives, meta_policy, composition or "hpc")
    if policy_period is not None and not policy_period > 0:
        raise ValueError(f"policy_period must be > 0 s or None, got {policy_period!r}")
    return _build(tree, deterministic, policy_period, seed, name, squash)


def _build(tree, deterministic, policy_period, seed, name, squash) -> Diagram:
    spec = get_task(tree.task)
    builder = DiagramBuilder()
    wiring = _Wiring(builder)
    weights_input = isinstance(tree, TaskNode) and tree.weights_input
    obs_port, weights_port = _observation_entry(builder, spec, policy_period, weights_input,
                                                tree.num_weights if weights_input else 0)
    if isinstance(tree, TaskNode):
        mean, std, gaussian, weights, child_weights = _add_compound(wiring, spec, obs_port, weights_port, tree)
    else:
        mean, std, gaussian, weights, child_weights = _add_level_one(wiring, spec, obs_port, tree)
    if squash:
        action_squash = builder.AddNamedSystem(
            f"{spec.name}_action_squash",
            ActionSquash(spec.action_dim, deterministic, seed, policy_period or POLICY_PERIOD, packed_input=True),
        )
        builder.Connect(gaussian, action_squash.GetInputPort("gaussian"))
        builder.ExportOutput(action_squash.GetOutputPort("action"), "action")
    else:  # a compound child: its parent's composer reads the packed Gaussian
        builder.ExportOutput(gaussian, "gaussian")
    builder.ExportOutput(mean, "action_mean")
    builder.ExportOutput(std, "action_std")
    builder.ExportOutput(weights, "weights")
    for port_name, port in child_weights.items():
        builder.ExportOutput(port, port_name)
    diagram = builder.Build()
    diagram.set_name(name or f"{spec.name}_controller")
    return diagram


def neutral_observation(task: str) -> np.ndarray:
    """A well-formed placeholder observation (zeros, identity orientations): what the latch
    holds before its first sample, so outputs read then are finite."""
    spec = get_task(task)
    obs = np.zeros(spec.observation_dim)
    for name, sl in spec.feature_slices.items():
        if name.endswith("orientation"):
            obs[sl] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    return obs


def _observation_entry(builder, spec, policy_period, weights_input, num_weights: int = 0):
    """-> (observation source, weights source or None) for the inner systems: the latches'
    output ports, or without a latch the names of the diagram inputs (exported on first use).
    """
    if policy_period is None:
        return ("observation", "weights" if weights_input else None)
    latch = builder.AddNamedSystem(f"{spec.name}_observation_latch", PolicyStepLatch(
        spec.observation_dim, policy_period, "observation", neutral_observation(spec.name)))
    builder.ExportInput(latch.GetInputPort("observation"), "observation")
    weights = None
    if weights_input:
        num = num_weights
        w_latch = builder.AddNamedSystem(f"{spec.name}_weights_latch",
                                         PolicyStepLatch(num, policy_period, "weights", np.full(num, 1.0 / num)))
        builder.ExportInput(w_latch.GetInputPort("weights"), "weights")
        weights = w_latch.GetOutputPort("latched_weights")
    return latch.GetOutputPort("latched_observation"), weights


class _Wiring:
    """A DiagramBuilder plus the names of the diagram inputs exported so far, so that one
    exported input (e.g. an unlatched `observation`) can fan out to several systems."""

    def __init__(self, builder: DiagramBuilder):
        self.builder, self.exported = builder, set()

    def connect(self, source, destination) -> None:
        """Connect an output port, or the named diagram input, to `destination`."""
        if not isinstance(source, str):
            self.builder.Connect(source, destination)
        elif source in self.exported:
            self.builder.ConnectInput(source, destination)
        else:
            self.builder.ExportInput(destination, source)
            self.exported.add(source)


def _add_level_one(wiring, spec, obs_port, leaf: GaussianLeaf):
    builder = wiring.builder
    primitive = builder.AddSystem(PrimitiveSystem(leaf.policy, spec.observation_dim, spec.action_dim,
                                                  f"{spec.name}_primitive"))
    wiring.connect(obs_port, primitive.GetInputPort("observation"))
    one = builder.AddNamedSystem(f"{spec.name}_weights", ConstantVectorSource(np.ones(1)))
    return (primitive.GetOutputPort("action_mean"), primitive.GetOutputPort("action_std"),
            primitive.GetOutputPort("gaussian"), one.get_output_port(), {})


def _add_compound(wiring, spec, obs_port, weights_port, node: TaskNode):
    builder = wiring.builder
    children = {}
    for child in node.children:
        child_spec = get_task(child.task)
        if isinstance(child, TaskNode):
            children[child.task] = _build(child, True, None, 0, f"{child.task}_controller", False)
        else:
            children[child.task] = PrimitiveSystem(child.policy, child_spec.observation_dim, child_spec.action_dim,
                                                   f"{child.task}_primitive")
    indices = [action_indices(child, spec.name) for child in spec.children]
    if node.auxiliary is not None:  # one more primitive, over the dims it names, last
        indices.append(node.auxiliary.action_indices)
    composer = builder.AddSystem(GaussianComposer(
        indices, spec.action_dim, node.composition,
        primitive_names=node.weight_names, name=f"{spec.name}_composer", packed_inputs=True))
    child_weights = {}
    for child in spec.children:
        siever = builder.AddNamedSystem(f"{child}_siever", StateSiever(spec.features, get_task(child).features))
        wiring.connect(obs_port, siever.GetInputPort("observation"))
        system = builder.AddSystem(children[child])
        builder.Connect(siever.GetOutputPort("sieved_observation"), system.GetInputPort("observation"))
        # one packed [mean, std] port per child: half the port evaluations of mean and std apart
        builder.Connect(system.GetOutputPort("gaussian"), composer.GetInputPort(f"{child}_gaussian"))
        if get_task(child).is_compound:
            for i in range(system.num_output_ports()):
                port = system.get_output_port(i)
                if port.get_name() == "weights":
                    child_weights[f"{child}_weights"] = port
                elif port.get_name().endswith("_weights"):
                    child_weights[f"{child}_{port.get_name()}"] = port
    if node.auxiliary is not None:
        auxiliary = builder.AddSystem(PrimitiveSystem(node.auxiliary.policy, spec.observation_dim,
                                                      len(node.auxiliary.action_names),
                                                      f"{spec.name}_{AUXILIARY}"))
        wiring.connect(obs_port, auxiliary.GetInputPort("observation"))
        builder.Connect(auxiliary.GetOutputPort("gaussian"), composer.GetInputPort(f"{AUXILIARY}_gaussian"))
    num = node.num_weights
    if node.weights_input:  # check and normalise the given weights
        weights_in = builder.AddSystem(MetaPolicySystem(_identity, num, num,
                                                        f"{spec.name}_weights_input", input_name="weights"))
        wiring.connect(weights_port, weights_in.GetInputPort("weights"))
        builder.Connect(weights_in.GetOutputPort("weights"), composer.GetInputPort("weights"))
        weights_out = weights_in.GetOutputPort("weights")
    else:
        meta_system = builder.AddSystem(MetaPolicySystem(node.meta_policy, spec.observation_dim, num,
                                                         f"{spec.name}_meta_policy"))
        wiring.connect(obs_port, meta_system.GetInputPort("observation"))
        builder.Connect(meta_system.GetOutputPort("weights"), composer.GetInputPort("weights"))
        weights_out = meta_system.GetOutputPort("weights")
    return (composer.GetOutputPort("action_mean"), composer.GetOutputPort("action_std"),
            composer.GetOutputPort("gaussian"), weights_out, child_weights)


def _identity(weights):
    return weights


def controller_diagrams() -> dict:
    """name -> zero-argument builder of a scripted controller Diagram, for diagram rendering;
    `picking_yawed_auxiliary_controller` is the wiring of a compound with an auxiliary primitive."""
    diagrams = {
        f"{task}_controller": (lambda task=task: build_compound_controller(task, primitives="scripted"))
        for task in ("picking", "placing", "pick_and_place", "pick_and_place_level1")
    }
    diagrams["picking_yawed_auxiliary_controller"] = _auxiliary_controller
    return diagrams


def _auxiliary_controller() -> Diagram:
    """picking_yawed's controller with an auxiliary primitive, for its drawing: the scripted
    reaching and grasping, the scripted switch's weights with 0.1 of them moved to an untrained
    auxiliary (mean 0, std 1). A trained one comes from a composed_sac checkpoint
    (hpc_drake.hierarchy.policy_tree / tree_from_sources); the wiring is the same."""
    from hpc_drake.hierarchy import tree_from_sources
    from hpc_drake.systems.tree import AuxiliaryLeaf

    task = "picking_yawed"
    base = tree_from_sources(task, "scripted")
    switch = base.meta_policy
    dim = get_task(task).action_dim

    def weights(obs):
        return np.concatenate([0.9 * switch(obs), [0.1]])

    def untrained(obs):
        return np.zeros(dim), np.ones(dim)

    tree = replace(base, meta_policy=weights, source="callable",
                   auxiliary=AuxiliaryLeaf(task, untrained))
    return build_compound_controller(tree)
