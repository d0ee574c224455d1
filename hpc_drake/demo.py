"""`hpc-drake demo`: the pick-and-place hierarchy (level 3 over 2 over 1) on seeded episodes.

Policies (--primitives, hpc_drake.hierarchy.policy_tree): "auto" (default) takes the
shipped checkpoints of training/checkpoints/<task>/ where they exist and the scripted policies
elsewhere; "scripted" and "shipped" force one or the other. The env runs in meta mode: its
controller holds levels 2 and 1, and its action, the level-3 weights, comes from the level-3
meta-policy. Episodes are deterministic (the composed Gaussian's mean); episode k has seed
SEED + k. Writes under --out (default runs/demo):

    success.md, success.json   per-episode success, return, length; totals; the policies used
    weights.png                the first episode's weights against time (the paper's figure 4)
    frames.png                 that episode rendered, a frame every FRAME_EVERY s
    episode.html               a meshcat replay of that episode (self-contained, offline)
    hierarchy.svg, .png        the controller Diagram of the hierarchy, nested levels shown
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from hpc_drake.control.action_to_target import POLICY_PERIOD

TASK, ENV_ID = "pick_and_place", "hpc_drake/PickAndPlace-v0"
# Demo episodes reset with seeds that nothing else uses: training episodes use >= 2**30, the
# periodic evaluations 0.., the held-out evaluations 100000.., selection 200000.., diagnostics
# 300000.. (hpc_drake.rl.select, benchmarks/)
DEMO_SEED, DEMO_EPISODES = 500_000, 10

# The controller rendering: depth 2 opens the level-2 controllers (sievers, primitives,
# composer, meta-policy) inside the level-3 one; the full depth is the same here.
HIERARCHY_MAX_DEPTH = 2
# (info key, title, names of the weighed skills): level 2 on top, level 1 below
WEIGHT_PANELS = (
    ("weights", "level 3: pick_and_place", ("picking", "placing")),
    ("picking_weights", "level 2: picking", ("reaching", "grasping")),
    ("placing_weights", "level 2: placing", ("reaching", "releasing")),
)


FRAME_EVERY = 0.5  # s between frames.png's frames (the shipped hierarchy picks and places in about 3 s)


@dataclass
class Episode:
    episode: int
    seed: int
    success: bool
    episode_return: float
    length: int  # policy steps
    duration: float  # simulated s
    picked: bool
    outcome: str  # "placed", the task's failure ("misplaced"), "time limit", "sim error: ..."
    weights: dict = field(default_factory=dict, repr=False)  # info key -> (length, 2), recorded episode only


def add_arguments(parser) -> None:
    parser.add_argument("--out", default="runs/demo", help="output directory (default: runs/demo)")
    parser.add_argument("--episodes", type=int, default=DEMO_EPISODES,
                        help=f"deterministic episodes (default {DEMO_EPISODES})")
    parser.add_argument("--seed", type=int, default=DEMO_SEED,
                        help=f"episode k resets with seed SEED + k (default {DEMO_SEED})")
    parser.add_argument("--primitives", choices=("auto", "scripted", "shipped"), default="auto",
                        help="policies: shipped checkpoints where they exist, else scripted (auto, default); "
                             "scripted everywhere; shipped everywhere (fails if one is missing)")


def run(args) -> int:
    import gymnasium

    import hpc_drake  # noqa: F401  (registers the envs)
    from hpc_drake.checkpoints import CheckpointError
    from hpc_drake.hierarchy import policy_tree

    if args.episodes < 1:
        print(f"hpc-drake demo: error: --episodes must be >= 1, got {args.episodes}", file=sys.stderr)
        return 2
    try:
        tree = policy_tree(TASK, args.primitives)
    except CheckpointError as error:
        print(f"hpc-drake demo: error: {error}", file=sys.stderr)
        return 2
    from hpc_drake.rl.evaluate import check_writable

    out = Path(args.out)
    try:  # makes the folder; before the episodes, not after them
        check_writable(out / "success.json", "--out")
    except ValueError as error:
        print(f"hpc-drake demo: error: {error}", file=sys.stderr)
        return 2
    print(f"policies ({args.primitives}):\n{tree.describe()}\n")
    started = time.perf_counter()

    def make_env(**kwargs):
        return gymnasium.make(ENV_ID, mode="meta", primitives=tree, deterministic=True, **kwargs)

    from hpc_drake.frames import FrameRecorder, save_frames

    # Only the plotted episode is recorded and rendered: a visualizer in the diagram costs time
    # every step (rendering steps exactly as not rendering)
    env = FrameRecorder(make_env(meshcat=True, render_mode="rgb_array"), FRAME_EVERY)
    env.unwrapped.start_recording()
    episodes = [run_episode(env, tree.weights, 0, args.seed, keep_weights=True)]
    html = env.unwrapped.save_recording(out / "episode.html")
    recorded_frames = env.recorded()
    env.close()
    if args.episodes > 1:
        env = make_env()
        episodes += [run_episode(env, tree.weights, k, args.seed + k) for k in range(1, args.episodes)]
        env.close()
    elapsed = time.perf_counter() - started

    files = {"success": out / "success.md", "success_json": out / "success.json", "weights": out / "weights.png",
             "frames": out / "frames.png", "episode": html}
    plot_weights(episodes[0], files["weights"])
    save_frames(recorded_frames, files["frames"], f"{TASK}, episode 0 (seed {args.seed}): {episodes[0].outcome}, "
                f"a frame every {FRAME_EVERY:g} s")
    from hpc_drake.diagrams import render
    from hpc_drake.systems import build_compound_controller

    controller = build_compound_controller(tree)
    files["hierarchy_svg"], files["hierarchy_png"] = render(controller, out, "hierarchy", max_depth=HIERARCHY_MAX_DEPTH)

    summary = summarize(episodes)
    table = episode_table(episodes, summary)
    files["success"].write_text(
        f"# hpc-drake demo: {TASK}, level 3 over level 2 over level 1\n\n"
        f"{len(episodes)} deterministic episodes, seeds {args.seed}..{args.seed + len(episodes) - 1}, "
        f"policies: {args.primitives}.\n\n## Policies\n\n{tree.describe()}\n\n## Episodes\n\n{table}\n\n"
        f"The weights plot, the frames and the meshcat replay show episode 0 (seed {args.seed}).\n")
    files["success_json"].write_text(json.dumps({
        "task": TASK, "env_id": ENV_ID, "mode": args.primitives, "seed": args.seed, **summary,
        "episodes": [{k: v for k, v in asdict(e).items() if k != "weights"} for e in episodes],
        "policies": tree.as_dict(), "recorded_episode": 0, "wall_time_s": round(elapsed, 2),
    }, indent=2) + "\n")

    print(table)
    print(f"\n{len(episodes)} episodes in {elapsed:.1f} s wall time")
    for label, path in (("success table", files["success"]), ("success JSON", files["success_json"]),
                        ("weights plot", files["weights"]), ("frames", files["frames"]),
                        ("meshcat replay (open in a browser, offline)", html),
                        ("hierarchy diagram", files["hierarchy_svg"]), ("hierarchy diagram", files["hierarchy_png"])):
        print(f"{label}: {path}")
    return 0


def run_episode(env, meta_policy_fn, index: int, seed: int, keep_weights: bool = False) -> Episode:
    """One deterministic episode; the env action = the top meta-policy's weights."""
    from hpc_drake.rl.evaluate import episode_outcome
    from hpc_drake.weights_plot import record_episode

    recorded = record_episode(env, lambda obs: meta_policy_fn(obs).astype(np.float32), seed, WEIGHT_PANELS)
    info = recorded.info
    outcome = episode_outcome(info, recorded.truncated)
    outcome = {"success": "placed", "sim error": f"sim error: {info.get('sim_error')}"}.get(outcome, outcome)
    period = env.unwrapped.station.policy_period
    return Episode(index, seed, bool(info["is_success"]), round(recorded.episode_return, 4), recorded.steps,
                   round(recorded.steps * period, 3), bool(info.get("picked", False)), outcome,
                   recorded.weights if keep_weights else {})


