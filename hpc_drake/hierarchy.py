"""Which policy runs each task of a hierarchy: its sources resolved once into a policy tree.

The tree (hpc_drake.systems.tree: a TaskNode per compound task, a GaussianLeaf per level-1
skill, numpy callables inside) is what build_compound_controller, the envs' meta mode and the
demo take. Two constructors make it; docs/policy_tree.md shows them in use.

    tree = policy_tree("pick_and_place", "auto")      # shipped where present, else scripted
    env = gymnasium.make("hpc_drake/PickAndPlace-v0", mode="meta", primitives=tree)
    action = tree.weights(obs)                         # the level-3 weights = the env's action
    controller = build_compound_controller(tree)
    print(tree.describe())

policy_tree(task, mode="auto", composition="hpc", checkpoint_root=None), per task in mode
- "auto": its shipped checkpoint (<checkpoint_root or training/checkpoints>/<task>/) if
  policy.json is there, else its scripted policy (hpc_drake.systems.scripted);
- "scripted": the scripted policy everywhere;
- "shipped": the checkpoint everywhere; a missing one raises CheckpointError naming it.
A checkpoint that is there but does not load (corrupt, another task's) raises CheckpointError
in every mode but "scripted": a broken shipped policy is never silently replaced.

tree_from_sources(task, primitives=None, meta_policy=None, composition="hpc"): the
`primitives=` / `meta_policy=` keywords of build_compound_controller(task, ...) and of the
envs (meta mode, where the top's meta_policy is the env's action, "input"). A source is
- None: the shipped checkpoint; a missing one raises CheckpointError naming the path;
- "scripted": the scripted policy; primitives="scripted" with meta_policy=None is the fully
  scripted hierarchy, at every level;
- a checkpoint directory (str or os.PathLike), a torch GaussianActor / WeightActor (or
  another module giving (mean, log_std) / weights), or a numpy callable obs -> (mean, std) /
  obs -> weights;
- meta_policy="input": no meta-policy; the controller has a `weights` input instead.
A meta-policy checkpoint that carries an auxiliary primitive (hpc_drake.rl.composed_sac)
gives its node that auxiliary (TaskNode.auxiliary) in every form that loads it; with
meta_policy="input" there is none, unless a tree that has one is given (its
with_weights_input() keeps it: the `weights` input then has P + 1 entries).
`primitives` is one source for every child or a dict child -> source. A compound child's
value may also be a dict (its primitives; its meta-policy shipped), a CompoundSpec
(primitives, meta_policy, composition), "scripted", None, or a meta-policy source (its
primitives then shipped). A tree (or a child's node in the dict) is used as it is.

Each checkpoint is loaded and checked (task, feature and action names) once per process
while its files are unchanged (load_checkpoint_policy), and its torch module turned into
the numpy callable by the one adapter, hpc_drake.systems.blocks.policy_callable.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from pathlib import Path

from hpc_drake.checkpoints import (
    AUXILIARY_FILE,
    AUXILIARY_NAME,
    METADATA_FILE,
    WEIGHTS_FILE,
    CheckpointError,
    default_checkpoint_dir,
    load_auxiliary,
    load_policy,
)
from hpc_drake.composition import RULES
from hpc_drake.systems.blocks import GAUSSIAN, WEIGHTS, policy_callable
from hpc_drake.systems.scripted import scripted_meta_policy, scripted_primitive
from hpc_drake.systems.tree import (  # noqa: F401  (the tree's types, for users of this module)
    CALLABLE,
    AuxiliaryLeaf,
    SCRIPTED,
    WEIGHTS_INPUT,
    CompoundSpec,
    GaussianLeaf,
    PolicyTree,
    TaskNode,
)
from hpc_drake.tasks.spec import TaskSpec, action_subset_indices, get_task

MODES = ("auto", "scripted", "shipped")
_CACHE_SIZE = 64  # loaded checkpoints kept (a training run writes a new one per evaluation)
_LOADED: OrderedDict = OrderedDict()


def load_checkpoint_policy(directory, task: str):
    """-> (numpy callable, metadata) of `task`'s checkpoint in `directory` (a primitive for a
    level-1 task, a meta-policy for a compound one), checked against the task's feature and
    action names. Loaded once while the checkpoint's files are unchanged. A meta-policy with
    an auxiliary primitive weighs the children and then "auxiliary"; its auxiliary:
    load_checkpoint_auxiliary."""
    return _load(directory, task)[:2]


def load_checkpoint_auxiliary(directory, task: str):
    """-> (the numpy callable obs -> (mean, std), its action names) of the auxiliary primitive
    that `task`'s meta-policy checkpoint in `directory` carries, or None (cached with
    load_checkpoint_policy)."""
    return _load(directory, task)[2]


def _load(directory, task: str):
    spec = get_task(task)
    directory = Path(directory).resolve()
    key = (str(directory), task, _files_state(directory))
    if key in _LOADED:
        _LOADED.move_to_end(key)
        return _LOADED[key]
    compound = spec.is_compound
    module, metadata = load_policy(directory, kind="meta_policy" if compound else "primitive", task=task,
                                   feature_names=spec.features, action_names=None if compound else spec.action_names)
    auxiliary = None
    if compound:
        names = list(spec.children) + ([AUXILIARY_NAME] if "auxiliary" in metadata else [])
        if metadata["action_names"] != names:
            raise CheckpointError(f"{directory / METADATA_FILE}: field 'action_names' is {metadata['action_names']!r}, "
                                  f"expected {names!r}")
        aux_module = load_auxiliary(directory, metadata)
        if aux_module is not None:
            names = metadata["auxiliary"]["action_names"]
            try:  # some of the task's actions, in its order (an auxiliary may cover a few dims)
                action_subset_indices(task, names if isinstance(names, list) else [names])
            except ValueError as error:
                raise CheckpointError(f"{directory / METADATA_FILE}: field 'auxiliary.action_names': {error}") from None
            auxiliary = (policy_callable(aux_module, GAUSSIAN, spec.observation_dim, len(names)), tuple(names))
    kind, out_dim = (WEIGHTS, len(metadata["action_names"])) if compound else (GAUSSIAN, spec.action_dim)
    _LOADED[key] = (policy_callable(module, kind, spec.observation_dim, out_dim), metadata, auxiliary)
    while len(_LOADED) > _CACHE_SIZE:
        _LOADED.popitem(last=False)
    return _LOADED[key]


def _files_state(directory: Path) -> tuple:
    state = []
    for name in (METADATA_FILE, WEIGHTS_FILE, AUXILIARY_FILE):
        try:
            stat = (directory / name).stat()
        except OSError:
            if name == AUXILIARY_FILE:  # there only with an auxiliary
                continue
            return ()  # missing: load_policy names it
        state.append((stat.st_mtime_ns, stat.st_size, stat.st_ino))
    return tuple(state)


def _detail(metadata: dict) -> str:
    text = f"{metadata['training_steps']} steps"
    evaluation = metadata.get("evaluation") or {}
    if isinstance(evaluation, dict) and evaluation.get("success_rate") is not None:
        text += f", success {float(evaluation['success_rate']):.2f}"
    return text


# ---- policy_tree: a mode per hierarchy -----------------------------------------------------------
def policy_tree(task: str = "pick_and_place", mode: str = "auto", composition: str = "hpc",
                checkpoint_root=None) -> PolicyTree:
    """The tree of `task`'s hierarchy in `mode` (see the module doc); every compound node
    composes by `composition`. checkpoint_root: where the checkpoints are (<root>/<task>/);
    None for training/checkpoints (hpc_drake.checkpoints.default_checkpoint_dir)."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if composition not in RULES:
        raise ValueError(f"unknown composition rule {composition!r}; expected one of {RULES}")
    locate = default_checkpoint_dir if checkpoint_root is None else (lambda t: Path(checkpoint_root) / t)
    built: dict[str, PolicyTree] = {}

    def build(name: str) -> PolicyTree:
        if name in built:  # a skill under two parents is one node (its checkpoint loaded once)
            return built[name]
        spec = get_task(name)
        directory = locate(name)
        present = (directory / METADATA_FILE).is_file()
        auxiliary = None
        if mode == "scripted" or (mode == "auto" and not present):
            policy, source, detail = _scripted(spec), SCRIPTED, ""
        elif not present:
            raise CheckpointError(f"no shipped checkpoint for {name!r}: {directory / METADATA_FILE} does not exist; "
                                  f"train it (hpc-drake train) or use mode 'auto' or 'scripted'")
        else:
            policy, metadata = load_checkpoint_policy(directory, name)
            source, detail = str(directory), _detail(metadata)
            auxiliary = _auxiliary(directory, name, source, detail)
        if spec.is_compound:
            built[name] = TaskNode(name, tuple(build(child) for child in spec.children), policy, composition,
                                   source, detail, auxiliary)
        else:
            built[name] = GaussianLeaf(name, policy, source, detail)
        return built[name]

    return build(task)


