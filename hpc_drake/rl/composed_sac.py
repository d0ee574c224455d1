"""Composed-policy SAC: a compound task's weights and a trainable auxiliary primitive, trained
together through the composition (the paper's future work: "a newly trainable auxiliary
primitive" for what the fixed primitives miss).

The policy IS the composition. For a compound task with fixed level-1 primitives 1..P:

    (mu_i, s_i) = primitive_i(sieve_i(s))              frozen: loaded checkpoints, no gradient
    (mu_a, s_a) = auxiliary(s)                         trainable GaussianActor, over auxiliary_actions
    w           = WeightActor(s)                       trainable, softmax over P + 1
    (mu, sigma) = compose([mu_1..mu_P, mu_a], [s_1..s_P, s_a], w)     eq. (2), the torch path
    a           = tanh(mu + sigma * eps)               reparameterised, eps ~ N(0, I)

and everything else is SAC (rl/sac.py, reused as it is): twin Q(s, a) over the task's own
action, target critics, the temperature, log pi(a|s) with the tanh correction (the entropy
is the composed policy's). The actor loss -(Q(s, a(s)) - alpha log pi) is differentiated
through a, i.e. through compose(), into the weights AND the auxiliary's mean and std: that is
"the gradient of the SAC objective through the composition". The fixed primitives' parameters
require no gradient and are not in the optimiser, so they stay as loaded (tested).

Why a critic over actions, not meta-SAC's Q(s, w). Meta-SAC (rl/meta_sac.py) trains a
deterministic w with Q(s, w) and lets the env compose and sample: nothing there differentiates
through compose, and an auxiliary's parameters would get no gradient at all (Q(s, w) does not
see them). The alternative, a critic over the composed Gaussian's parameters Q(s, mu, sigma)
with the env sampling, would differentiate through compose too, but it learns the value of a
distribution from single samples of it (noisier), and its input (2 x 7 numbers) changes
meaning whenever the auxiliary does. Q(s, a) is plain SAC's, on the action actually executed:
the env runs in flat mode, the agent sends the sampled composed action, and the replay buffer
stores exactly that action, so collection and the stored data are exact. "HPC alone" in
comparisons stays meta-SAC, unchanged; `auxiliary = false` gives this same learner over the
fixed primitives only, so an ablation can separate "an auxiliary" from "a critic over actions".

Starting from the primitives' behaviour: the auxiliary's output layer starts at zero weights,
so its mean is 0 everywhere and its std auxiliary_init_std (1.0: a precision of w / 1 against
the trained primitives' w / s_i^2 with s_i ~ 0.1-0.5, i.e. 4-100 times less), and the weight
actor's auxiliary logit starts with the bias that gives it auxiliary_init_weight (0.05) of the
weights when the other logits are 0. The composed Gaussian then starts within a few percent
of the fixed primitives' composition; the gradient raises the auxiliary's weight or precision
where it pays.

Or starting as a sibling (auxiliary_init_from = a child, e.g. "reaching"): the auxiliary is a
trainable copy of that primitive on its dims, computing exactly what the frozen one does
(tested), so that weight moving to it changes nothing at first. The zero start's mean 0 is a
hand held still on every dim it covers: wherever the weights went to it the arm stopped
(picking_yawed, placing_bin), and what the auxiliary had to learn was the whole motion. A copy
has to learn only where it should differ from its source.

Warm-up: as meta-SAC's, weights drawn from Dirichlet(c) over the fixed primitives (the
auxiliary's weight 0) and held for warmup_hold_steps steps, the action sampled from their
composed Gaussian each step (numpy RNG: the trainer's, so a resumed run draws the same). A
uniform random 7-D action, flat SAC's warm-up, never grasps from picking's starts.

Deployment: export() writes the weight actor as a meta_policy checkpoint over the children
and "auxiliary", carrying the auxiliary (hpc_drake.checkpoints); hpc_drake.hierarchy puts it on
the task's TaskNode and build_compound_controller adds it as one more PrimitiveSystem, so the
controller Diagram's deterministic action is this actor's tanh(mu) (tested to 1e-6).

Scope: the fixed children are level-1 skills, loaded from checkpoints or scripted (`primitives =
{child = "scripted"}`: hpc_drake.systems.scripted's policy, batched numpy, as a frozen module without
parameters); a compound child (level 3) is not supported here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from hpc_drake.checkpoints import AUXILIARY_NAME, default_checkpoint_dir, load_policy, save_policy
from hpc_drake.composition import RULES, compose
from hpc_drake.rl.networks import GaussianActor, WeightActor
from hpc_drake.rl.sac import SAC, SACConfig
from hpc_drake.systems.scripted import scripted_primitive
from hpc_drake.systems.tree import SCRIPTED
from hpc_drake.tasks.spec import action_indices, action_subset_indices, feature_indices, get_task

# Each weight the actor trains through is at least this (a uniform mixture of this size each):
# eq. (2)'s gradient with respect to a weight grows as 1 / the weights covering a dim, and a
# saturated softmax (weights of 1e-42 seen on placing_bin) overflows float32 there, inf x 0 = NaN.
# At 1e-9 the gradients stay finite and eq. (2) runs its direct path; the exported weights are
# the softmax itself, which differs from these by less than 1e-8.
TRAINING_WEIGHT_FLOOR = 1e-9


@dataclass
class ComposedSACConfig(SACConfig):
    """SAC's fields (hidden_sizes: the weight actor's and the critics'), plus:"""

    auxiliary: bool = True  # False: the same learner over the fixed primitives only (the ablation)
    # child -> its checkpoint directory or "scripted"; a child not named: training/checkpoints/<child>
    primitives: dict[str, str] = field(default_factory=dict)
    composition: str = "hpc"
    auxiliary_hidden_sizes: list[int] | None = None  # None: hidden_sizes
    auxiliary_init_weight: float = 0.05  # the auxiliary's initial share of the weights
    auxiliary_init_std: float = 1.0  # the auxiliary's initial pre-tanh std, every dim
    # the action dims the auxiliary covers (the task's names, in its order); None: all of them
    auxiliary_actions: list[str] | None = None
    dirichlet_concentration: float = 1.0  # c of the warm-up weights' Dirichlet (as meta-SAC's)
    # a child whose network the auxiliary starts as (its actions must hold auxiliary_actions):
    # a trainable copy of that primitive instead of the zero-output start (module doc)
    auxiliary_init_from: str | None = None

    def __post_init__(self):
        super().__post_init__()
        if self.composition not in RULES:
            raise ValueError(f"composition must be one of {list(RULES)}, got {self.composition!r}")
        if self.auxiliary_hidden_sizes is not None and not (
                self.auxiliary_hidden_sizes and all(h > 0 for h in self.auxiliary_hidden_sizes)):
            raise ValueError(f"auxiliary_hidden_sizes must be positive widths, got {self.auxiliary_hidden_sizes!r}")
        if not 0.0 < self.auxiliary_init_weight < 1.0:
            raise ValueError(f"auxiliary_init_weight must be in (0, 1), got {self.auxiliary_init_weight!r}")
        if not (math.exp(-5.0) <= self.auxiliary_init_std <= math.exp(2.0)):
            raise ValueError(f"auxiliary_init_std must be in [exp(-5), exp(2)] (the actors' log-std range), "
                             f"got {self.auxiliary_init_std!r}")
        if self.dirichlet_concentration <= 0:
            raise ValueError(f"dirichlet_concentration must be > 0, got {self.dirichlet_concentration!r}")
        for name, directory in self.primitives.items():
            if not isinstance(directory, str):
                raise ValueError(f"primitives: {name!r} must be a checkpoint directory or {SCRIPTED!r} (a string), "
                                 f"got {directory!r}")

    def checkpoint_dir(self, child: str):
        return self.primitives[child] if child in self.primitives else default_checkpoint_dir(child)


