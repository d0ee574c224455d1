"""One SAC gradient step: ours against stable-baselines3's, and against our update before its rewrite.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/learner_speed.py [--rounds 7] [--steps 30] [--humanoid]
        [--compiled]

Cases, networks [256, 256], batch 256, one thread:
  flat    SAC at obs 20 / action 7 (a level-1 skill's sizes; issue 18's comparison)
  picking meta-SAC built as the trainer builds it from training/configs/picking.toml (n_step 3,
          normalised observations), observation and action sizes read from its env (23 / 2)
  humanoid (--humanoid) the humanoid primitives' SAC from training/configs/humanoid_run.toml, at
          its env's sizes (348 / 17): their training runs spend nearly all their time here
Contenders, each timed as one update on a freshly sampled batch (SB3's `train` samples its own
buffer too):
  ours    SAC.update as it is
  before  the update as it was at a2c0933 (`reference_update` below: loss.backward() into .grad,
          zero_grad, optimizer.step(), each logged scalar its own .item()); the same operations
          in the same order otherwise: tests/test_sac.py checks that both give bit-identical
          parameters and losses
  compiled (--compiled) ours with the actor and both critics torch.compile'd (inductor, static shapes)
  sb3     stable-baselines3's SAC.train(gradient_steps=1) on an env of the same sizes (plain
          SAC: at picking's sizes it stands for the same network sizes only), when installed
          (pip install stable-baselines3; it is the `bench` extra)
The machine may be shared: the contenders run in alternating rounds in this one process, and
each round's figure is this process's CPU time per step; medians and minima over the rounds,
and ratios of the medians.

Also printed: one 256 x 256 x 256 matrix product on this core. A step needs 16 of them
whoever computes it (the hidden layers at batch 256: the target's actor and twin critics 3, the
critic loss's forward and backward 6, the actor loss's actor, critics and backward 7), which
bounds the step from below.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hpc_drake.rl.replay import ReplayBuffer  # noqa: E402
from hpc_drake.rl.sac import SAC, SACConfig  # noqa: E402

PICKING_CONFIG = ROOT / "training" / "configs" / "picking.toml"
HUMANOID_CONFIG = ROOT / "training" / "configs" / "humanoid_run.toml"


# -- our update before its rewrite (the same maths; see the module docstring) ----------------
def _reference_q(critic, obs, action):
    x = torch.cat([critic.normalizer(obs), action], dim=-1)
    x = x.unsqueeze(0).expand(critic.ensemble, *x.shape)
    for layer in critic.body:
        x = torch.baddbmm(layer.bias, x, layer.weight) if hasattr(layer, "weight") else layer(x)
    return x.squeeze(-1)


def reference_update(agent: SAC, batch: dict) -> dict[str, float]:
    """SAC.update as of commit a2c0933, on the agent's own networks and optimizers."""
    obs, action, reward, next_obs, done, discount = (
        torch.as_tensor(batch[k]) for k in ("obs", "action", "reward", "next_obs", "done", "discount")
    )
    alpha = agent.log_alpha.detach().exp()
    with torch.no_grad():
        next_action, next_entropy = agent._act_with_entropy(next_obs)
        next_q = _reference_q(agent.critic_target, next_obs, next_action).min(0).values
        target = reward + discount * (1.0 - done) * (next_q + alpha * next_entropy)
    q = _reference_q(agent.critic, obs, action)
    critic_loss = 0.5 * (q - target).square().mean(1).sum()
    agent.critic_opt.zero_grad(set_to_none=True)
    critic_loss.backward()
    agent.critic_opt.step()

    new_action, entropy = agent._act_with_entropy(obs)
    q_new = _reference_q(agent.critic, obs, new_action).min(0).values
    actor_loss = -(q_new + alpha * entropy).mean()
    agent.actor_opt.zero_grad(set_to_none=True)
    actor_loss.backward(inputs=agent._actor_params)
    agent.actor_opt.step()

    entropy = entropy.detach()
    losses = {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item()}
    if agent.config.learn_alpha:
        alpha_loss = (agent.log_alpha * (entropy - agent.target_entropy)).mean()
        agent.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        agent.alpha_opt.step()
        losses["alpha_loss"] = alpha_loss.item()
    with torch.no_grad():
        torch._foreach_lerp_(agent._target_params, agent._critic_params, agent.config.tau)
    agent.updates += 1
    losses.update(alpha=float(alpha), entropy=entropy.mean().item(), q=q.mean().item(),
                  q_max=q.min(0).values.max().item())
    return losses


