"""Meta-SAC: simplex outputs, the categorical entropy, the critic target, learning a toy."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch

from hpc_drake.rl.meta_sac import MetaSAC, MetaSACConfig, categorical_entropy
from hpc_drake.rl.replay import ReplayBuffer

torch.set_num_threads(1)

try:
    from hpc_drake.composition import compose
except ImportError:  # a tiny stand-in: the paper's eq. (2) when every primitive covers every dim
    def compose(means, stds, weights, action_indices, action_dim, rule="hpc"):
        w = np.asarray(weights, float) / np.sum(weights)
        precision = sum(wi / np.square(s) for wi, s in zip(w, stds))
        mean = sum(wi * m / np.square(s) for wi, m, s in zip(w, means, stds)) / precision
        return mean, np.sqrt(1.0 / precision)


def test_weights_are_on_the_simplex():
    torch.manual_seed(0)
    agent = MetaSAC(5, 3, MetaSACConfig(hidden_sizes=[16], exploration_mix=0.3))
    obs = np.random.default_rng(0).normal(size=(20, 5)) * 10
    for deterministic in (True, False):
        w = agent.act(obs, deterministic=deterministic)
        assert w.shape == (20, 3) and np.all(w >= 0) and np.allclose(w.sum(-1), 1, atol=1e-6)
    w = agent.random_action(np.random.default_rng(1))
    assert w.shape == (3,) and np.all(w >= 0) and math.isclose(w.sum(), 1, abs_tol=1e-6)


def test_categorical_entropy_by_hand():
    w = torch.tensor([[0.5, 0.5], [1.0, 0.0], [0.2, 0.8]])
    expected = [math.log(2), 0.0, -(0.2 * math.log(0.2) + 0.8 * math.log(0.8))]
    assert torch.allclose(categorical_entropy(w), torch.tensor(expected), atol=1e-6)
    w = torch.tensor([0.0, 1.0], requires_grad=True)  # 0 log 0 = 0, and a finite gradient
    categorical_entropy(w).backward()
    assert torch.isfinite(w.grad).all()


def test_default_target_entropy_is_a_fraction_of_log_p():
    assert MetaSAC(2, 4, MetaSACConfig(hidden_sizes=[8])).target_entropy == pytest.approx(0.3 * math.log(4))
    assert MetaSAC(2, 4, MetaSACConfig(hidden_sizes=[8], target_entropy=0.1)).target_entropy == 0.1


def test_critic_target_includes_the_weight_entropy():
    """Tiny case by hand: Q = Q' = 0, w(s) = (0.25, 0.75) everywhere, alpha = 0.5, gamma = 0.9."""
    agent = MetaSAC(1, 2, MetaSACConfig(hidden_sizes=[4], init_alpha=0.5))
    with torch.no_grad():
        for net in (agent.critic, agent.critic_target):
            for p in net.parameters():
                p.zero_()
        last = agent.actor.body[-1]
        last.weight.zero_()
        last.bias.copy_(torch.log(torch.tensor([0.25, 0.75])))
    entropy = -(0.25 * math.log(0.25) + 0.75 * math.log(0.75))
    batch = {"obs": torch.zeros(2, 1), "action": torch.tensor([[0.5, 0.5], [0.1, 0.9]]),
             "reward": torch.tensor([1.0, 2.0]), "next_obs": torch.ones(2, 1),
             "done": torch.tensor([0.0, 1.0]), "discount": torch.tensor([0.9, 0.9])}
    y = [1.0 + 0.9 * (0.0 + 0.5 * entropy), 2.0]  # the terminal transition has no bootstrap
    losses = agent.update(batch)
    # critic loss = 1/2 sum over the twins of mean (Q - y)^2 with Q = 0
    assert losses["critic_loss"] == pytest.approx(np.mean(np.square(y)), rel=1e-6)
    assert losses["entropy"] == pytest.approx(entropy, rel=1e-6)
    # actor loss -(Q + alpha H): Q ~ 0, the critic has moved by one Adam step (lr 3e-4) before it
    assert losses["actor_loss"] == pytest.approx(-0.5 * entropy, abs=1e-3)


class TwoPrimitives(gym.Env):
    """Meta-mode toy: the action is weights over two fixed 1-D Gaussian primitives (means
    -1 and +1 pre-tanh, std 0.3), composed by eq. (2) and sampled by the env. The context
    (+1 or -1, in the observation) says which primitive's action is rewarded."""

    observation_space = gym.spaces.Box(-1, 1, (1,), np.float32)
    action_space = gym.spaces.Box(0, 1, (2,), np.float32)
    means, stds = [np.array([1.0]), np.array([-1.0])], [np.array([0.3]), np.array([0.3])]

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.context = self.np_random.choice([-1.0, 1.0])
        return np.array([self.context], np.float32), {}

    def step(self, weights):
        mean, std = compose(self.means, self.stds, weights, [[0], [0]], 1)
        action = np.tanh(mean + std * self.np_random.normal(size=1))[0]
        reward = -(action - math.tanh(self.context)) ** 2  # context +1: primitive 0 is right
        return np.array([self.context], np.float32), reward, True, False, {"is_success": reward > -0.05}


def test_meta_sac_learns_to_weigh_the_right_primitive():
    torch.manual_seed(0)
    env, rng = TwoPrimitives(), np.random.default_rng(0)
    config = MetaSACConfig(hidden_sizes=[32, 32], batch_size=64, actor_lr=3e-3, critic_lr=3e-3,
                           alpha_lr=3e-3, warmup_steps=200)
    agent = MetaSAC(1, 2, config)
    buf = ReplayBuffer(1, 2, 10_000, seed=0)
    for t in range(1200):
        obs, _ = env.reset(seed=t)
        w = agent.random_action(rng) if t < config.warmup_steps else agent.act(obs)
        next_obs, reward, terminated, truncated, _ = env.step(w)
        buf.add(obs, w, reward, next_obs, terminated, truncated)
        if t >= config.warmup_steps:
            agent.update(buf.sample(64))
    w_plus, w_minus = agent.act(np.array([[1.0], [-1.0]], np.float32), deterministic=True)
    assert w_plus[0] > 0.8 and w_minus[1] > 0.8, (w_plus, w_minus)
