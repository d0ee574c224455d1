"""Numpy inference of the exported networks (hpc_drake.rl.inference) against torch."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import hpc_drake  # noqa: F401
from hpc_drake.checkpoints import default_checkpoint_dir, load_policy
from hpc_drake.rl.inference import NumpyGaussianPolicy, NumpyWeightsPolicy, numpy_policy
from hpc_drake.rl.networks import GaussianActor, WeightActor
from hpc_drake.systems.blocks import GAUSSIAN, WEIGHTS, PrimitiveSystem, policy_callable
from hpc_drake.tasks.spec import get_task

TASKS = ("reaching", "grasping", "releasing", "picking", "placing", "pick_and_place")
SHIPPED = [t for t in TASKS if (default_checkpoint_dir(t) / "policy.json").is_file()]
# numpy and torch sum the products of a layer in different orders: a few float32 roundings of
# the outputs' size (torch's own batched and single-observation outputs differ by as much).
# Per observation: |numpy - torch| <= TOLERANCE * (1 + the largest |output|).
TOLERANCE = 1e-6


def torch_outputs(module, obs: np.ndarray) -> np.ndarray:
    """What the systems used to run: torch on one float32 observation; [mean, std] or weights."""
    with torch.inference_mode():
        out = module(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))
    if isinstance(out, tuple):
        return np.concatenate([out[0][0].double().numpy(), out[1][0].double().exp().numpy()])
    return out[0].double().numpy()


def numpy_outputs(policy, obs: np.ndarray) -> np.ndarray:
    out = policy(obs)
    return np.concatenate(out) if isinstance(out, tuple) else out


def assert_matches_torch(module, observations: np.ndarray) -> float:
    """Every observation's outputs within TOLERANCE x (1 + the outputs' size) of torch's;
    returns the largest absolute difference."""
    policy = numpy_policy(module)
    worst = 0.0
    for obs in observations:
        expected, got = torch_outputs(module, obs), numpy_outputs(policy, obs)
        assert got.dtype == np.float64 and got.shape == expected.shape
        scale = 1.0 + float(np.abs(expected).max())
        difference = float(np.abs(got - expected).max())
        assert difference <= TOLERANCE * scale, f"{difference:.2e} > {TOLERANCE:.0e} x {scale:.2f} at {obs}"
        worst = max(worst, difference)
    return worst


@pytest.mark.parametrize("cls, out", [(GaussianActor, 7), (WeightActor, 3)])
@pytest.mark.parametrize("hidden", [(), (16,), (64, 64, 32)])
def test_random_networks_match_torch(cls, out, hidden):
    torch.manual_seed(0)
    module = cls(11, out, hidden)
    rng = np.random.default_rng(0)
    module.normalizer.set_statistics(rng.normal(size=11), rng.uniform(0.01, 2.0, 11))
    assert isinstance(numpy_policy(module), NumpyGaussianPolicy if cls is GaussianActor else NumpyWeightsPolicy)
    assert_matches_torch(module, rng.normal(0, 2, (200, 11)))


def test_log_std_is_clamped_as_torch_clamps_it():
    torch.manual_seed(0)
    module = GaussianActor(4, 2, (8,))
    with torch.no_grad():
        module.body[-1].bias.copy_(torch.tensor([0.0, 0.0, 50.0, -50.0]))  # log-stds far outside
    _, std = numpy_policy(module)(np.zeros(4))
    np.testing.assert_array_equal(std, np.exp([2.0, -5.0]))
    assert_matches_torch(module, np.zeros((1, 4)))


def test_the_observation_is_not_modified_and_nan_propagates():
    torch.manual_seed(0)
    policy = numpy_policy(GaussianActor(5, 2, (8,)))
    obs = np.linspace(-1, 1, 5)
    policy(obs)
    np.testing.assert_array_equal(obs, np.linspace(-1, 1, 5))
    obs[2] = np.nan
    assert np.isnan(policy.gaussian(obs)).all()


def test_only_the_plain_actors_are_converted():
    from hpc_drake.baselines.composenet import ComposeNetActor, SkillTrunk

    class Scaled(GaussianActor):
        def forward(self, obs):
            mean, log_std = super().forward(obs)
            return 2 * mean, log_std

    assert numpy_policy(Scaled(3, 1, (4,))) is None
    assert numpy_policy(torch.nn.Linear(3, 2)) is None
    trunks = [SkillTrunk("reaching", get_task("reaching").features, (8,)),
              SkillTrunk("grasping", get_task("grasping").features, (8,))]
    composenet = ComposeNetActor(get_task("picking").features, 7, trunks, 8)
    assert numpy_policy(composenet) is None
    # the systems' adapter runs those through torch, as before
    run = policy_callable(composenet, GAUSSIAN, composenet.obs_dim, 7)
    obs = np.linspace(0, 1, composenet.obs_dim)
    mean, std = run(obs)
    np.testing.assert_allclose(np.concatenate([mean, std]), torch_outputs(composenet, obs), rtol=1e-6)
    scaled = Scaled(3, 1, (4,))
    np.testing.assert_allclose(policy_callable(scaled, GAUSSIAN, 3, 1)(np.ones(3))[0],
                               torch_outputs(scaled, np.ones(3))[:1], rtol=1e-6)


def test_the_systems_adapter_makes_the_numpy_twin_once():
    torch.manual_seed(0)
    actor = GaussianActor(6, 2, (8,))
    system = PrimitiveSystem(actor, 6, 2)
    assert isinstance(system._run, NumpyGaussianPolicy)
    assert isinstance(policy_callable(WeightActor(6, 3, (8,)), WEIGHTS, 6, 3), NumpyWeightsPolicy)
    with pytest.raises(ValueError, match="act_dim is 2, expected 3"):
        policy_callable(actor, GAUSSIAN, 6, 3)
    with pytest.raises(ValueError, match="policy kind"):
        policy_callable(actor, "mean", 6, 2)


# ---- the shipped policies: random observations around their normaliser, and real ones ---------
@pytest.fixture(scope="module")
def real_observations() -> np.ndarray:
    """The observations of one pick-and-place episode run by the shipped hierarchy (every
    shipped policy's features appear in it: reaching, grasping, lifting, carrying, releasing)."""
    if "pick_and_place" not in SHIPPED:
        pytest.skip("no shipped pick_and_place hierarchy")
    from hpc_drake.hierarchy import policy_tree

    tree = policy_tree("pick_and_place", "shipped")
    env = gym.make("hpc_drake/PickAndPlace-v0", mode="meta", primitives=tree, deterministic=True)
    observations = []
    obs, _ = env.reset(seed=100_000)
    for _ in range(200):
        observations.append(obs)
        obs, _, terminated, truncated, _ = env.step(tree.weights(obs).astype(np.float32))
        if terminated or truncated:
            break
    env.close()
    return np.array(observations)


def sieve(observations: np.ndarray, task: str) -> np.ndarray:
    """The task's own features out of pick_and_place observations."""
    slices = get_task("pick_and_place").feature_slices
    return np.concatenate([observations[:, slices[f]] for f in get_task(task).features], axis=1)


@pytest.mark.parametrize("task", SHIPPED)
def test_shipped_policies_match_torch_on_random_observations(task):
    module, _ = load_policy(default_checkpoint_dir(task))
    rng = np.random.default_rng(1)
    mean, std = module.normalizer.mean.double().numpy(), module.normalizer.std.double().numpy()
    assert_matches_torch(module, mean + std * rng.normal(0, 1, (200, module.obs_dim)))


@pytest.mark.parametrize("task", SHIPPED)
def test_shipped_policies_match_torch_on_real_observations(task, real_observations):
    module, _ = load_policy(default_checkpoint_dir(task))
    observations = sieve(real_observations, task)
    assert len(observations) >= 50
    assert_matches_torch(module, observations)
