"""Speed of composition: torch compose (training) and one policy step of a level-3 controller.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/composition_speed.py

Targets: torch compose, batch 256, 2 primitives of 7 dims <= 0.1 ms; one policy step of the
scripted pick_and_place controller inside Drake <= 1 ms. Single thread. The figures are the
best of several repeats (the machine is shared, so the median is noisier); both are printed.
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
from hpc_drake.systems import CompoundSpec, build_compound_controller  # noqa: E402
from hpc_drake.tasks.spec import get_task  # noqa: E402


def timed(fn, number: int, repeats: int = 7) -> tuple[float, float]:
    """(best, median) seconds per call over `repeats` runs of `number` calls."""
    fn()
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        runs.append((time.perf_counter() - start) / number)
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
    obs[:, s["reach_target_position"]] = obs[:, s["object_position"]] + [0, 0, 0.12]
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


def policy_step_direct(n: int = 400, networks: bool = False) -> tuple[float, float]:
    """Latch a new observation into the context and evaluate `action` (all levels recompute)."""
    if networks:
        primitives, meta_policy = trained_like_sources()
        controller = build_compound_controller("pick_and_place", primitives, meta_policy, deterministic=False)
    else:
        controller = build_compound_controller("pick_and_place", primitives="scripted", deterministic=False)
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
        start = time.perf_counter()
        simulator.AdvanceTo(seconds)
        return time.perf_counter() - start

    steps = seconds / 0.05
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
    best, median = policy_step_direct()
    print(f"level-3 scripted controller, one policy step (latch + action): {best * 1e3:.3f} ms "
          f"(median {median * 1e3:.3f} ms)  target <= 1 ms")
    best, median = policy_step_direct(200, networks=True)
    print(f"level-3 controller of torch MLPs (4 x [128]*3 primitives, 3 x [256]*3 meta), one policy step: "
          f"{best * 1e3:.3f} ms (median {median * 1e3:.3f} ms)")
    cost, base = policy_step_in_simulation()
    print(f"level-3 scripted controller in a simulation with 2 ms pulls: {cost * 1e3:.3f} ms per policy step "
          f"(on top of {base * 1e3:.3f} ms for the 25 plant-like updates without it)")


if __name__ == "__main__":
    main()
