"""The Drake systems of the hierarchy: latch, siever, primitive, meta-policy, composer, squash.

Timing (why these systems hold almost no state). A compound controller runs once per policy
step (POLICY_PERIOD, 20 Hz) in a diagram whose plant steps every 5 ms and whose OSC runs at
100 Hz (hpc_drake.control.station). Its `action` is read at each policy tick by the station's
action latch, and other readers (the env's info hold, a user's logger) read its outputs at
their own times. The controller therefore latches its inputs once per policy step
(PolicyStepLatch: a periodic discrete update, plus an initialization event so the first
policy step sees the initial observation), and every system downstream is a pure function of
its inputs whose outputs are Drake-cached with ONLY their input ports as prerequisites (not
time, not the context's other state). Between two latch updates nothing they depend on
changes, so every read is a cache hit and the policies run once per policy step.
Why not a discrete state in every system: discrete updates that fire at the same instant all
read the pre-update context, so a chain siever -> primitive -> composer of periodic systems
would lag one policy step per link (three levels = several steps of delay). One latch at the
entry has no such lag. Timing: the plant's step is an unrestricted update (its sampled output
ports make it one), which Drake handles before the discrete updates of the same instant, so at a
tick the plant steps first and the latch reads the observation one plant step (5 ms) after the
one the env returned; the new action then acts from that instant on.

ActionSquash's exploration noise is its discrete state, drawn from (seed, policy-step index)
at the same events as the latch, so a sampled action is sampled once per policy step, is
reproducible from the seed and does not depend on how often it is pulled.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import numpy as np
import torch
from pydrake.systems.framework import BasicVector, Context, Diagram, DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import MatrixGain

from hpc_drake.composition import RULES, compose, compose_arrays
from hpc_drake.control.action_to_target import POLICY_PERIOD  # noqa: F401  (the systems' default step)
from hpc_drake.rl.inference import NumpyGaussianPolicy, numpy_policy
from hpc_drake.tasks.spec import FEATURE_SIZES, feature_indices, feature_slices


def _input_tickets(system: LeafSystem, ports) -> set:
    return {system.input_port_ticket(p.get_index()) for p in ports}


class PolicyStepLatch(LeafSystem):
    """Samples its input once per policy step into discrete state (a zero-order hold that also
    latches at initialization, when the input has a value). Input port `<signal>`, output port
    `latched_<signal>`; before the first sample it holds `default` (zeros if None)."""

    def __init__(self, size: int, period: float = POLICY_PERIOD, signal: str = "observation", default=None):
        super().__init__()
        if not period > 0:
            raise ValueError(f"policy period must be > 0 s, got {period!r}")
        self.period = float(period)
        default = np.zeros(size) if default is None else np.asarray(default, dtype=float)
        if default.shape != (size,):
            raise ValueError(f"default {signal} has shape {default.shape}, expected ({size},)")
        self._input = self.DeclareVectorInputPort(signal, size)
        state = self.DeclareDiscreteState(default)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._latch)
        self.DeclareInitializationDiscreteUpdateEvent(self._latch_if_given)
        self.DeclareStateOutputPort(f"latched_{signal}", state)

    def _latch(self, context: Context, discrete_state) -> None:
        discrete_state.set_value(self._input.Eval(context))

    def _latch_if_given(self, context: Context, discrete_state) -> EventStatus:
        # e.g. DrakeGymEnv initialises before it first fixes its action (our `weights`) port
        if not self._input.HasValue(context):
            return EventStatus.DidNothing()
        self._latch(context, discrete_state)
        return EventStatus.Succeeded()

    def latch_now(self, context: Context) -> None:
        """Copy the current input into the state now (this system's context)."""
        context.SetDiscreteState(self._input.Eval(context))


def latch_inputs(diagram, root_context: Context) -> None:
    """Latch every PolicyStepLatch in `diagram` (any depth) now, e.g. after an env reset that
    restored the default context, so outputs read before the first step use the current inputs."""
    for system in _leaf_systems(diagram):
        if isinstance(system, PolicyStepLatch):
            system.latch_now(system.GetMyMutableContextFromRoot(root_context))


def _leaf_systems(system):
    if hasattr(system, "GetSystems"):
        for child in system.GetSystems():
            yield from _leaf_systems(child)
    else:
        yield system


class StateSiever(Diagram):
    """Selects a primitive's features (spec names, its order) out of its parent's observation.

    Input `observation` (features_in, in that order), output `sieved_observation`. Inside is a
    C++ MatrixGain with a 0/1 selection matrix (exact for finite observations): a Python
    LeafSystem here cost a Python call per evaluation and, like every Python LeafSystem, a
    Python override lookup at every plant step (Drake asks each system for its witness
    functions after each unrestricted update); level 3 has six sievers.
    """

    def __init__(self, features_in: Sequence[str], features_out: Sequence[str]):
        super().__init__()
        slices_in = feature_slices(tuple(features_in))
        missing = [f for f in features_out if f not in slices_in]
        if missing:
            raise ValueError(f"StateSiever: features {missing} are not in the input features {list(features_in)}")
        for f in features_out:
            if f not in FEATURE_SIZES:
                raise ValueError(f"StateSiever: unknown feature {f!r}")
        self.features_in, self.features_out = tuple(features_in), tuple(features_out)
        index = feature_indices(features_in, features_out)
        selection = np.zeros((len(index), sum(FEATURE_SIZES[f] for f in features_in)))
        selection[np.arange(len(index)), index] = 1.0
        builder = DiagramBuilder()
        gain = builder.AddNamedSystem("selection", MatrixGain(selection))
        builder.ExportInput(gain.get_input_port(), "observation")
        builder.ExportOutput(gain.get_output_port(), "sieved_observation")
        builder.BuildInto(self)


GAUSSIAN, WEIGHTS = "gaussian", "weights"  # the two kinds of policy a system runs


def policy_callable(policy: Any, kind: str, obs_dim: int, out_dim: int) -> Callable:
    """THE adapter from a policy to the numpy callable the systems run, for one observation:
    kind "gaussian": obs (obs_dim,) -> (mean, std), each (out_dim,) (pre-tanh);
    kind "weights":  obs (obs_dim,) -> non-negative weights (out_dim,) (normalised by the caller).

    A GaussianActor / WeightActor becomes its numpy twin (hpc_drake.rl.inference: the same
    function to float rounding, without torch's per-call overhead; its weights are copied now,
    so a module trained further afterwards needs a new system). Any other torch module (e.g.
    a ComposeNetActor) runs through torch at each call (a Gaussian one gives (mean, log_std));
    a callable is used as it is. The module's obs_dim and act_dim / num_primitives, where it
    has them, must match."""
    if kind not in (GAUSSIAN, WEIGHTS):
        raise ValueError(f"policy kind must be {GAUSSIAN!r} or {WEIGHTS!r}, got {kind!r}")
    if isinstance(policy, torch.nn.Module):
        _check_module_dims(policy, obs_dim, out_dim, "act_dim" if kind == GAUSSIAN else "num_primitives")
        fast = numpy_policy(policy)
        if fast is not None:
            return fast
        policy.eval()
        if kind == GAUSSIAN:
            def run(obs):
                with torch.inference_mode():
                    mean, log_std = policy(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))
                return mean[0].double().numpy(), log_std[0].double().exp().numpy()
        else:
            def run(obs):
                with torch.inference_mode():
                    return policy(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))[0].double().numpy()
        return run
    if not callable(policy):
        what = "primitive policy" if kind == GAUSSIAN else "meta-policy"
        raise ValueError(f"a {what} must be a torch module or a callable, got {type(policy).__name__}")
    return policy