def _scripted(spec: TaskSpec):
    return scripted_meta_policy(spec.name) if spec.is_compound else scripted_primitive(spec.name)


# ---- tree_from_sources: the primitives= / meta_policy= keywords ---------------------------------------
def tree_from_sources(task: str, primitives=None, meta_policy=None, composition: str = "hpc") -> PolicyTree:
    """The tree the `primitives=` / `meta_policy=` forms describe (see the module doc)."""
    if isinstance(primitives, (TaskNode, GaussianLeaf)):
        return _given_tree(task, primitives, meta_policy)
    if composition not in RULES:
        raise ValueError(f"unknown composition rule {composition!r}; expected one of {RULES}")
    spec = get_task(task)
    if not spec.is_compound:
        if meta_policy is not None:
            raise ValueError(f"{task!r} is a level-1 skill: it has no meta-policy (got meta_policy={meta_policy!r})")
        return _leaf(task, primitives.get(task) if isinstance(primitives, dict) else primitives)
    sources = _child_sources(spec, primitives)
    auxiliary = None
    if _is(meta_policy, WEIGHTS_INPUT):
        meta, source, detail = None, WEIGHTS_INPUT, ""
    else:  # before the children, so a missing top checkpoint is the first error
        meta, source, detail = _meta(task, meta_policy, scripted_default=_is(primitives, SCRIPTED))
        if source not in (SCRIPTED, CALLABLE):  # a checkpoint: the auxiliary it may carry
            auxiliary = _auxiliary(source, task, source, detail)
    children = []
    for child in spec.children:
        if isinstance(sources[child], (TaskNode, GaussianLeaf)):
            children.append(_given_tree(child, sources[child], None))
        elif get_task(child).is_compound:
            cs = _compound_child_spec(sources[child], composition)
            children.append(tree_from_sources(child, cs.primitives, cs.meta_policy, cs.composition))
        else:
            children.append(_leaf(child, sources[child]))
    return TaskNode(task, tuple(children), meta, composition, source, detail, auxiliary)


