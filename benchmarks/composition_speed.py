"""Speed of composition: torch compose (training) and one policy step of a level-3 controller.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/composition_speed.py

Targets: torch compose, batch 256, 2 primitives of 7 dims <= 0.1 ms; one policy step of the
scripted pick_and_place controller inside Drake <= 1 ms; one policy step of the level-3
controller of MLPs (the shipped policies, run by the systems in numpy: hpc_drake.rl.inference)
<= 0.6 ms. The same controllers with each network called through torch per observation (what
the systems did before) are printed beside them, and the networks of the authors' sizes
(untrained, larger than the shipped ones). Single thread. Times are this process's CPU time
(the machine is shared), the best of several repeats (the median too).
"""

from __future__ import annotations

import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)

from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402
from pydrake.systems.primitives import ConstantVectorSource, ZeroOrderHold  # noqa: E402

from hpc_drake.composition import compose  # noqa: E402
from hpc_drake.rl.networks import GaussianActor, WeightActor  # noqa: E402
from hpc_drake.systems import POLICY_PERIOD, CompoundSpec, build_compound_controller  # noqa: E402
from hpc_drake.tasks.picking import PREGRASP_HEIGHT  # noqa: E402
from hpc_drake.tasks.spec import get_task  # noqa: E402


def timed(fn, number: int, repeats: int = 7) -> tuple[float, float]:
    """(best, median) CPU seconds per call over `repeats` runs of `number` calls."""
    fn()
    runs = []
    for _ in range(repeats):
        start = time.process_time()
        for _ in range(number):
            fn()
        runs.append((time.process_time() - start) / number)
    return min(runs), statistics.median(runs)


def torch_compose(batch=256, dims=(7, 7), rule="hpc", grad=True):
    gen = torch.Generator().manual_seed(0)
    means = [torch.randn(batch, d, generator=gen, requires_grad=grad) for d in dims]
    stds = [torch.rand(batch, d, generator=gen) + 0.1 for d in dims]
    weights = torch.rand(batch, len(dims), generator=gen, requires_grad=grad)
    indices = [list(range(d)) for d in dims]
    action_dim = max(dims)
    return lambda: compose(means, stds, weights, indices, action_dim, rule)


def scene_observations(n: int, seed: int = 0) -> np.ndarray:
    """n varied pick_and_place observations (hand above the table, box on it)."""
    spec = get_task("pick_and_place")
    rng = np.random.default_rng(seed)
    obs = np.zeros((n, spec.observation_dim))
    s = spec.feature_slices
    down = [1.0, 0.0, 0.0, 0.0, -1.0, 0.0]
    obs[:, s["ee_position"]] = rng.uniform([0.3, -0.2, 0.1], [0.7, 0.2, 0.5], (n, 3))
    obs[:, s["ee_orientation"]] = down
    obs[:, s["finger_angle"]] = rng.uniform(0, 1.2, (n, 1))
    obs[:, s["touch"]] = rng.integers(0, 2, (n, 1))
    obs[:, s["object_position"]] = rng.uniform([0.55, -0.1, 0.03], [0.75, 0.1, 0.2], (n, 3))
    obs[:, s["destination"]] = [0.4, 0.3, 0.05]
    obs[:, s["reach_target_position"]] = obs[:, s["object_position"]] + [0, 0, PREGRASP_HEIGHT]
    obs[:, s["reach_target_orientation"]] = down
    return obs


def trained_like_sources():
    """Untrained networks of the authors' sizes, standing in for checkpoints (same cost)."""
    def actor(task):
        spec = get_task(task)
        return GaussianActor(spec.observation_dim, spec.action_dim, (128, 128, 128))

    def meta(task):
        spec = get_task(task)
        return WeightActor(spec.observation_dim, len(spec.children), (256, 256, 256))

    primitives = {
        "picking": CompoundSpec({"reaching": actor("reaching"), "grasping": actor("grasping")}, meta("picking")),
        "placing": CompoundSpec({"reaching": actor("reaching"), "releasing": actor("releasing")}, meta("placing")),
    }
    return primitives, meta("pick_and_place")


def through_torch(module):
    """A module as a plain callable that runs torch on each observation: how the systems ran
    every policy before hpc_drake.rl.inference (a callable is used as it is, not converted)."""
    gaussian = isinstance(module, GaussianActor)

    @torch.inference_mode()
    def run(obs):
        out = module(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))
        if gaussian:
            return out[0][0].double().numpy(), out[1][0].double().exp().numpy()
        return out[0].double().numpy()

    return run