def _check_module_dims(module, obs_dim, out_dim, out_attr) -> None:
    for attr, expected in (("obs_dim", obs_dim), (out_attr, out_dim)):
        value = getattr(module, attr, None)
        if value is not None and value != expected:
            raise ValueError(f"{type(module).__name__}.{attr} is {value}, expected {expected}")


class PrimitiveSystem(LeafSystem):
    """Runs a primitive policy: input `observation` (obs_dim), outputs `action_mean`,
    `action_std` (act_dim, pre-tanh) over the primitive's own action dims, and `gaussian`
    (2 act_dim): both packed, [mean, std], for a GaussianComposer with packed inputs (one port
    to evaluate instead of two: build_compound_controller wires these)."""

    def __init__(self, policy: Any, obs_dim: int, act_dim: int, name: str = "primitive"):
        super().__init__()
        self.policy, self.obs_dim, self.act_dim = policy, obs_dim, act_dim
        self._run = policy_callable(policy, GAUSSIAN, obs_dim, act_dim)
        # a numpy twin gives [mean, std] packed: no split and concatenation per call
        self._packed = self._run.gaussian if isinstance(self._run, NumpyGaussianPolicy) else None
        self._input = self.DeclareVectorInputPort("observation", obs_dim)
        n, ticket = act_dim, _input_tickets(self, [self._input])
        # `gaussian` is computed (and cached by Drake) once; the other two read slices of it
        self.DeclareVectorOutputPort(
            "action_mean", n, lambda c, out: out.SetFromVector(self._gaussian.Eval(c)[:n]), ticket)
        self.DeclareVectorOutputPort(
            "action_std", n, lambda c, out: out.SetFromVector(self._gaussian.Eval(c)[n:]), ticket)
        self._gaussian = self.DeclareVectorOutputPort("gaussian", 2 * n, self._calc_gaussian, ticket)
        self.set_name(name)

    def _calc_gaussian(self, context: Context, output: BasicVector) -> None:
        n = self.act_dim
        if self._packed is not None:  # (2n,) float64, the std an exp of a clamped log-std
            gaussian = self._packed(self._input.Eval(context))
            if not math.isfinite(_sum(gaussian)):  # only a NaN or inf can be wrong: name it
                self._check(gaussian)
        else:
            mean, std = self._run(self._input.Eval(context))
            gaussian = np.concatenate([np.ravel(mean), np.ravel(std)]).astype(float, copy=False)
            if gaussian.shape != (2 * n,) or np.shape(mean) != np.shape(std):
                raise ValueError(f"{self.get_name()}: policy returned mean {np.shape(mean)} and std "
                                 f"{np.shape(std)}, expected ({n},)")
            if not (math.isfinite(_sum(gaussian)) and _min(gaussian[n:]) > 0):  # one check, then which
                self._check(gaussian)
        output.SetFromVector(gaussian)

    def _check(self, gaussian: np.ndarray) -> None:
        n = self.act_dim
        if not np.isfinite(gaussian[:n]).all():
            raise ValueError(f"{self.get_name()}: policy returned a NaN or infinite action mean {gaussian[:n]}")
        if not (np.isfinite(gaussian[n:]).all() and (gaussian[n:] > 0).all()):
            raise ValueError(f"{self.get_name()}: policy returned an action std that is not finite and > 0: "
                             f"{gaussian[n:]}")