def _auxiliary(directory, task: str, source: str, detail: str):
    """The AuxiliaryLeaf of the meta-policy checkpointed in `directory`, or None."""
    if not get_task(task).is_compound:
        return None
    loaded = load_checkpoint_auxiliary(directory, task)
    return None if loaded is None else AuxiliaryLeaf(task, loaded[0], source, detail, action_names=loaded[1])


def _given_tree(task: str, tree: PolicyTree, meta_policy) -> PolicyTree:
    if tree.task != task:
        raise ValueError(f"the policy tree is of {tree.task!r}, not of {task!r}")
    if _is(meta_policy, WEIGHTS_INPUT) and isinstance(tree, TaskNode):
        return tree.with_weights_input()
    if meta_policy is not None:
        raise ValueError(f"a policy tree holds its meta-policies: pass meta_policy=None, not {meta_policy!r}")
    return tree


def _is(source, word: str) -> bool:
    return isinstance(source, str) and source == word


def _is_path(source) -> bool:
    return isinstance(source, (str, os.PathLike)) and not _is(source, SCRIPTED) and not _is(source, WEIGHTS_INPUT)


def _shipped_dir(task: str, what: str) -> Path:
    directory = default_checkpoint_dir(task)
    if not (directory / METADATA_FILE).is_file():
        raise CheckpointError(
            f"no shipped checkpoint for the {what} of {task!r}: {directory / METADATA_FILE} does not exist. "
            f"Train it (hpc-drake train) or pass primitives='scripted' to use the predefined policies."
        )
    return directory