def summarize(episodes: list[Episode]) -> dict:
    return {
        "successes": sum(e.success for e in episodes),
        "success_rate": float(np.mean([e.success for e in episodes])),
        "mean_return": float(np.mean([e.episode_return for e in episodes])),
        "mean_length": float(np.mean([e.length for e in episodes])),
    }


def episode_table(episodes: list[Episode], summary: dict) -> str:
    rows = ["| episode | seed | success | return | steps | time (s) | picked | outcome |",
            "|---|---|---|---|---|---|---|---|"]
    rows += [f"| {e.episode} | {e.seed} | {'yes' if e.success else 'no'} | {e.episode_return:.1f} | {e.length} | "
             f"{e.duration:.2f} | {'yes' if e.picked else 'no'} | {e.outcome} |" for e in episodes]
    rows.append(f"| **total** | | **{summary['successes']}/{len(episodes)}** | {summary['mean_return']:.1f} (mean) | "
                f"{summary['mean_length']:.1f} (mean) | | | |")
    return "\n".join(rows)


def plot_weights(episode: Episode, path, period: float = POLICY_PERIOD) -> None:
    """Level-3 weights (picking vs placing) on top, level-2 weights below, against time."""
    from hpc_drake.weights_plot import plot_weight_panels

    plot_weight_panels(episode.weights, WEIGHT_PANELS, path, f"pick_and_place episode {episode.episode} "
                       f"(seed {episode.seed}): {'placed' if episode.success else episode.outcome}", period)