def level3_sources(which: str):
    """(primitives, meta_policy) of pick_and_place: "shipped" (the checkpoints), "authors"
    (trained_like_sources), either through torch with the suffix "-torch", or "scripted"."""
    if which == "scripted":
        return "scripted", None
    name, _, via = which.partition("-")
    if name == "shipped":
        from hpc_drake.checkpoints import default_checkpoint_dir, load_policy

        def load(task):
            module = load_policy(default_checkpoint_dir(task))[0]
            return through_torch(module) if via == "torch" else module

        primitives = {c: CompoundSpec({p: load(p) for p in get_task(c).children}, load(c))
                      for c in get_task("pick_and_place").children}
        return primitives, load("pick_and_place")
    primitives, meta = trained_like_sources()
    if via == "torch":
        primitives = {c: CompoundSpec({p: through_torch(m) for p, m in spec.primitives.items()},
                                      through_torch(spec.meta_policy)) for c, spec in primitives.items()}
        meta = through_torch(meta)
    return primitives, meta


def policy_step_direct(which: str = "scripted", n: int = 400) -> tuple[float, float]:
    """Latch a new observation into the context and evaluate `action` (all levels recompute)."""
    primitives, meta_policy = level3_sources(which)
    controller = build_compound_controller("pick_and_place", primitives, meta_policy, deterministic=False)
    context = controller.CreateDefaultContext()
    latch = controller.GetSubsystemByName("pick_and_place_observation_latch")
    latch_context = latch.GetMyMutableContextFromRoot(context)
    action = controller.GetOutputPort("action")
    observations = scene_observations(n)
    i = [0]

    def step():
        latch_context.SetDiscreteState(observations[i[0] % n])
        i[0] += 1
        action.Eval(context)

    return timed(step, n)


LEVEL3 = {
    "scripted": "level-3 scripted controller",
    "shipped": "level-3 controller of the shipped MLPs (numpy)",
    "shipped-torch": "  the same, each network through torch",
    "authors": "level-3 controller of MLPs of the authors' sizes (4 x [128]*3, 3 x [256]*3; numpy)",
    "authors-torch": "  the same, each network through torch",
}


def policy_step_in_simulation(seconds: float = 5.0) -> tuple[float, float]:
    """Per policy step: (simulation with the controller - the same without it), 2 ms pulls."""

    def run(with_controller: bool) -> float:
        builder = DiagramBuilder()
        obs = scene_observations(1)[0]
        source = builder.AddSystem(ConstantVectorSource(obs))
        hold = builder.AddSystem(ZeroOrderHold(0.002, 7))  # stands in for a plant pulling the action
        if with_controller:
            controller = builder.AddSystem(
                build_compound_controller("pick_and_place", primitives="scripted", deterministic=False))
            builder.Connect(source.get_output_port(), controller.GetInputPort("observation"))
            builder.Connect(controller.GetOutputPort("action"), hold.get_input_port())
        else:
            zero = builder.AddSystem(ConstantVectorSource(np.zeros(7)))
            builder.Connect(zero.get_output_port(), hold.get_input_port())
        simulator = Simulator(builder.Build())
        simulator.Initialize()
        start = time.process_time()
        simulator.AdvanceTo(seconds)
        return time.process_time() - start

    steps = seconds / POLICY_PERIOD
    with_c = [run(True) for _ in range(3)]
    without = [run(False) for _ in range(3)]
    return (min(with_c) - min(without)) / steps, min(without) / steps


def main() -> None:
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}")
    for dims in ((7, 7), (6, 7)):
        for rule in ("hpc", "mcp", "binary"):
            for grad in (True, False):
                best, median = timed(torch_compose(256, dims, rule, grad), 2000)
                print(f"torch compose  batch 256, dims {dims}, {rule:6s} {'grad   ' if grad else 'no grad'}: "
                      f"{best * 1e3:.3f} ms (median {median * 1e3:.3f} ms)  target <= 0.1 ms")
    gen = np.random.default_rng(0)
    m, s = [gen.normal(size=6), gen.normal(size=7)], [gen.uniform(0.1, 1, 6), gen.uniform(0.1, 1, 7)]
    best, median = timed(lambda: compose(m, s, [0.3, 0.7], [range(6), range(7)], 7), 5000)
    print(f"numpy compose  one observation, dims (6, 7), hpc:          {best * 1e6:.1f} us (median {median * 1e6:.1f} us)")
    steps = {which: policy_step_direct(which) for which in LEVEL3}
    scripted = steps["scripted"][0]
    for which, label in LEVEL3.items():
        best, median = steps[which]
        target = {"scripted": "  target <= 1 ms", "shipped": "  target <= 0.6 ms"}.get(which, "")
        print(f"{label + ', one policy step:':92s} {best * 1e3:.3f} ms (median {median * 1e3:.3f} ms, "
              f"{best / scripted:.2f}x scripted){target}")
    cost, base = policy_step_in_simulation()
    print(f"level-3 scripted controller in a simulation with 2 ms pulls: {cost * 1e3:.3f} ms per policy step "
          f"(on top of {base * 1e3:.3f} ms for the 25 plant-like updates without it)")


if __name__ == "__main__":
    main()
