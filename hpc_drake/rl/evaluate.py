"""`hpc-drake evaluate CHECKPOINT`: deterministic episodes of an exported policy.

The env is rebuilt from the checkpoint's metadata (extra["env_id"], extra["env_kwargs"],
recorded by the trainer). Episode k resets with seed SEED + k. Training episodes use
seeds >= 2**30 (see trainer.train_episode_seed), so any SEED + episodes <= 2**30 is
held out from training.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hpc_drake.rl.config import check_env_kwargs
from hpc_drake.rl.envutil import ActionMap, describe_env, make_env, policy_fn

HELD_OUT_SEEDS = 2**30  # evaluation seeds live below, training seeds at or above
SIMD_FLAG_PREFIXES = ("sse4", "avx", "fma", "amx")  # the CPU flags a platform record keeps


def episode_outcome(info: dict, truncated: bool) -> str:
    """How an episode ended, from its last info: "success", "sim error", the task's failure
    (info["failure"], e.g. "misplaced"), "time limit", or "ended" (terminated, none of those)."""
    if info.get("sim_error"):
        return "sim error"
    if info.get("is_success"):
        return "success"
    if info.get("failure"):
        return str(info["failure"])
    return "time limit" if truncated else "ended"


def count_outcomes(labels) -> dict[str, int]:
    """label -> how many episodes ended so, the most frequent first (ties by label)."""
    counts: dict[str, int] = {}
    for label in labels:
        counts[label] = counts.get(label, 0) + 1
    return dict(sorted(counts.items(), key=lambda item: (-item[1], item[0])))


def evaluate_policy(env, policy, episodes: int, seed: int, on_episode=None) -> dict:
    """Run `episodes` episodes with action = policy(obs); episode k resets with seed + k.

    Returns episodes, seed, success_rate (None if the env reports no info["is_success"]),
    mean/std return, mean length, how many episodes ended each way (outcomes: episode_outcome's
    labels), and the per-episode returns; for envs whose steps report info["x_velocity"] (the
    locomotion tasks) also `speed` (speed_summary). on_episode(k, return, length, info), if
    given, is called after each episode (progress lines).
    """
    check_episodes_and_seed(episodes, seed)
    returns, lengths, successes, sim_errors = [], [], [], 0
    outcomes: list[str] = []
    velocities: list[list[float]] = []
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        total, length, done, truncated = 0.0, 0, False, False
        episode_velocities = []
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total += float(reward)
            length += 1
            done = terminated or truncated
            if "x_velocity" in info:
                episode_velocities.append(float(info["x_velocity"]))
        if episode_velocities:
            velocities.append(episode_velocities)
        returns.append(total)
        lengths.append(length)
        sim_errors += bool(info.get("sim_error"))
        outcomes.append(episode_outcome(info, bool(truncated)))
        if "is_success" in info:
            successes.append(float(bool(info["is_success"])))
        if on_episode is not None:
            on_episode(k, total, length, info)
    speed = {"speed": speed_summary(velocities)} if velocities else {}
    return {
        "episodes": episodes,
        "seed": seed,
        "success_rate": float(np.mean(successes)) if successes else None,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "mean_length": float(np.mean(lengths)),
        "sim_errors": sim_errors,
        "outcomes": count_outcomes(outcomes),
        "returns": [float(r) for r in returns],
        **speed,
    }


def speed_summary(velocities: list[list[float]]) -> dict:
    """Forward speed (m/s) of a locomotion evaluation, from each episode's per-step velocities:
    the mean over all steps, the spread of the episodes' means (std) and the steps' spread
    about their own episode's mean (within_episode_std: how steady the gait is), and each
    episode's mean."""
    means = [float(np.mean(v)) for v in velocities]
    within = float(np.sqrt(np.mean(np.concatenate([(np.asarray(v) - m) ** 2 for v, m in zip(velocities, means)]))))
    return {"mean": float(np.mean(np.concatenate(velocities))), "episode_std": float(np.std(means)),
            "within_episode_std": within, "episode_means": means}


def check_episodes_and_seed(episodes, seed) -> None:
    """Episode k resets with seed + k: a seed must be a whole number >= 0 (numpy's seeds are)."""
    if not _is_whole(episodes) or episodes < 1:
        raise ValueError(f"episodes must be a whole number >= 1, got {episodes!r}")
    if not _is_whole(seed) or seed < 0:
        raise ValueError(f"seed must be a whole number >= 0, got {seed!r}")


