"""SAC: squashed-Gaussian log-prob, replay buffer (wrap-around, n-step), learning a bandit."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch

from hpc_drake.rl.replay import FIELDS, ReplayBuffer
from hpc_drake.rl.sac import (
    SAC,
    SACConfig,
    squashed_gaussian_log_prob,
    squashed_gaussian_sample,
    tanh_log_det_jacobian,
)

torch.set_num_threads(1)


# -- log-prob of a = tanh(u), u ~ N(mean, std) ------------------------------------------
def test_log_det_jacobian_matches_direct_formula():
    u = torch.linspace(-5, 5, 101, dtype=torch.float64)
    direct = torch.log(1 - torch.tanh(u) ** 2)
    assert torch.allclose(tanh_log_det_jacobian(u), direct, atol=1e-9)


def test_log_prob_is_the_change_of_variables_density():
    mean, log_std = torch.tensor([[0.3]], dtype=torch.float64), torch.tensor([[math.log(0.7)]], dtype=torch.float64)
    u = torch.tensor([[-1.2], [0.0], [0.9]], dtype=torch.float64)
    a = torch.tanh(u)
    gauss = torch.distributions.Normal(0.3, 0.7).log_prob(u)
    expected = (gauss - torch.log(1 - a**2)).squeeze(-1)  # p_a(a) = N(atanh a) / (1 - a^2)
    assert torch.allclose(squashed_gaussian_log_prob(mean, log_std, u), expected, atol=1e-10)


def test_density_integrates_to_one_and_matches_monte_carlo():
    mean, log_std = torch.tensor([0.4], dtype=torch.float64), torch.tensor([math.log(0.8)], dtype=torch.float64)
    a = torch.linspace(-1 + 1e-7, 1 - 1e-7, 200_001, dtype=torch.float64)
    density = squashed_gaussian_log_prob(mean, log_std, torch.atanh(a).unsqueeze(-1)).exp()
    assert torch.trapezoid(density, a).item() == pytest.approx(1.0, abs=1e-3)
    # P(a < 0.5) from the density vs from samples
    cdf = torch.trapezoid(density[a < 0.5], a[a < 0.5]).item()
    torch.manual_seed(0)
    samples, log_p = squashed_gaussian_sample(mean.expand(200_000, 1), log_std.expand(200_000, 1))
    assert (samples < 0.5).double().mean().item() == pytest.approx(cdf, abs=5e-3)
    # the sampler's log-prob is the density at its sample
    u = torch.atanh(samples[:5].clamp(-1 + 1e-12, 1 - 1e-12))
    assert torch.allclose(log_p[:5], squashed_gaussian_log_prob(mean, log_std, u), atol=1e-6)


def test_no_nan_at_the_bounds():
    mean = torch.tensor([[30.0, -30.0, 8.0, -8.0]], requires_grad=True)
    log_std = torch.full((1, 4), -5.0, requires_grad=True)
    action, log_p = squashed_gaussian_sample(mean, log_std)
    assert torch.all(action.abs() <= 1) and torch.all(action[0, :2].abs() == 1)  # saturated in float32
    assert torch.isfinite(log_p).all()
    log_p.sum().backward()
    assert torch.isfinite(mean.grad).all() and torch.isfinite(log_std.grad).all()
    u = torch.tensor([[-100.0, -20.0, 20.0, 100.0]])
    assert torch.isfinite(squashed_gaussian_log_prob(torch.zeros(1, 4), torch.zeros(1, 4), u)).all()


# -- replay buffer -----------------------------------------------------------------------
def test_replay_wraps_around_and_samples_shapes():
    buf = ReplayBuffer(obs_dim=2, act_dim=3, capacity=5, seed=0)
    for t in range(7):
        buf.add([t, t], [t] * 3, float(t), [t + 1, t + 1], terminated=False, truncated=False)
    assert len(buf) == 5 and buf.ptr == 2
    assert sorted(buf.reward.tolist()) == [2, 3, 4, 5, 6]  # 0 and 1 were overwritten
    assert buf.reward[0] == 5 and buf.reward[1] == 6
    batch = buf.sample(8)
    assert batch["obs"].shape == (8, 2) and batch["action"].shape == (8, 3) and batch["next_obs"].shape == (8, 2)
    for key in ("reward", "done", "discount"):
        assert batch[key].shape == (8,) and batch[key].dtype == torch.float32
    assert torch.all(batch["next_obs"] == batch["obs"] + 1)


def test_replay_sampling_is_seeded_and_restored_by_state_dict():
    a, b = ReplayBuffer(1, 1, 10, seed=3), ReplayBuffer(1, 1, 10, seed=3)
    for buf in (a, b):
        for t in range(6):
            buf.add([t], [0], t, [t + 1], False, t == 5)
    assert torch.equal(a.sample(4)["reward"], b.sample(4)["reward"])
    c = ReplayBuffer(1, 1, 10, seed=99)
    c.load_state_dict(a.state_dict())
    assert torch.equal(c.sample(16)["obs"], a.sample(16)["obs"])


def test_replay_state_for_checkpoints_views_the_buffer_and_round_trips_through_a_file(tmp_path):
    buf = ReplayBuffer(3, 2, 10, seed=0)
    for t in range(7):
        buf.add([t, -t, 2 * t], [t, 1], float(t), [t + 1, 0, 0], False, t == 6)
    viewed = buf.state_dict(copy=False)["data"]
    # no copy: the tensors are the buffer's own memory, the first `size` rows of it
    assert all(isinstance(v, torch.Tensor) for v in viewed.values())
    assert np.shares_memory(viewed["obs"].numpy(), buf.obs) and viewed["obs"].shape == (7, 3)
    copied = buf.state_dict()["data"]
    assert not np.shares_memory(copied["obs"], buf.obs)
    # the trainer's file (tensors, read back memory-mapped) and the older one (numpy arrays) restore alike
    torch.save({"buffer": buf.state_dict(copy=False)}, tmp_path / "tensors.pt")
    torch.save({"buffer": buf.state_dict()}, tmp_path / "arrays.pt")
    for name in ("tensors.pt", "arrays.pt"):
        state = torch.load(tmp_path / name, map_location="cpu", weights_only=False, mmap=True)
        restored = ReplayBuffer(3, 2, 10, seed=5)
        restored.load_state_dict(state["buffer"])
        for field in FIELDS:
            np.testing.assert_array_equal(getattr(restored, field), getattr(buf, field))
        assert restored.rng.bit_generator.state == buf.rng.bit_generator.state
        assert (restored.ptr, restored.size) == (buf.ptr, buf.size)


def _three_step_episode(buf, end):
    # rewards 1, 2, 3, 4; observations 0..4; the 4th step ends the episode
    for t in range(4):
        buf.add([t], [0], t + 1.0, [t + 1], terminated=(end == "terminated" and t == 3),
                truncated=(end == "truncated" and t == 3))


@pytest.mark.parametrize("end", ["truncated", "terminated"])
def test_n_step_returns_by_hand(end):
    g = 0.5
    buf = ReplayBuffer(1, 1, 100, n_step=3, gamma=g, seed=0)
    _three_step_episode(buf, end)
    assert len(buf) == 4
    order = np.argsort(buf.obs[:4, 0])
    reward, next_obs = buf.reward[order], buf.next_obs[order, 0]
    done, discount = buf.done[order], buf.discount[order]
    np.testing.assert_allclose(reward, [1 + g * 2 + g**2 * 3, 2 + g * 3 + g**2 * 4, 3 + g * 4, 4])
    np.testing.assert_array_equal(next_obs, [3, 4, 4, 4])
    np.testing.assert_allclose(discount, [g**3, g**3, g**2, g])
    # truncation bootstraps from the last obs; termination does not (the first transition
    # ends at s3, before the episode's end, so it always bootstraps)
    np.testing.assert_array_equal(done, [0, 0, 0, 0] if end == "truncated" else [0, 1, 1, 1])


def test_one_step_buffer_keeps_gamma_and_done_flags():
    buf = ReplayBuffer(1, 1, 10, gamma=0.9, seed=0)
    buf.add([0], [0], 1.0, [1], terminated=True, truncated=False)
    buf.add([1], [0], 1.0, [2], terminated=False, truncated=True)
    assert buf.done[:2].tolist() == [1, 0] and np.allclose(buf.discount[:2], 0.9)


# -- the agent -----------------------------------------------------------------------------
def test_target_critics_follow_by_polyak_averaging():
    torch.manual_seed(0)
    agent = SAC(3, 2, SACConfig(hidden_sizes=[16], batch_size=8, tau=0.1))
    before = [p.detach().clone() for p in agent.critic_target.parameters()]
    batch = {"obs": torch.randn(8, 3), "action": torch.rand(8, 2) * 2 - 1, "reward": torch.randn(8),
             "next_obs": torch.randn(8, 3), "done": torch.zeros(8), "discount": torch.full((8,), 0.99)}
    losses = agent.update(batch)
    assert all(math.isfinite(v) for v in losses.values())
    for old, target, online in zip(before, agent.critic_target.parameters(), agent.critic.parameters()):
        assert torch.allclose(target, 0.9 * old + 0.1 * online, atol=1e-6)


def test_state_dict_round_trip_continues_identically():
    torch.manual_seed(0)
    config = SACConfig(hidden_sizes=[16], batch_size=8)
    a, b = SAC(3, 1, config), SAC(3, 1, config)
    batch = {"obs": torch.randn(8, 3), "action": torch.rand(8, 1), "reward": torch.randn(8),
             "next_obs": torch.randn(8, 3), "done": torch.zeros(8), "discount": torch.full((8,), 0.99)}
    a.update(batch)
    b.load_state_dict(a.state_dict())
    torch.manual_seed(1)
    la = a.update(batch)
    torch.manual_seed(1)
    lb = b.update(batch)
    assert la == lb
    for pa, pb in zip(a.actor.parameters(), b.actor.parameters()):
        assert torch.equal(pa, pb)
    assert a.alpha == b.alpha



def _reference_update():
    """benchmarks/learner_speed.py's copy of SAC.update before its rewrite (a2c0933)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "learner_speed.py"
    spec = importlib.util.spec_from_file_location("learner_speed", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.reference_update


@pytest.mark.parametrize("kind", ["sac", "meta_sac", "fixed_alpha"])
def test_update_is_bit_identical_to_the_update_before_its_rewrite(kind):
    """Same operations in the same order (gradients handed to the fused Adam kernel directly,
    the logged scalars converted at once): parameters, optimiser state and losses equal to the
    last bit after 20 updates from the same seed."""
    from hpc_drake.rl.meta_sac import MetaSAC, MetaSACConfig

    reference_update = _reference_update()
    act_dim = 3

    def make():
        torch.manual_seed(0)
        if kind == "meta_sac":
            agent = MetaSAC(5, act_dim, MetaSACConfig(hidden_sizes=[32, 32], batch_size=64))
        else:
            agent = SAC(5, act_dim, SACConfig(hidden_sizes=[32, 32], batch_size=64, learn_alpha=kind == "sac"))
        agent.set_observation_statistics(np.linspace(-1, 1, 5), np.linspace(0.5, 2, 5))
        return agent

    ours, before = make(), make()
    rng = np.random.default_rng(0)
    for n in range(20):
        action = rng.dirichlet(np.ones(act_dim), 64) if kind == "meta_sac" else rng.uniform(-1, 1, (64, act_dim))
        batch = {"obs": rng.normal(size=(64, 5)), "action": action, "reward": rng.normal(size=64),
                 "next_obs": rng.normal(size=(64, 5)), "done": rng.integers(0, 2, 64), "discount": np.full(64, 0.99)}
        batch = {k: torch.as_tensor(v, dtype=torch.float32) for k, v in batch.items()}
        torch.manual_seed(n)
        losses = ours.update(batch)
        torch.manual_seed(n)
        assert losses == reference_update(before, batch)
    assert ("alpha_loss" in losses) == (kind != "fixed_alpha")
    for a, b in ((ours.actor, before.actor), (ours.critic, before.critic), (ours.critic_target, before.critic_target)):
        for (name, pa), pb in zip(a.state_dict().items(), b.state_dict().values()):
            assert torch.equal(pa, pb), name
    assert torch.equal(ours.log_alpha, before.log_alpha)
    for opt_a, opt_b in ((ours.critic_opt, before.critic_opt), (ours.actor_opt, before.actor_opt)):
        for state_a, state_b in zip(opt_a.state.values(), opt_b.state.values()):
            assert all(torch.equal(state_a[k], state_b[k]) for k in ("step", "exp_avg", "exp_avg_sq"))
    assert ours.updates == before.updates == 20

def test_observation_statistics_reach_actor_and_critics():
    agent = SAC(2, 1, SACConfig(hidden_sizes=[8]))
    agent.set_observation_statistics([1.0, -2.0], [2.0, 0.5])
    for net in (agent.actor, agent.critic, agent.critic_target):
        assert torch.equal(net.normalizer.mean, torch.tensor([1.0, -2.0]))
        assert torch.equal(net.normalizer.std, torch.tensor([2.0, 0.5]))


class Bandit(gym.Env):
    """One-step continuous bandit: reward -(a - 0.6)^2; random actions average about -0.69."""

    observation_space = gym.spaces.Box(-1, 1, (1,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.ones(1, np.float32), {}

    def step(self, action):
        return np.ones(1, np.float32), -float((action[0] - 0.6) ** 2), True, False, {}


def test_sac_learns_a_bandit_within_seconds():
    torch.manual_seed(0)
    env, rng = Bandit(), np.random.default_rng(0)
    agent = SAC(1, 1, SACConfig(hidden_sizes=[32, 32], batch_size=64, actor_lr=3e-3, critic_lr=3e-3,
                                alpha_lr=3e-3, warmup_steps=100))
    buf = ReplayBuffer(1, 1, 10_000, seed=0)
    random_return = np.mean([env.step(agent.random_action(rng))[1] for _ in range(1000)])
    obs, _ = env.reset(seed=0)
    for t in range(800):
        action = agent.random_action(rng) if t < 100 else agent.act(obs)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        buf.add(obs, action, reward, next_obs, terminated, truncated)
        if t >= 100:
            agent.update(buf.sample(64))
    greedy = agent.act(obs, deterministic=True)
    assert random_return < -0.5
    assert env.step(greedy)[1] > -0.02, greedy  # within ~0.14 of the best action
