"""Steps per second of the humanoid envs (random actions, resets included). Single thread.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/humanoid_env_speed.py [--steps 2000]
        [--time-step 0.005] [--envs walk,run,jog,jog-meta,walk-45]

Per env: env steps per CPU second (process time; the machine is shared, so wall time is
printed too), the mean episode length (random actions fall in about 0.4 s), the cost of a
reset, and the simulated-time factor. flat: uniform random actions in [-1, 1]^17; jog-meta:
HumanoidJog-v0 in meta mode over the placeholder primitives, uniform random weights,
sampled composed actions (what meta-SAC's warm-up runs); walk-45: the walk observing qpos and
qvel only (Humanoid-v5's four optional blocks off). One env step = 15 ms simulated.
`measure` serves cheetah_env_speed.py too.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import hpc_drake  # noqa: E402,F401
from hpc_drake.humanoid.observation import INCLUDE_FLAGS  # noqa: E402
from hpc_drake.humanoid.tasks import POLICY_PERIOD  # noqa: E402



def speed_envs(family: str) -> dict[str, tuple[str, dict]]:
    """name -> (env id, kwargs) of a locomotion family's envs ("Humanoid", "Cheetah")."""
    return {
        "walk": (f"hpc_drake/{family}Walk-v0", {}),
        "run": (f"hpc_drake/{family}Run-v0", {}),
        "jog": (f"hpc_drake/{family}Jog-v0", {}),
        "jog-meta": (f"hpc_drake/{family}Jog-v0", {"mode": "meta", "primitives": "placeholder"}),
    }


ENVS = speed_envs("Humanoid")
# the walk with Humanoid-v5's four optional observation blocks off (45 numbers instead of 348)
ENVS["walk-45"] = ("hpc_drake/HumanoidWalk-v0", {flag: False for flag in INCLUDE_FLAGS})


def measure(env_id: str, kwargs: dict, steps: int, time_step: float, seed: int = 0,
            policy_period: float = POLICY_PERIOD, **make_kwargs) -> dict:
    """Random actions (meta: Dirichlet weights) for `steps` env steps, resets included;
    `make_kwargs` go to gym.make (cheetah_env_speed.py: max_episode_steps, its TimeLimit)."""
    env = gym.make(env_id, time_step=time_step, **make_kwargs, **kwargs)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    env.step(env.action_space.sample())  # warm up
    env.reset(seed=seed)
    episodes, resets_cpu = 0, 0.0
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for _ in range(steps):
        if kwargs.get("mode") == "meta":
            action = rng.dirichlet(np.ones(env.action_space.shape[0]))
        else:
            action = rng.uniform(-1.0, 1.0, env.action_space.shape)
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            start = time.process_time()
            env.reset()
            resets_cpu += time.process_time() - start
            episodes += 1
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    return {"cpu_steps_per_s": steps / cpu, "wall_steps_per_s": steps / wall,
            "episode_length": steps / max(episodes, 1), "reset_ms": 1e3 * resets_cpu / max(episodes, 1),
            "realtime": steps * policy_period / cpu}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--time-step", type=float, default=0.005, help="plant step (s)")
    parser.add_argument("--envs", default=",".join(ENVS))
    args = parser.parse_args()
    print(f"plant step {args.time_step * 1e3:g} ms, {args.steps} env steps of {POLICY_PERIOD * 1e3:g} ms each")
    print(f"{'env':>10} {'steps/s (cpu)':>14} {'steps/s (wall)':>15} {'episode':>8} {'reset':>8} {'x real time':>11}")
    for name in args.envs.split(","):
        env_id, kwargs = ENVS[name]
        r = measure(env_id, kwargs, args.steps, args.time_step)
        print(f"{name:>10} {r['cpu_steps_per_s']:14.0f} {r['wall_steps_per_s']:15.0f} {r['episode_length']:8.1f} "
              f"{r['reset_ms']:6.2f}ms {r['realtime']:11.1f}")


if __name__ == "__main__":
    main()