# -- the cases ---------------------------------------------------------------------------
def _filled_buffer(obs_dim: int, act_dim: int, n_step: int, simplex: bool) -> ReplayBuffer:
    buffer = ReplayBuffer(obs_dim, act_dim, 10_000, n_step=n_step, seed=0)
    rng = np.random.default_rng(0)
    for i in range(5_000):
        action = rng.dirichlet(np.ones(act_dim)) if simplex else rng.uniform(-1, 1, act_dim)
        buffer.add(rng.normal(size=obs_dim), action, rng.normal(), rng.normal(size=obs_dim), False, i % 200 == 199)
    return buffer


def _ours(make_agent, buffer: ReplayBuffer, before: bool, compiled: bool = False):
    agent = make_agent()
    if agent.config.normalize_obs:
        agent.set_observation_statistics(*buffer.observation_statistics())
    if compiled:  # the same update over torch.compile'd networks (inductor; compiled at the first steps)
        for name in ("actor", "critic", "critic_target"):
            setattr(agent, name, torch.compile(getattr(agent, name), dynamic=False))
    if before:
        return lambda: reference_update(agent, buffer.sample(256))
    return lambda: agent.update(buffer.sample(256))


def _contenders(make_agent, buffer: ReplayBuffer, obs_dim: int, act_dim: int, compiled: bool) -> dict:
    fns = {"ours": _ours(make_agent, buffer, False), "before": _ours(make_agent, buffer, True),
           "sb3": _sb3(obs_dim, act_dim)}
    if compiled:
        fns["compiled"] = _ours(make_agent, buffer, False, compiled=True)
    return fns