# ndarray.sum() / .min() go through a Python wrapper (numpy/_core/_methods.py): the ufuncs'
# reduce directly is a third cheaper on the small vectors checked at every policy step
_sum, _min = np.add.reduce, np.minimum.reduce


class MetaPolicySystem(LeafSystem):
    """Runs a meta-policy: input `observation`, output `weights` (num_primitives, on the simplex:
    the policy's non-negative output, normalised to sum 1; all zeros are no preference, the
    uniform weights, as in the envs' meta action space Box(0, 1)). With the identity as policy
    and input_name="weights" it checks and normalises weights given from outside."""

    def __init__(self, policy: Any, obs_dim: int, num_primitives: int, name: str = "meta_policy",
                 input_name: str = "observation"):
        super().__init__()
        self.policy, self.obs_dim, self.num_primitives = policy, obs_dim, num_primitives
        self._run = policy_callable(policy, WEIGHTS, obs_dim, num_primitives)
        self._uniform = np.full(num_primitives, 1.0 / num_primitives)
        self._input = self.DeclareVectorInputPort(input_name, obs_dim)
        self.DeclareVectorOutputPort("weights", num_primitives, self._calc, _input_tickets(self, [self._input]))
        self.set_name(name)

    def _calc(self, context: Context, output: BasicVector) -> None:
        w = self._run(self._input.Eval(context))
        if type(w) is not np.ndarray or w.dtype != np.float64 or w.shape != (self.num_primitives,):
            w = np.asarray(w, dtype=float).reshape(-1)
            if w.shape != (self.num_primitives,):
                raise ValueError(f"{self.get_name()}: policy returned weights {w.shape}, "
                                 f"expected ({self.num_primitives},)")
        total = _sum(w)
        # a NaN or inf makes the sum non-finite; then >= 0 (so a zero sum is all zeros)
        if not (math.isfinite(total) and total > 0 and _min(w) >= 0):
            if not (math.isfinite(total) and total == 0 and _min(w) >= 0):
                raise ValueError(f"{self.get_name()}: weights must be finite and >= 0, got {w}")
            w, total = self._uniform, 1.0
        output.SetFromVector(w / total)