def check_composed_task(task: str, config: ComposedSACConfig) -> None:
    """ValueError (one line) when `task` cannot be learnt by this learner with `config`."""
    spec = get_task(task)
    if not spec.is_compound:
        raise ValueError(f"{task!r} is a level-1 skill: hpc_aux composes a compound task's primitives")
    compound = [c for c in spec.children if get_task(c).is_compound]
    if compound:
        raise ValueError(f"{task!r} has compound children {compound}: hpc_aux composes level-1 primitives only")
    stray = sorted(set(config.primitives) - set(spec.children))
    if stray:
        raise ValueError(f"primitives names {stray}, which are not children of {task!r} {list(spec.children)}")
    if config.auxiliary_init_from is not None and config.primitives.get(config.auxiliary_init_from) == SCRIPTED:
        raise ValueError(f"auxiliary_init_from = {config.auxiliary_init_from!r} is scripted: there is no network to copy")
    if config.auxiliary_actions is not None:
        action_subset_indices(task, config.auxiliary_actions, "auxiliary_actions")
    source = config.auxiliary_init_from
    if source is not None:
        if not config.auxiliary:
            raise ValueError(f"auxiliary_init_from = {source!r} needs auxiliary = true")
        if source not in spec.children:
            raise ValueError(f"auxiliary_init_from names {source!r}, not a child of {task!r} {list(spec.children)}")
        wanted = spec.action_names if config.auxiliary_actions is None else config.auxiliary_actions
        missing = [a for a in wanted if a not in get_task(source).action_names]
        if missing:
            raise ValueError(f"auxiliary_init_from = {source!r} has no actions {missing}: the auxiliary's dims "
                             f"must be some of {list(get_task(source).action_names)}")


