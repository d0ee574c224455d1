"""Our SAC on Pendulum-v1: learning at 20k steps and the cost of one gradient step.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/sac_pendulum.py            # both parts
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/sac_pendulum.py --grad-only
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/sac_pendulum.py --learn-only

Learning: training/configs/pendulum_sac.toml (the RL-zoo hyperparameters with which
stable-baselines3 reports about -157 at 20k steps), through the real trainer; prints the
mean return of the last 10 training episodes and of a 10-episode deterministic evaluation.

Gradient step: networks [256, 256], batch 256, one thread, 3-D obs / 1-D action, timed in
alternating rounds beside stable-baselines3's SAC on the same sizes when it is installed
(pip install stable-baselines3; skipped otherwise). The machine may be shared: the median
and the minimum (least disturbed) of the rounds are reported.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hpc_drake.rl.replay import ReplayBuffer  # noqa: E402
from hpc_drake.rl.sac import SAC, SACConfig  # noqa: E402

CONFIG = ROOT / "training" / "configs" / "pendulum_sac.toml"


def _ours_step_fn():
    agent = SAC(3, 1, SACConfig(hidden_sizes=[256, 256], batch_size=256))
    buffer = ReplayBuffer(3, 1, 10_000, seed=0)
    rng = np.random.default_rng(0)
    for i in range(5_000):
        buffer.add(rng.normal(size=3), rng.uniform(-1, 1, 1), rng.normal(), rng.normal(size=3), False, i % 200 == 199)
    return lambda: agent.update(buffer.sample(256))


def _sb3_step_fn():
    try:
        import gymnasium as gym
        from stable_baselines3 import SAC as SB3SAC
    except ImportError:
        return None
    model = SB3SAC(
        "MlpPolicy", gym.make("Pendulum-v1"), policy_kwargs=dict(net_arch=[256, 256]),
        batch_size=256, learning_starts=0, seed=0, device="cpu", verbose=0,
    )
    model.learn(1_000)  # fills its buffer and sets up its logger
    return lambda: model.train(gradient_steps=1, batch_size=256)


def _time(step, n: int) -> float:
    start = time.perf_counter()
    for _ in range(n):
        step()
    return (time.perf_counter() - start) / n * 1e3


def gradient_step_benchmark(rounds: int = 9, steps: int = 200) -> None:
    torch.set_num_threads(1)
    contenders = {"ours": _ours_step_fn(), "sb3": _sb3_step_fn()}
    contenders = {k: f for k, f in contenders.items() if f is not None}
    if "sb3" not in contenders:
        print("stable-baselines3 not installed: timing ours only")
    for f in contenders.values():
        _time(f, 30)  # warm up
    times = {k: [] for k in contenders}
    for _ in range(rounds):
        for name, f in contenders.items():
            times[name].append(_time(f, steps))
    med = {k: statistics.median(v) for k, v in times.items()}
    best = {k: min(v) for k, v in times.items()}
    for name, v in times.items():
        print(f"gradient step {name:>4}: median {med[name]:.2f} ms, min {best[name]:.2f} ms"
              f"  (rounds: {', '.join(f'{x:.2f}' for x in v)})")
    if "sb3" in med:
        print(f"ours / sb3 = {med['ours'] / med['sb3']:.2f} (medians), {best['ours'] / best['sb3']:.2f} (minima)"
              "  (target <= 0.8)")


def learning_benchmark(steps: int, seed: int) -> None:
    from hpc_drake.rl.config import load_config
    from hpc_drake.rl.trainer import Trainer

    config = load_config(CONFIG)
    config.train.total_steps, config.train.seed = steps, seed
    config.train.progress = False
    with tempfile.TemporaryDirectory() as tmp:
        config.train.out_dir = tmp
        start = time.perf_counter()
        result = Trainer(config).train()
        elapsed = time.perf_counter() - start
        with open(Path(tmp) / "progress.csv") as f:
            returns = [float(row["episode_return"]) for row in csv.DictReader(f)]
    last = returns[-10:]
    print(f"SAC Pendulum-v1, {steps} steps, seed {seed}: {elapsed:.0f} s wall")
    print(f"  mean return of the last 10 training episodes: {np.mean(last):.1f}  ({', '.join(f'{r:.0f}' for r in last)})")
    evaluation = result.get("final_evaluation") or {}
    if evaluation:
        print(f"  deterministic evaluation ({evaluation['episodes']} episodes): mean return {evaluation['mean_return']:.1f}")
    print("  reference: stable-baselines3 (RL zoo) about -157 at 20k steps; target >= -200")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--grad-only", action="store_true")
    parser.add_argument("--learn-only", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if not args.learn_only:
        gradient_step_benchmark()
    if not args.grad_only:
        learning_benchmark(args.steps, args.seed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