def _leaf(task: str, source) -> GaussianLeaf:
    if source is None:
        source = _shipped_dir(task, "primitive")
    if _is(source, SCRIPTED):
        return GaussianLeaf(task, scripted_primitive(task), SCRIPTED)
    if _is_path(source):
        policy, metadata = load_checkpoint_policy(source, task)
        return GaussianLeaf(task, policy, str(source), _detail(metadata))
    if callable(source):  # a torch module or a numpy callable
        spec = get_task(task)
        return GaussianLeaf(task, policy_callable(source, GAUSSIAN, spec.observation_dim, spec.action_dim), CALLABLE)
    raise ValueError(f"primitive source for {task!r} must be None, 'scripted', a checkpoint directory, "
                     f"a torch module or a callable; got {source!r}")


def _meta(task: str, source, scripted_default: bool):
    """-> (callable, source label, detail) of `task`'s meta-policy."""
    if source is None:
        if scripted_default:
            return scripted_meta_policy(task), SCRIPTED, ""
        source = _shipped_dir(task, "meta-policy")
    if _is(source, SCRIPTED):
        return scripted_meta_policy(task), SCRIPTED, ""
    if _is_path(source):
        policy, metadata = load_checkpoint_policy(source, task)
        return policy, str(source), _detail(metadata)
    if callable(source):
        spec = get_task(task)
        return policy_callable(source, WEIGHTS, spec.observation_dim, len(spec.children)), CALLABLE, ""
    raise ValueError(f"meta_policy for {task!r} must be None, 'scripted', 'input', a checkpoint directory, "
                     f"a torch module or a callable; got {source!r}")


def _child_sources(spec: TaskSpec, primitives) -> dict:
    """child name -> its source; one source that is not a dict applies to every child."""
    if primitives is None or _is(primitives, SCRIPTED):
        return {child: primitives for child in spec.children}
    if isinstance(primitives, dict):
        unknown = set(primitives) - set(spec.children)
        if unknown:
            raise ValueError(f"primitives for {spec.name!r} name unknown children {sorted(unknown)}; "
                             f"its children are {list(spec.children)}")
        return {child: primitives.get(child) for child in spec.children}
    raise ValueError(f"primitives for {spec.name!r} must be None, 'scripted', a dict child -> source or a "
                     f"policy tree, got {primitives!r}")


def _compound_child_spec(source, composition: str) -> CompoundSpec:
    if isinstance(source, CompoundSpec):
        if _is(source.meta_policy, WEIGHTS_INPUT):
            raise ValueError("meta_policy='input' is only for the outermost controller, not a compound child")
        return CompoundSpec(source.primitives, source.meta_policy, source.composition or composition)
    if _is(source, WEIGHTS_INPUT):
        raise ValueError("meta_policy='input' is only for the outermost controller, not a compound child")
    if source is None or _is(source, SCRIPTED) or isinstance(source, dict):
        return CompoundSpec(source, None, composition)
    return CompoundSpec(None, source, composition)  # a meta-policy source for the child