def _sb3(obs_dim: int, act_dim: int):
    try:
        import gymnasium as gym
        from stable_baselines3 import SAC as SB3SAC
    except ImportError:
        return None

    class Sizes(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (act_dim,), np.float32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return self.np_random.normal(size=obs_dim).astype(np.float32), {}

        def step(self, action):
            obs = self.np_random.normal(size=obs_dim).astype(np.float32)
            return obs, float(self.np_random.normal()), False, False, {}

    model = SB3SAC("MlpPolicy", Sizes(), policy_kwargs=dict(net_arch=[256, 256]), batch_size=256,
                   learning_starts=1_000, seed=0, device="cpu", verbose=0)
    model.learn(1_000)  # fills its buffer and sets up its logger, no gradient steps yet
    return lambda: model.train(gradient_steps=1, batch_size=256)


def _config_case(path: Path, simplex: bool, compiled: bool) -> tuple[str, dict]:
    """A trainer-built agent of this config at its env's sizes: (sizes label, contenders)."""
    from hpc_drake.rl.config import load_config
    from hpc_drake.rl.envutil import box_dim, make_env
    from hpc_drake.rl.trainer import make_agent

    config = load_config(path)
    env = make_env(config.env.id, config.env.kwargs)
    obs_dim = box_dim(env.observation_space, "observation", config.env.id)
    act_dim = box_dim(env.action_space, "action", config.env.id)
    env.close()
    buffer = _filled_buffer(obs_dim, act_dim, config.algo.n_step, simplex=simplex)
    make = lambda: make_agent(config, obs_dim, act_dim)  # noqa: E731
    return f"obs {obs_dim} / act {act_dim}", _contenders(make, buffer, obs_dim, act_dim, compiled)


def cases(humanoid: bool = False, compiled: bool = False) -> dict[str, dict]:
    """case -> {contender: a function running one gradient step}; humanoid: also the humanoid
    primitives' SAC (training/configs/humanoid_run.toml), whose training runs are all update;
    compiled: also our update over torch.compile'd networks."""
    out = {}
    flat = _filled_buffer(20, 7, 1, simplex=False)
    make_flat = lambda: SAC(20, 7, SACConfig(hidden_sizes=[256, 256], batch_size=256))  # noqa: E731
    out["flat SAC, obs 20 / act 7"] = _contenders(make_flat, flat, 20, 7, compiled)

    sizes, fns = _config_case(PICKING_CONFIG, simplex=True, compiled=compiled)
    out[f"picking meta-SAC, {sizes}"] = fns
    if humanoid:
        sizes, fns = _config_case(HUMANOID_CONFIG, simplex=False, compiled=compiled)
        out[f"humanoid SAC, {sizes}"] = fns
    return {case: {k: f for k, f in fns.items() if f is not None} for case, fns in out.items()}


def _cpu_ms(step, n: int) -> float:
    start = time.process_time()
    for _ in range(n):
        step()
    return (time.process_time() - start) / n * 1e3


def measure(rounds: int = 7, steps: int = 30, humanoid: bool = False,
            compiled: bool = False) -> list[tuple[str, dict[str, float]]]:
    """(case, {contender: median ms}) after printing each case's rounds."""
    torch.set_num_threads(1)
    results = []
    for case, fns in cases(humanoid, compiled).items():
        for f in fns.values():
            _cpu_ms(f, 10)  # warm up (and Adam's state)
        times = {k: [] for k in fns}
        for _ in range(rounds):
            for name, f in fns.items():
                times[name].append(_cpu_ms(f, steps))
        med = {k: statistics.median(v) for k, v in times.items()}
        print(f"{case}:")
        for name, v in times.items():
            print(f"  {name:>6}: median {med[name]:6.2f} ms, min {min(v):6.2f} ms")
        ratios = [f"ours / before = {med['ours'] / med['before']:.2f}"]
        if "compiled" in med:
            ratios.append(f"compiled / ours = {med['compiled'] / med['ours']:.2f}")
        if "sb3" in med:
            ratios.append(f"ours / sb3 = {med['ours'] / med['sb3']:.2f} (goal <= 0.5), "
                          f"before / sb3 = {med['before'] / med['sb3']:.2f}")
        else:
            ratios.append("stable-baselines3 not installed")
        print("  " + "; ".join(ratios), flush=True)
        results.append((case, med))
    return results


def matmul_ms(repeats: int = 200) -> float:
    """CPU ms of one 256 x 256 x 256 float32 matrix product on one thread (the best of 5 runs)."""
    torch.set_num_threads(1)
    a, b = torch.randn(256, 256), torch.randn(256, 256)
    runs = []
    for _ in range(5):
        runs.append(_cpu_ms(lambda: a @ b, repeats))
    return min(runs)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--steps", type=int, default=30, help="gradient steps per contender and round")
    parser.add_argument("--humanoid", action="store_true",
                        help="also the humanoid primitives' SAC (obs 348 / act 17, humanoid_run.toml)")
    parser.add_argument("--compiled", action="store_true",
                        help="also our update over torch.compile'd networks (about 30 s to compile a case)")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; torch {torch.__version__}, one thread")
    ms = matmul_ms()
    print(f"one 256 x 256 x 256 matrix product: {ms:.2f} ms ({2 * 256**3 / ms / 1e6:.0f} GFLOP/s); "
          f"the 16 of a gradient step: {16 * ms:.1f} ms")
    measure(args.rounds, args.steps, args.humanoid, args.compiled)
    return 0


if __name__ == "__main__":
    sys.exit(main())