class GaussianComposer(LeafSystem):
    """Composes the primitives' Gaussians with hpc_drake.composition.compose (the code training
    uses). Inputs `<name>_mean`, `<name>_std` per primitive (names from `primitive_names`, else
    `mean_<i>`, `std_<i>`), or with packed_inputs one `<name>_gaussian` ([mean, std], as
    PrimitiveSystem's `gaussian`; else `gaussian_<i>`), and `weights`; outputs `action_mean`,
    `action_std` (action_dim) and `gaussian` (both packed, 2 action_dim)."""

    def __init__(self, action_indices: Sequence[Sequence[int]], action_dim: int, rule: str = "hpc",
                 primitive_names: Sequence[str] | None = None, pad_std: float = 100.0, name: str = "composer",
                 packed_inputs: bool = False):
        super().__init__()
        if rule not in RULES:
            raise ValueError(f"unknown composition rule {rule!r}; expected one of {RULES}")
        self.action_indices = tuple(tuple(int(j) for j in ix) for ix in action_indices)
        self.action_dim, self.rule, self.pad_std = action_dim, rule, pad_std
        self.packed_inputs = bool(packed_inputs)
        num = len(self.action_indices)
        # check the structure now, not at the first evaluation
        compose([np.zeros(len(ix)) for ix in self.action_indices], [np.ones(len(ix)) for ix in self.action_indices],
                np.ones(num), self.action_indices, action_dim, rule, pad_std)
        if primitive_names is not None and len(primitive_names) != num:
            raise ValueError(f"{len(primitive_names)} primitive names for {num} primitives")
        self._means, self._stds, self._gaussians = [], [], []
        for i, ix in enumerate(self.action_indices):
            if self.packed_inputs:
                name_i = f"{primitive_names[i]}_gaussian" if primitive_names else f"gaussian_{i}"
                self._gaussians.append(self.DeclareVectorInputPort(name_i, 2 * len(ix)))
                continue
            mean_name, std_name = (
                (f"{primitive_names[i]}_mean", f"{primitive_names[i]}_std") if primitive_names
                else (f"mean_{i}", f"std_{i}")
            )
            self._means.append(self.DeclareVectorInputPort(mean_name, len(ix)))
            self._stds.append(self.DeclareVectorInputPort(std_name, len(ix)))
        self._weights = self.DeclareVectorInputPort("weights", num)
        # the split of the concatenated [mean_1, std_1, mean_2, std_2, ...] into mu and s
        sizes = np.array([len(ix) for ix in self.action_indices])
        starts = np.concatenate([[0], np.cumsum(2 * sizes)[:-1]])
        self._mean_index = np.concatenate([np.arange(a, a + k) for a, k in zip(starts, sizes)])
        self._std_index = self._mean_index + np.repeat(sizes, sizes)
        n, ticket = action_dim, {self.all_input_ports_ticket()}
        self.DeclareVectorOutputPort(
            "action_mean", n, lambda c, out: out.SetFromVector(self._gaussian.Eval(c)[:n]), ticket)
        self.DeclareVectorOutputPort(
            "action_std", n, lambda c, out: out.SetFromVector(self._gaussian.Eval(c)[n:]), ticket)
        self._gaussian = self.DeclareVectorOutputPort("gaussian", 2 * n, self._calc_composed, ticket)
        self.set_name(name)

    def _calc_composed(self, context: Context, output: BasicVector) -> None:
        if self.packed_inputs:
            packed = np.concatenate([p.Eval(context) for p in self._gaussians])
            mu, s = packed[self._mean_index], packed[self._std_index]
        else:
            mu = np.concatenate([p.Eval(context) for p in self._means])
            s = np.concatenate([p.Eval(context) for p in self._stds])
        weights = self._weights.Eval(context)
        # one quick check (a NaN or inf makes the sum non-finite); when it fails, compose()
        # checks each input and raises naming the problem (or, on a false alarm, composes)
        total = _sum(weights)
        if math.isfinite(_sum(mu) + _sum(s) + total) and _min(s) > 0 and _min(weights) >= 0 and total > 0:
            mean, std = compose_arrays(mu, s, weights, self.action_indices, self.action_dim, self.rule,
                                       self.pad_std)
        else:
            bounds = np.cumsum([0] + [len(ix) for ix in self.action_indices])
            mean, std = compose([mu[a:b] for a, b in zip(bounds[:-1], bounds[1:])],
                                [s[a:b] for a, b in zip(bounds[:-1], bounds[1:])], weights,
                                self.action_indices, self.action_dim, self.rule, self.pad_std)
        output.SetFromVector(np.concatenate([mean, std]))


