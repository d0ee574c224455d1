"""Steps per second of the half-cheetah envs (random actions, resets included). Single thread.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/cheetah_env_speed.py [--steps 2000]
        [--time-step 0.0025] [--envs walk,run,jog,jog-meta]

Per env: env steps per CPU second (process time; the machine is shared, so wall time is
printed too) and the simulated-time factor. flat: uniform random actions in [-1, 1]^6;
jog-meta: CheetahJog-v0 in meta mode over the placeholder primitives, uniform random weights,
sampled composed actions (what meta-SAC's warm-up runs). One env step = 50 ms simulated; the
episodes never terminate, so resets come every 1000 steps (`--episode` shortens them). The
env loop is humanoid_env_speed.py's (`measure`).

`--sac`: also the CPU cost of one SAC gradient step at the configs' sizes (obs 17 or 2-D
weights' meta obs 17, action 6, networks [256, 256], batch 256, one thread) and the training
rate it gives with the env: steps/s = 1 / (env step + updates_per_step x gradient step), at the
configs' updates_per_step (cheetah_run/walk/jog_flat 1.0, cheetah_jog 0.5).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

import hpc_drake  # noqa: E402,F401
from hpc_drake.cheetah.model import DEFAULT_TIME_STEP  # noqa: E402
from hpc_drake.cheetah.tasks import MAX_EPISODE_STEPS, POLICY_PERIOD  # noqa: E402
from humanoid_env_speed import measure, speed_envs  # noqa: E402  (the humanoid's loop)

ENVS = speed_envs("Cheetah")


def gradient_step_cpu_s(obs_dim: int, act_dim: int, steps: int = 200) -> float:
    """CPU seconds of one SAC update at the configs' sizes (the median of 5 rounds)."""
    import statistics

    import torch

    from hpc_drake.rl.replay import ReplayBuffer
    from hpc_drake.rl.sac import SAC, SACConfig

    torch.set_num_threads(1)
    agent = SAC(obs_dim, act_dim, SACConfig(hidden_sizes=[256, 256], batch_size=256))
    buffer = ReplayBuffer(obs_dim, act_dim, 10_000, seed=0)
    rng = np.random.default_rng(0)
    for i in range(5_000):
        buffer.add(rng.normal(size=obs_dim), rng.uniform(-1, 1, act_dim), rng.normal(), rng.normal(size=obs_dim),
                   False, i % 1000 == 999)
    rounds = []
    for _ in range(5):
        start = time.process_time()
        for _ in range(steps // 5):
            agent.update(buffer.sample(256))
        rounds.append((time.process_time() - start) / (steps // 5))
    return statistics.median(rounds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--time-step", type=float, default=DEFAULT_TIME_STEP, help="plant step (s)")
    parser.add_argument("--episode", type=int, default=MAX_EPISODE_STEPS, help="env steps per episode")
    parser.add_argument("--envs", default=",".join(ENVS))
    parser.add_argument("--sac", action="store_true", help="also time SAC's gradient step (see above)")
    args = parser.parse_args()
    rates = {}
    print(f"plant step {args.time_step * 1e3:g} ms, {args.steps} env steps of {POLICY_PERIOD * 1e3:g} ms each")
    print(f"{'env':>10} {'steps/s (cpu)':>14} {'steps/s (wall)':>15} {'x real time':>11}")
    for name in args.envs.split(","):
        env_id, kwargs = ENVS[name]
        r = measure(env_id, kwargs, args.steps, args.time_step, policy_period=POLICY_PERIOD,
                    max_episode_steps=args.episode)
        print(f"{name:>10} {r['cpu_steps_per_s']:14.0f} {r['wall_steps_per_s']:15.0f} {r['realtime']:11.1f}")
        rates[name] = r["cpu_steps_per_s"]
    if args.sac:
        grad = {6: gradient_step_cpu_s(17, 6), 2: gradient_step_cpu_s(17, 2)}
        print(f"\nSAC gradient step (CPU): {grad[6] * 1e3:.1f} ms (action 6), meta-SAC's {grad[2] * 1e3:.1f} ms (action 2)")
        print(f"{'training':>10} {'updates/step':>13} {'steps/s (cpu)':>14} {'1e5 steps':>10}")
        for name, ups, act in (("run", 1.0, 6), ("walk", 1.0, 6), ("jog", 1.0, 6), ("jog-meta", 0.5, 2)):
            if name in rates:
                rate = 1.0 / (1.0 / rates[name] + ups * grad[act])
                print(f"{name:>10} {ups:13.1f} {rate:14.0f} {1e5 / rate / 3600:8.2f} h")


if __name__ == "__main__":
    main()
