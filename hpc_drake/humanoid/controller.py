"""The jog controller: walking and running primitives composed by the arm's machinery.

    observation -> humanoid_walk primitive -> (mean, std) --\\
                -> humanoid_run primitive  -> (mean, std) ---> humanoid_jog_composer -> action_mean,
    weights -> humanoid_jog_weights_input (checks, normalises) -/   action_std -> action squash -> action

The systems are the arm's own (hpc_drake.systems.blocks): PrimitiveSystem, MetaPolicySystem
(as the weights input), GaussianComposer (hpc_drake.composition.compose, equation (2) with
rule "hpc") and ActionSquash; the ports are those of build_compound_controller (input
`observation`, `weights`; output `action`, `action_mean`, `action_std`, `weights`). It is
assembled here rather than by build_compound_controller because that builder looks its
tasks up in the arm's task table (hpc_drake.tasks.spec), whose features are the arm's.
Both primitives act on all 17 dims, so no StateSiever: each sees the whole observation.
`build_composed_controller` is the same Diagram for any sizes and policy step: the
half-cheetah's jog (hpc_drake.cheetah) is built by it too.

There is no input latch: the env sets `observation` (the observation it returned) and
`weights` once per 15 ms step, so everything downstream is evaluated once per step and is a
cache hit at the plant steps in between. ActionSquash draws its noise from (seed, step
index) at its periodic event; the env sets the same draw before each step (`set_step_noise`)
so the first plant step of a policy step already uses it.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder

from hpc_drake.composition import RULES
from hpc_drake.humanoid.observation import OBSERVATION_DIM
from hpc_drake.humanoid.tasks import POLICY_PERIOD
from hpc_drake.systems.blocks import ActionSquash, GaussianComposer, MetaPolicySystem, PrimitiveSystem

SQUASH_NAME = "action_squash"


def _identity(weights):
    return weights


def build_humanoid_controller(task: str, primitives: dict[str, object], composition: str = "hpc",
                              deterministic: bool = True, seed: int = 0, obs_dim: int = OBSERVATION_DIM) -> Diagram:
    """The controller Diagram of a compound humanoid task over `primitives` (child -> policy,
    in the task's order; see hpc_drake.humanoid.primitives for where they come from), which
    observe `obs_dim` numbers (Humanoid-v5's default observation; humanoid.observation)."""
    return build_composed_controller(task, primitives, obs_dim, 17, POLICY_PERIOD, composition,
                                     deterministic, seed)


def build_composed_controller(task: str, primitives: dict[str, object], obs_dim: int, action_dim: int,
                              policy_period: float, composition: str = "hpc", deterministic: bool = True,
                              seed: int = 0) -> Diagram:
    """The controller Diagram (module doc) of `task` over `primitives` (child -> policy, in the
    task's order), each observing all `obs_dim` numbers and acting on all `action_dim`; the
    squash samples once per `policy_period` (the env's step)."""
    if composition not in RULES:
        raise ValueError(f"unknown composition rule {composition!r}; expected one of {RULES}")
    names = list(primitives)
    if len(names) < 2:
        raise ValueError(f"a compound controller needs at least 2 primitives, got {names}")
    builder = DiagramBuilder()
    composer = builder.AddSystem(GaussianComposer([list(range(action_dim))] * len(names), action_dim,
                                                  composition, primitive_names=names, name=f"{task}_composer"))
    for k, name in enumerate(names):
        system = builder.AddSystem(PrimitiveSystem(primitives[name], obs_dim, action_dim,
                                                   f"{name}_primitive"))
        if k == 0:
            builder.ExportInput(system.GetInputPort("observation"), "observation")
        else:
            builder.ConnectInput("observation", system.GetInputPort("observation"))
        builder.Connect(system.GetOutputPort("action_mean"), composer.GetInputPort(f"{name}_mean"))
        builder.Connect(system.GetOutputPort("action_std"), composer.GetInputPort(f"{name}_std"))
    weights = builder.AddSystem(MetaPolicySystem(_identity, len(names), len(names), f"{task}_weights_input",
                                                 input_name="weights"))
    builder.ExportInput(weights.GetInputPort("weights"), "weights")
    builder.Connect(weights.GetOutputPort("weights"), composer.GetInputPort("weights"))
    squash = builder.AddNamedSystem(SQUASH_NAME, ActionSquash(action_dim, deterministic, seed, policy_period))
    builder.Connect(composer.GetOutputPort("action_mean"), squash.GetInputPort("action_mean"))
    builder.Connect(composer.GetOutputPort("action_std"), squash.GetInputPort("action_std"))
    builder.ExportOutput(squash.GetOutputPort("action"), "action")
    builder.ExportOutput(composer.GetOutputPort("action_mean"), "action_mean")
    builder.ExportOutput(composer.GetOutputPort("action_std"), "action_std")
    builder.ExportOutput(weights.GetOutputPort("weights"), "weights")
    diagram = builder.Build()
    diagram.set_name(f"{task}_controller")
    return diagram


def set_step_noise(controller: Diagram, root_context, seed: int) -> None:
    """Put the squash's noise for the current policy step (its draw from (seed, step index))
    in place before the step, instead of at its event, which the plant's first step of the
    policy step precedes. A deterministic squash has none."""
    squash = controller.GetSubsystemByName(SQUASH_NAME)
    squash.set_seed(squash.GetMyMutableContextFromRoot(root_context), int(seed))


def composed_gaussian(controller: Diagram, root_context) -> tuple[np.ndarray, np.ndarray]:
    context = controller.GetMyContextFromRoot(root_context)
    return (controller.GetOutputPort("action_mean").Eval(context).copy(),
            controller.GetOutputPort("action_std").Eval(context).copy())


def apply_step_action(env, action, info: dict) -> np.ndarray:
    """Set one step's input on a locomotion env's Diagram (humanoid.env_base.LocomotionEnv's
    attributes): the action itself, or in meta mode the weights with this step's noise. Returns
    the action the plant gets; meta mode records weights and the composed Gaussian in info."""
    if env.controller is None:
        env._set_input("action", action)
        return action
    env._set_input("controller_observation", env._obs)
    env._set_input("weights", action)
    if not env.deterministic:
        set_step_noise(env.controller, env.context, env._noise_seed)
    applied = np.array(env._action_port.Eval(env._controller_context))
    info["weights"] = action / action.sum()
    info["action"] = applied
    info["action_mean"], info["action_std"] = composed_gaussian(env.controller, env.context)
    return applied


def advance_one_step(env, info: dict) -> bool:
    """Simulate to the env's next policy tick; False (the error in info["sim_error"]) when the
    simulation fails or leaves a non-finite state: it ends the episode, never the caller."""
    try:
        env.simulator.AdvanceTo(env._next_tick())
        state = env._plant_context.get_discrete_state_vector().value()
        if not np.all(np.isfinite(state)):
            raise RuntimeError("non-finite plant state")
    except RuntimeError as error:
        info["sim_error"] = str(error)
        return False
    return True
