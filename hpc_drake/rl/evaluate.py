"""`hpc-drake evaluate CHECKPOINT`: deterministic episodes of an exported policy.

The env is rebuilt from the checkpoint's metadata (extra["env_id"], extra["env_kwargs"],
recorded by the trainer). Episode k resets with seed SEED + k. Training episodes use
seeds >= 2**30 (see trainer.train_episode_seed), so any SEED + episodes <= 2**30 is
held out from training.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from hpc_drake.rl.envutil import ActionMap, make_env, policy_fn

HELD_OUT_SEEDS = 2**30  # evaluation seeds live below, training seeds at or above


def evaluate_policy(env, policy, episodes: int, seed: int) -> dict:
    """Run `episodes` episodes with action = policy(obs); episode k resets with seed + k.

    Returns episodes, seed, success_rate (None if the env reports no info["is_success"]),
    mean/std return, mean length, and the per-episode returns.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    returns, lengths, successes, sim_errors = [], [], [], 0
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        total, length, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total += float(reward)
            length += 1
            done = terminated or truncated
        returns.append(total)
        lengths.append(length)
        sim_errors += bool(info.get("sim_error"))
        if "is_success" in info:
            successes.append(float(bool(info["is_success"])))
    return {
        "episodes": episodes,
        "seed": seed,
        "success_rate": float(np.mean(successes)) if successes else None,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "mean_length": float(np.mean(lengths)),
        "sim_errors": sim_errors,
        "returns": [float(r) for r in returns],
    }


def _meta(metadata, key, default=None):
    if isinstance(metadata, dict):
        return metadata.get(key, default)
    return getattr(metadata, key, default)


def evaluate_checkpoint(directory, episodes: int = 100, seed: int = 0) -> dict:
    """Load an exported policy, rebuild its env, evaluate it deterministically."""
    from hpc_drake import checkpoints

    if not Path(directory).exists():
        raise checkpoints.CheckpointError(f"checkpoint directory {str(directory)!r} does not exist")
    module, metadata = checkpoints.load_policy(directory)
    module.eval()
    extra = _meta(metadata, "extra") or {}
    kind = _meta(metadata, "kind")
    if "env_id" not in extra:
        raise checkpoints.CheckpointError(
            f"{directory}: its metadata has no extra['env_id'], so its env cannot be rebuilt"
        )
    env = make_env(extra["env_id"], extra.get("env_kwargs", {}))
    try:
        result = evaluate_policy(env, policy_fn(module, kind, ActionMap(env.action_space, kind)), episodes, seed)
    finally:
        env.close()
    return {"checkpoint": str(directory), "env_id": extra["env_id"], "kind": kind, **result}


def write_json(path, data) -> None:
    """Atomically (temp file + rename) write JSON."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2)
        f.write("\n")
    os.replace(tmp, path)


def add_arguments(parser) -> None:
    parser.add_argument("checkpoint", help="policy directory (policy.pt + policy.json)")
    parser.add_argument("--episodes", type=int, default=100, help="deterministic episodes (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="episode k resets with seed SEED + k (default 0)")
    parser.add_argument("--json", metavar="PATH", help="also write the result as JSON")


def run(args) -> int:
    try:
        result = evaluate_checkpoint(args.checkpoint, args.episodes, args.seed)
    except ValueError as e:  # CheckpointError, bad env kwargs, bad arguments
        print(f"hpc-drake evaluate: error: {e}", file=sys.stderr)
        return 2
    success = result["success_rate"]
    print(f"{result['checkpoint']} on {result['env_id']}: {result['episodes']} deterministic episodes, "
          f"seeds {args.seed}..{args.seed + args.episodes - 1}")
    print(f"  success rate:  {'n/a' if success is None else f'{success:.3f}'}")
    print(f"  mean return:   {result['mean_return']:.3f} (std {result['std_return']:.3f})")
    print(f"  mean length:   {result['mean_length']:.1f}")
    if args.json:
        write_json(args.json, result)
        print(f"  wrote {args.json}")
    return 0 if not math.isnan(result["mean_return"]) else 1