class ActionSquash(LeafSystem):
    """Composed pre-tanh Gaussian (`action_mean`, `action_std`) -> `action` in [-1, 1]:
    tanh(mean) if deterministic, else tanh(mean + std * noise) with standard-normal noise drawn
    from (seed, policy-step index) once per policy step (discrete state, see module doc)."""

    def __init__(self, action_dim: int, deterministic: bool = True, seed: int = 0,
                 period: float = POLICY_PERIOD, name: str = "action_squash", packed_input: bool = False):
        """packed_input: one input `gaussian` ([mean, std], as GaussianComposer's `gaussian`)
        instead of `action_mean` and `action_std`."""
        super().__init__()
        self.action_dim, self.deterministic, self.period = action_dim, bool(deterministic), float(period)
        _check_seed(seed)
        self.packed_input = bool(packed_input)
        if self.packed_input:
            self._gaussian = self.DeclareVectorInputPort("gaussian", 2 * action_dim)
            inputs = [self._gaussian]
        else:
            self._mean = self.DeclareVectorInputPort("action_mean", action_dim)
            self._std = self.DeclareVectorInputPort("action_std", action_dim)
            inputs = [self._mean, self._std]
        if self.deterministic:
            self.DeclareVectorOutputPort("action", action_dim, self._calc_mean, _input_tickets(self, inputs[:1]))
        else:
            if not period > 0:
                raise ValueError(f"policy period must be > 0 s, got {period!r}")
            # state = [seed, noise...]: the seed lives in the context so it can be set per episode
            self._state = self.DeclareDiscreteState(np.concatenate([[seed], _noise(seed, 0, action_dim)]))
            self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._draw)
            self.DeclareInitializationDiscreteUpdateEvent(self._draw)
            self.DeclareVectorOutputPort(
                "action", action_dim, self._calc_sample,
                _input_tickets(self, inputs) | {self.discrete_state_ticket(self._state)},
            )
        self.set_name(name)

    def _calc_mean(self, context: Context, output: BasicVector) -> None:
        if self.packed_input:
            output.SetFromVector(np.tanh(self._gaussian.Eval(context)[:self.action_dim]))
        else:
            output.SetFromVector(np.tanh(self._mean.Eval(context)))

    def _calc_sample(self, context: Context, output: BasicVector) -> None:
        noise = context.get_discrete_state(self._state).value()[1:]
        if self.packed_input:
            g, n = self._gaussian.Eval(context), self.action_dim
            output.SetFromVector(np.tanh(g[:n] + g[n:] * noise))
        else:
            output.SetFromVector(np.tanh(self._mean.Eval(context) + self._std.Eval(context) * noise))

    def _step_index(self, context: Context) -> int:
        return int(round(context.get_time() / self.period))

    def _draw(self, context: Context, discrete_state) -> None:
        seed = int(context.get_discrete_state(self._state).value()[0])
        discrete_state.set_value(np.concatenate([[seed], _noise(seed, self._step_index(context), self.action_dim)]))

    def set_seed(self, context: Context, seed: int) -> None:
        """Set the noise seed in this system's context (e.g. per episode); redraws the noise."""
        if self.deterministic:
            return
        _check_seed(seed)
        context.SetDiscreteState(
            np.concatenate([[seed], _noise(seed, self._step_index(context), self.action_dim)])
        )


def _check_seed(seed) -> None:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**53:
        raise ValueError(f"seed must be an integer in [0, 2**53), got {seed!r}")


def _noise(seed: int, step: int, size: int) -> np.ndarray:
    # one generator per (seed, policy step): ~50 us a step, kept because the shipped policies
    # were trained with exactly this noise (drawing it in blocks is faster but changes every
    # sampled training run, so the training commands would no longer reproduce them)
    return np.random.default_rng([int(seed), int(step)]).standard_normal(size)