class ScriptedPrimitive(nn.Module):
    """A scripted level-1 primitive (hpc_drake.systems.scripted: numpy, batched) as one of the
    composed actor's frozen modules: obs -> (mean, log_std), computed in float64 and returned in
    the observation's dtype; no parameters, so nothing of it trains or is saved."""

    def __init__(self, task: str):
        super().__init__()
        self.task, self.policy = task, scripted_primitive(task)
        self.obs_dim, self.act_dim = get_task(task).observation_dim, get_task(task).action_dim

    def forward(self, obs: torch.Tensor):
        mean, std = self.policy(obs.detach().cpu().double().numpy())
        return (torch.as_tensor(np.asarray(mean), dtype=obs.dtype),
                torch.as_tensor(np.log(np.asarray(std)), dtype=obs.dtype))


class ComposedActor(nn.Module):
    """obs -> (mean, log_std) of the composed pre-tanh Gaussian (module doc): frozen
    `primitives` (GaussianActors of the task's children, in spec order), a trainable
    WeightActor over them (+ the auxiliary) and the trainable auxiliary GaussianActor."""

    def __init__(self, task: str, primitives, hidden_sizes=(256, 256), auxiliary: bool = True,
                 auxiliary_hidden_sizes=None, composition: str = "hpc", auxiliary_init_weight: float = 0.05,
                 auxiliary_init_std: float = 1.0, auxiliary_actions=None):
        super().__init__()
        spec = get_task(task)
        self.task, self.composition = task, composition
        self.obs_dim, self.act_dim, self.hidden = spec.observation_dim, spec.action_dim, tuple(hidden_sizes)
        self.children_names = spec.children
        primitives = list(primitives)
        if len(primitives) != len(spec.children):
            raise ValueError(f"{task!r} has {len(spec.children)} children, got {len(primitives)} primitives")
        self.primitives = nn.ModuleList(primitives).requires_grad_(False)
        self._sieves = []
        for child, module in zip(spec.children, primitives):
            index = feature_indices(spec.features, get_task(child).features)
            if module.obs_dim != len(index) or module.act_dim != get_task(child).action_dim:
                raise ValueError(f"the {child} primitive has obs_dim {module.obs_dim}, act_dim {module.act_dim}; "
                                 f"its task has {len(index)}, {get_task(child).action_dim}")
            self._sieves.append(torch.as_tensor(index, dtype=torch.long))
        indices = [tuple(action_indices(child, task)) for child in spec.children]
        self.has_auxiliary = bool(auxiliary)
        self.auxiliary_actions = tuple(spec.action_names if auxiliary_actions is None else auxiliary_actions)
        if self.has_auxiliary:
            indices.append(tuple(action_subset_indices(task, self.auxiliary_actions, "auxiliary_actions")))
        self.action_indices = tuple(indices)
        self.weights = WeightActor(self.obs_dim, len(indices), hidden_sizes)
        self.auxiliary = None
        if self.has_auxiliary:
            n = len(self.auxiliary_actions)
            self.auxiliary = GaussianActor(self.obs_dim, n, auxiliary_hidden_sizes or hidden_sizes)
            with torch.no_grad():
                last = self.auxiliary.body[-1]
                last.weight.zero_()
                last.bias[:n] = 0.0
                last.bias[n:] = math.log(auxiliary_init_std)
                # the weights' softmax: the auxiliary's share auxiliary_init_weight when the others are 0
                p = len(spec.children)
                self.weights.body[-1].bias[-1] = math.log(auxiliary_init_weight * p / (1.0 - auxiliary_init_weight))

    def start_auxiliary_from(self, child: str) -> None:
        """Make the auxiliary compute exactly what `child`'s frozen primitive gives on the
        auxiliary's dims, under the auxiliary's own normaliser as it is set now: the child's
        layers copied, its first layer spread over the compound's features (zero on those the
        child does not read) and rescaled from the child's normaliser to the auxiliary's, its
        output rows those of the auxiliary's actions. Called again when the normaliser changes
        before any training (ComposedSAC.set_observation_statistics)."""
        i = self.children_names.index(child)
        source, sieve, aux = self.primitives[i], self._sieves[i], self.auxiliary
        if tuple(aux.hidden) != tuple(source.hidden):
            raise ValueError(f"auxiliary_init_from = {child!r}: the auxiliary's hidden sizes {list(aux.hidden)} "
                             f"differ from the {child} primitive's {list(source.hidden)}")
        child_actions = get_task(child).action_names
        rows = torch.as_tensor([child_actions.index(a) for a in self.auxiliary_actions], dtype=torch.long)
        rows = torch.cat([rows, rows + len(child_actions)])  # the means', then the log-stds' rows
        scale_in = aux.normalizer.std.index_select(0, sieve) / source.normalizer.std
        shift_in = (aux.normalizer.mean.index_select(0, sieve) - source.normalizer.mean) / source.normalizer.std
        linears = [m for m in aux.body if isinstance(m, nn.Linear)]
        sources = [m for m in source.body if isinstance(m, nn.Linear)]
        with torch.no_grad():
            first, first_source = linears[0], sources[0]
            first.weight.zero_()
            first.weight[:, sieve] = first_source.weight * scale_in
            first.bias.copy_(first_source.bias + first_source.weight @ shift_in)
            for layer, layer_source in zip(linears[1:-1], sources[1:-1]):
                layer.weight.copy_(layer_source.weight)
                layer.bias.copy_(layer_source.bias)
            linears[-1].weight.copy_(sources[-1].weight.index_select(0, rows))
            linears[-1].bias.copy_(sources[-1].bias.index_select(0, rows))

    @property
    def weight_names(self) -> tuple[str, ...]:
        return self.children_names + ((AUXILIARY_NAME,) if self.has_auxiliary else ())

    def fixed_gaussians(self, obs: torch.Tensor):
        """The frozen primitives' (means, stds), computed without a gradient."""
        means, stds = [], []
        with torch.no_grad():
            for module, index in zip(self.primitives, self._sieves):
                mean, log_std = module(obs.index_select(-1, index))
                means.append(mean)
                stds.append(log_std.exp())
        return means, stds

    def compose_with(self, obs: torch.Tensor, weights: torch.Tensor):
        """(mean, std) of the composition under the given weights (P + 1 with the auxiliary)."""
        means, stds = self.fixed_gaussians(obs)
        if self.has_auxiliary:
            mean, log_std = self.auxiliary(obs)
            means.append(mean)
            stds.append(log_std.exp())
        return compose(means, stds, weights, self.action_indices, self.act_dim, self.composition)

    def training_weights(self, obs: torch.Tensor) -> torch.Tensor:
        """The weight actor's softmax with TRAINING_WEIGHT_FLOOR of uniform mixed in: what the
        composed policy trains and acts through."""
        weights = self.weights(obs)
        k = weights.shape[-1]
        return (1.0 - k * TRAINING_WEIGHT_FLOOR) * weights + TRAINING_WEIGHT_FLOOR

    def forward(self, obs: torch.Tensor):
        mean, std = self.compose_with(obs, self.training_weights(obs))
        return mean, std.log()