def _is_whole(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _meta(metadata, key, default=None):
    if isinstance(metadata, dict):
        return metadata.get(key, default)
    return getattr(metadata, key, default)


def evaluate_checkpoint(directory, episodes: int = 100, seed: int = 0, on_episode=None) -> dict:
    """Load an exported policy, rebuild its env, evaluate it deterministically."""
    check_episodes_and_seed(episodes, seed)
    module, metadata, env = load_checkpoint_and_env(directory)
    try:
        return run_checkpoint(directory, module, metadata, env, episodes, seed, on_episode)
    finally:
        env.close()


def load_checkpoint_and_env(directory, render_mode: str | None = None):
    """(module, metadata, env) of an exported policy, its env rebuilt from the metadata (with
    `render_mode` when given) and checked against it (task, feature and action names):
    CheckpointError names the file."""
    from hpc_drake import checkpoints

    if not Path(directory).exists():
        raise checkpoints.CheckpointError(f"checkpoint directory {str(directory)!r} does not exist")
    module, metadata = checkpoints.load_policy(directory)
    module.eval()
    extra = _meta(metadata, "extra") or {}
    if not isinstance(extra, dict) or "env_id" not in extra:
        raise checkpoints.CheckpointError(
            f"{directory}: its metadata has no extra['env_id'], so its env cannot be rebuilt"
        )
    env_kwargs = extra.get("env_kwargs", {})
    if not isinstance(env_kwargs, dict):
        raise checkpoints.CheckpointError(f"{Path(directory) / checkpoints.METADATA_FILE}: field "
                                          f"extra.env_kwargs must be an object, got {env_kwargs!r}")
    check_env_kwargs(extra["env_id"], env_kwargs, f"{Path(directory) / checkpoints.METADATA_FILE}: extra.env_kwargs")
    if "auxiliary" in metadata:
        env_kwargs = _auxiliary_env_kwargs(directory, metadata, env_kwargs)
    if render_mode is not None:
        env_kwargs = {**env_kwargs, "render_mode": render_mode}
    env = make_env(extra["env_id"], env_kwargs)
    try:
        _check_policy_fits_env(directory, metadata, env, extra["env_id"])
    except BaseException:
        env.close()
        raise
    return module, metadata, env


def checkpoint_policy(module, metadata, env):
    """The deterministic obs -> env action of a checkpoint load_checkpoint_and_env loaded."""
    kind = _meta(metadata, "kind")
    return policy_fn(module, kind, ActionMap(env.action_space, kind))


def _auxiliary_env_kwargs(directory, metadata: dict, env_kwargs: dict) -> dict:
    """A meta-policy with an auxiliary primitive (rl/composed_sac.py) was trained in flat mode
    on the composed action; deployed, it is the env in meta mode over its policy tree (the
    primitives it was trained over, this checkpoint's auxiliary), its weights (P + 1) the
    action, deterministic: the composed Gaussian's mean, as the trainer's evaluations. (The
    controller composes in float64 numpy, the trainer in float32 torch: the same to about 1e-6,
    so an episode on a knife edge may end otherwise.)"""
    from hpc_drake.hierarchy import tree_from_sources
    from hpc_drake.tasks.spec import get_task

    algo = ((metadata.get("extra") or {}).get("config") or {}).get("algo") or {}
    given = algo.get("primitives") or {}
    primitives = {child: given.get(child) for child in get_task(metadata["task"]).children}
    tree = tree_from_sources(metadata["task"], primitives, meta_policy=directory)
    return {**env_kwargs, "mode": "meta", "primitives": tree, "deterministic": True}


def _check_policy_fits_env(directory, metadata, env, env_id: str) -> None:
    """The env a checkpoint names must be the one it was trained on: the same task, features
    and actions (a policy run on another task's observation gives results, wrong ones)."""
    from hpc_drake.checkpoints import METADATA_FILE, CheckpointError

    kind = _meta(metadata, "kind")
    described = describe_env(env, env_id, kind)
    for field in ("task", "feature_names", "action_names"):
        if described[field] != _meta(metadata, field):
            raise CheckpointError(
                f"{Path(directory) / METADATA_FILE}: field {field!r} is {_meta(metadata, field)!r}, but its "
                f"env {env_id} (extra.env_id) has {described[field]!r}: the checkpoint is not for that env")


def run_checkpoint(directory, module, metadata, env, episodes: int, seed: int, on_episode=None) -> dict:
    kind = _meta(metadata, "kind")
    env_id = _meta(metadata, "extra")["env_id"]
    result = evaluate_policy(env, checkpoint_policy(module, metadata, env), episodes, seed, on_episode)
    return {"checkpoint": str(directory), "env_id": env_id, "kind": kind, **result, "platform": platform_record()}


def platform_record() -> dict:
    """The CPU and the numeric libraries an evaluation ran on. Episodes replay bit for bit on one
    machine and library set, but not across them: the same code and seeds gave returns that
    differ in the third digit on another CPU, and episodes that sit on a knife edge (a box let
    go at the edge of the pads) succeed on one and fail on the other."""
    from importlib.metadata import version

    import torch

    cpu, flags = platform.processor() or platform.machine(), []
    try:
        with open("/proc/cpuinfo") as f:
            lines = f.read().splitlines()
        cpu = next((line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")), cpu)
        flags = next((line.split(":", 1)[1].split() for line in lines if line.startswith("flags")), [])
    except OSError:
        pass
    # a virtual machine may name its CPU by vendor alone; the vector extensions it offers are
    # what numpy's, torch's and Eigen's kernels choose their code paths by
    simd = sorted(f for f in flags if f.startswith(SIMD_FLAG_PREFIXES))
    return {"cpu": cpu, "simd": simd, "python": platform.python_version(), "numpy": np.__version__,
            "torch": torch.__version__, "drake": version("drake")}


def write_json(path, data) -> None:
    """Atomically (temp file + rename) write JSON; the temp file is removed if that fails."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w") as f:
            json.dump(data, f, indent=2)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def check_writable(path, what: str = "--json") -> None:
    """That a file can be written at `path` (its directory made if missing), checked before the
    work whose result goes there: ValueError naming the path otherwise."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{what} {str(path)!r} is a directory; give a file path")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.", suffix=".check"):
            pass
    except OSError as error:
        raise ValueError(f"{what} {str(path)!r} cannot be written: {error.strerror or error}") from None


def add_arguments(parser) -> None:
    parser.add_argument("checkpoint", help="policy directory (policy.pt + policy.json)")
    parser.add_argument("--episodes", type=int, default=100, help="deterministic episodes (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="episode k resets with seed SEED + k (default 0)")
    parser.add_argument("--json", metavar="PATH", help="also write the result as JSON")
    parser.add_argument("--quiet", action="store_true", help="no line per episode")
    parser.add_argument("--weights-plot", metavar="PNG",
                        help="also plot episode 0's composition weights against time (meta-policy checkpoints)")
    parser.add_argument("--frames", metavar="PNG",
                        help="also render episode 0 as a grid of frames (the env made with render_mode='rgb_array')")
    parser.add_argument("--frame-every", type=float, default=0.5, metavar="SECONDS",
                        help="simulated seconds between --frames' frames (default 0.5)")


def run(args) -> int:
    try:  # every input is checked before the first episode
        check_episodes_and_seed(args.episodes, args.seed)
        if args.json:
            check_writable(args.json)
        weights_plot = getattr(args, "weights_plot", None)
        if weights_plot:
            check_writable(weights_plot, "--weights-plot")
        frames = getattr(args, "frames", None)
        if frames:
            from hpc_drake.frames import frame_interval_steps

            check_writable(frames, "--frames")
            frame_interval_steps(args.frame_every, 1.0)  # the interval's check, before the env is built
        # a rendering env steps as any other (tests/test_envs.py, tests/locomotion_checks.py)
        module, metadata, env = load_checkpoint_and_env(args.checkpoint, "rgb_array" if frames else None)
        if weights_plot:
            try:
                panels = _weight_panels(args.checkpoint, metadata, env)
            except ValueError:
                env.close()
                raise
    except ValueError as e:  # CheckpointError, bad env kwargs, bad arguments
        print(f"hpc-drake evaluate: error: {e}", file=sys.stderr)
        return 2
    print(f"{args.checkpoint} on {_meta(metadata, 'extra')['env_id']}: {args.episodes} deterministic episodes, "
          f"seeds {args.seed}..{args.seed + args.episodes - 1}", flush=True)
    progress = None if getattr(args, "quiet", False) else _episode_line(args.episodes)
    try:
        if weights_plot:  # one episode, before the long evaluation
            _plot_first_episode(args.checkpoint, module, metadata, env, args.seed, panels, weights_plot)
        if frames:
            _render_first_episode(module, metadata, env, args.seed, args.frame_every, frames)
        result = run_checkpoint(args.checkpoint, module, metadata, env, args.episodes, args.seed, progress)
    finally:
        env.close()
    success = result["success_rate"]
    print(f"  success rate:  {'n/a' if success is None else f'{success:.3f}'}")
    print(f"  mean return:   {result['mean_return']:.3f} (std {result['std_return']:.3f})")
    print(f"  mean length:   {result['mean_length']:.1f}")
    print("  outcomes:      " + ", ".join(f"{label} {count}" for label, count in result["outcomes"].items()))
    if "speed" in result:
        speed = result["speed"]
        print(f"  forward speed: {speed['mean']:.3f} m/s (episodes' std {speed['episode_std']:.3f}, "
              f"within an episode {speed['within_episode_std']:.3f})")
    if args.json:
        try:
            write_json(args.json, result)
        except OSError as error:  # the episodes are done: print the result rather than lose it
            print(json.dumps(result, indent=2))
            print(f"hpc-drake evaluate: error: could not write {args.json!r} ({error.strerror or error}); "
                  "the result is printed above", file=sys.stderr)
            return 2
        print(f"  wrote {args.json}")
    return 0 if not math.isnan(result["mean_return"]) else 1


def _weight_panels(directory, metadata, env):
    """The weights a meta-policy checkpoint's env reports (ValueError for any other kind)."""
    from hpc_drake.weights_plot import weight_panels

    kind = _meta(metadata, "kind")
    if kind != "meta_policy":
        raise ValueError(f"--weights-plot needs a meta-policy checkpoint; {directory} is a {kind}")
    return weight_panels(env)


def _plot_first_episode(directory, module, metadata, env, seed: int, panels, path) -> None:
    """Episode 0 (deterministic: the same episode as the evaluation's first), its weights plotted."""
    from hpc_drake.weights_plot import plot_weight_panels, record_episode

    episode = record_episode(env, checkpoint_policy(module, metadata, env), seed, panels)
    weights = episode.weights
    if "auxiliary" in metadata:  # when the auxiliary sets its dims: its share of eq. (2)'s precision
        from hpc_drake.weights_plot import precision_shares

        node = _auxiliary_env_kwargs(directory, metadata, {})["primitives"]
        for name, share in precision_shares(node, episode.observations, weights["weights"]).items():
            panels = [*panels, (f"{name}_precision_share", f"share of the {name} command (w_i / s_i^2, eq. 2)",
                                panels[0][2], "share")]
            weights[f"{name}_precision_share"] = share
    outcome = {True: "success", False: "failure"}.get(episode.info.get("is_success"), "ended")
    plot_weight_panels(weights, panels, path, f"{_meta(metadata, 'task')}, the episode of seed {seed}: {outcome}, "
                       f"{episode.steps} steps")
    print(f"  wrote {path}")


def _render_first_episode(module, metadata, env, seed: int, every: float, path) -> None:
    """Episode 0 (the evaluation's first) rendered every `every` s (hpc_drake.frames)."""
    from hpc_drake.frames import MAX_FRAMES, record_frames, save_frames

    recorded = record_frames(env, checkpoint_policy(module, metadata, env), seed, every)
    outcome = episode_outcome(recorded.info, recorded.truncated)
    cut = len(recorded.images) == MAX_FRAMES  # (possibly) more of the episode than was shown
    save_frames(recorded, path, f"{_meta(metadata, 'task')}, the episode of seed {seed}: {outcome}, {recorded.steps} "
                f"steps, return {recorded.episode_return:.1f}; a frame every {every:g} s"
                + (f", the first {MAX_FRAMES}" if cut else ""))
    print(f"  wrote {path}")


def _episode_line(episodes: int):
    """A progress line per episode on stderr (evaluations of long tasks take minutes)."""
    start = time.perf_counter()

    def report(k: int, total: float, length: int, info: dict) -> None:
        success = info.get("is_success")
        elapsed = time.perf_counter() - start
        eta = elapsed / (k + 1) * (episodes - k - 1)
        print(f"  episode {k + 1}/{episodes}: return {total:.1f}, length {length}"
              + ("" if success is None else f", success {'yes' if success else 'no'}")
              + f" ({elapsed:.0f} s, about {eta:.0f} s to go)", file=sys.stderr, flush=True)

    return report
