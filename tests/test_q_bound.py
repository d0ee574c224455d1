"""The critic's Q against the bound from the returns seen: the picking divergence on a small case.

Picking's meta-critic diverged at the first grasps (Q 3.5e3 where no return exceeded 208):
features that are constant through the warm-up (touch, the box height) got a measured std
near 0, and the first touch put the normalised input 1e6 std away from anything seen. The
toy below has that shape; with the old floor (1e-6) its Q runs away, with the floor the
normaliser now applies it stays under the bound.
"""

import math

import numpy as np
import pytest
import torch

from hpc_drake.rl import networks
from hpc_drake.rl.meta_sac import MetaSAC, MetaSACConfig
from hpc_drake.rl.replay import ReplayBuffer
from hpc_drake.rl.sac import SAC, SACConfig
from hpc_drake.rl.trainer import max_return_to_go, q_upper_bound

GAMMA, N_STEP = 0.99, 3
SUCCESS = 200.0
UPDATES, HIDDEN, BATCH, LR = 600, [32, 32], 32, 1e-3


def test_max_return_to_go_by_hand():
    # returns-to-go of [1, 0, 10] at gamma 0.5: 1 + 0 + 2.5 = 3.5, 0 + 5 = 5, 10
    assert max_return_to_go([1.0, 0.0, 10.0], 0.5) == pytest.approx(10.0)
    assert max_return_to_go([4.0, -1.0, 2.0], 0.5) == pytest.approx(4.0 - 0.5 + 0.5)
    assert max_return_to_go([], 0.9) == -math.inf


def test_q_bound_by_hand():
    # G 10, alpha 0.5, H_max log 2, gamma 0.9, n 2: bonus 0.5 log 2 * 0.81 / 0.19
    assert q_upper_bound(10.0, 0.5, math.log(2), 0.9, 2) == pytest.approx(10.0 + 0.5 * math.log(2) * 0.81 / 0.19)
    assert q_upper_bound(10.0, 0.5, math.log(2), 1.0, 1) == math.inf


def test_max_entropy_of_each_agent():
    assert MetaSAC(3, 4, MetaSACConfig(hidden_sizes=[4])).max_entropy == pytest.approx(math.log(4))
    assert SAC(3, 7, SACConfig(hidden_sizes=[4])).max_entropy == pytest.approx(7 * math.log(2))


def _picking_like_run(seed: int = 0, updates: int = UPDATES) -> tuple[float, float]:
    """Meta-SAC on transitions shaped like picking's: a warm-up with touch and height constant at
    0, then grasps (touch 1, height up to 7 cm) ending in the success reward. Returns the
    largest Q estimate after the grasps appear and the bound from the returns in the buffer."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    agent = MetaSAC(3, 2, MetaSACConfig(hidden_sizes=HIDDEN, gamma=GAMMA, n_step=N_STEP, init_alpha=0.1,
                                            critic_lr=LR, actor_lr=LR))
    buffer = ReplayBuffer(3, 2, 10_000, n_step=N_STEP, gamma=GAMMA, seed=seed)

    def episode(grasp: bool):
        rewards = []
        for t in range(20):
            x = rng.uniform(-0.3, 0.3)
            lifted = grasp and t >= 10
            obs = [x, float(lifted), 0.007 * (t - 9) if lifted else 0.0]
            reward = SUCCESS if grasp and t == 19 else 0.1
            buffer.add(obs, rng.dirichlet([1, 1]), reward, [x, float(lifted), 0.0], grasp and t == 19, t == 19)
            rewards.append(reward)
        return max_return_to_go(rewards, GAMMA)

    best = max(episode(False) for _ in range(25))  # the warm-up: no touch, the box at rest
    agent.set_observation_statistics(*buffer.observation_statistics())
    best = max([best] + [episode(True) for _ in range(5)])  # the first grasps
    q_max = -math.inf
    for _ in range(updates):
        losses = agent.update(buffer.sample(BATCH))
        q_max = max(q_max, losses["q_max"])
    return q_max, q_upper_bound(best, agent.alpha, agent.max_entropy, GAMMA, N_STEP)


@pytest.mark.parametrize("seed", [0, 1])
def test_old_std_floor_reproduces_the_divergence(monkeypatch, seed):
    monkeypatch.setattr(networks, "MIN_OBSERVATION_STD", 1e-6)
    q_max, bound = _picking_like_run(seed, updates=300)
    assert q_max > 5 * bound  # measured: 22x and 117x


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_q_stays_under_the_bound_with_the_std_floor(seed):
    q_max, bound = _picking_like_run(seed)
    # under the bound, and learning the success's value (measured: 0.49-0.54 of the bound)
    assert 0.25 * bound < q_max <= 1.2 * bound