class ComposedSAC(SAC):
    """SAC whose actor is the composition of frozen primitives, trainable weights and (by
    default) a trainable auxiliary primitive; acts on the task's flat action (module doc)."""

    kind = "composed"

    def __init__(self, task: str, config: ComposedSACConfig | None = None):
        config = config or ComposedSACConfig()
        check_composed_task(task, config)
        self.task = task
        spec = get_task(task)
        self._warmup_weights = None  # the held warm-up weights (numpy), part of the state
        super().__init__(spec.observation_dim, spec.action_dim, config)

    def _make_actor(self) -> ComposedActor:
        cfg = self.config
        primitives = []
        for child in get_task(self.task).children:
            source = cfg.checkpoint_dir(child)
            if source == SCRIPTED:
                primitives.append(ScriptedPrimitive(child))
                continue
            module, _ = load_policy(source, kind="primitive", task=child, feature_names=get_task(child).features,
                                    action_names=get_task(child).action_names)
            primitives.append(module)
        actor = ComposedActor(self.task, primitives, cfg.hidden_sizes, cfg.auxiliary, cfg.auxiliary_hidden_sizes,
                              cfg.composition, cfg.auxiliary_init_weight, cfg.auxiliary_init_std,
                              cfg.auxiliary_actions)
        if cfg.auxiliary_init_from is not None:
            actor.start_auxiliary_from(cfg.auxiliary_init_from)
        return actor

    def set_observation_statistics(self, mean, std) -> None:
        """The weight actor's, the auxiliary's and the critics' normalisers: each fixed
        primitive keeps the statistics it was trained with."""
        nets = [self.actor.weights, self.critic, self.critic_target]
        if self.actor.auxiliary is not None:
            nets.append(self.actor.auxiliary)
        for net in nets:
            net.normalizer.set_statistics(mean, std)
        if self.config.auxiliary_init_from is not None and self.updates == 0:
            # the copy is exact under the normaliser it was made with: make it again under these
            self.actor.start_auxiliary_from(self.config.auxiliary_init_from)

    def warmup_action(self, obs, rng: np.random.Generator, episode_step: int) -> np.ndarray:
        """A warm-up action (module doc): new Dirichlet weights every warmup_hold_steps steps of
        the episode, the action sampled from their composition with `rng`."""
        cfg = self.config
        p = len(self.actor.children_names)
        if episode_step % cfg.warmup_hold_steps == 0 or self._warmup_weights is None:
            w = rng.dirichlet(np.full(p, cfg.dirichlet_concentration))
            self._warmup_weights = np.concatenate([w, [0.0] * self.actor.has_auxiliary])
        with torch.no_grad():
            mean, std = self.actor.compose_with(torch.as_tensor(np.asarray(obs, np.float32)),
                                                torch.as_tensor(self._warmup_weights, dtype=torch.float32))
        u = mean.double().numpy() + std.double().numpy() * rng.standard_normal(self.act_dim)
        return np.tanh(u).astype(np.float32)

    def policy_module(self) -> ComposedActor:
        return self.actor

    def export(self, directory, *, task, feature_names, training_steps, seed, evaluation=None, extra=None,
               **_unused):
        """Write the deployable checkpoint: the weight actor as a meta_policy over the children
        (and "auxiliary", carrying the auxiliary primitive), for the task's policy tree."""
        actor = self.actor
        return save_policy(directory, actor.weights, kind="meta_policy", task=task, feature_names=feature_names,
                           action_names=list(actor.weight_names), hidden_sizes=list(actor.weights.hidden),
                           training_steps=training_steps, seed=seed, evaluation=evaluation, extra=extra,
                           auxiliary=actor.auxiliary, auxiliary_action_names=list(actor.auxiliary_actions))

    def state_dict(self) -> dict:
        warmup = None if self._warmup_weights is None else self._warmup_weights.copy()
        return {**super().state_dict(), "warmup_weights": warmup}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        warmup = state["warmup_weights"]
        self._warmup_weights = None if warmup is None else np.array(warmup)
