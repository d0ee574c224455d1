"""Ship a trained run: its policy, learning curve and held-out evaluation, under training/.

    python -m hpc_drake.rl.publish RUN_DIR TASK [--which best|last] [--episodes 100]
        [--seed 100000] [--root training]
    python -m hpc_drake.rl.publish --reevaluate TASK [...]   (no RUN_DIR)

writes
    training/checkpoints/TASK/   the policy (policy.pt + policy.json, evaluation filled in)
    training/curves/TASK.csv     the run's progress.csv (one row per training episode)
    training/curves/TASK.png     return, success rate and Q against its bound, against env steps
    training/curves/TASK_evaluations.json   the run's periodic deterministic evaluations
    training/eval/TASK.json      the evaluation over EPISODES deterministic episodes
`--reevaluate` evaluates the shipped checkpoint again in the env as the code now builds it
(after a change to the env or the tasks) and rewrites only the evaluation (the JSON keeps its
`run` and `which`, adds `reevaluated: true`).
The evaluation seeds SEED .. SEED + EPISODES - 1 are held out: training episodes reset with
seeds >= 2**30 and the periodic evaluations during training with seeds 0 .. eval_episodes.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

from hpc_drake.checkpoints import update_evaluation
from hpc_drake.rl.evaluate import evaluate_checkpoint, write_json

DEFAULT_SEED = 100_000


def copy_atomically(source: Path, destination: Path) -> None:
    """Copy a file or directory to a temporary sibling, then rename it over `destination`."""
    destination.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=destination.parent, prefix=f".{destination.name}."))
    staged = tmp / destination.name
    if source.is_dir():
        shutil.copytree(source, staged)
    else:
        shutil.copy2(source, staged)
    old = None
    if destination.exists():
        old = tmp / "old"
        os.replace(destination, old)
    os.replace(staged, destination)
    shutil.rmtree(tmp)


def plot_curve(csv_path: Path, png_path: Path, title: str, window: int = 20) -> None:
    """Return (moving average over `window` episodes), the success rate where the task reports
    success, and Q against its bound where logged, against env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{csv_path}: no training episodes logged")
    steps = np.array([float(r["env_steps"]) for r in rows])
    returns = np.array([float(r["episode_return"]) for r in rows])
    # a task without success (the locomotion tasks: info has no is_success) gets no success panel
    has_success = any(r["success"] not in ("", None) for r in rows)
    success = np.array([float(r["success"] or 0) for r in rows])
    kernel = np.ones(min(window, len(rows))) / min(window, len(rows))
    q_rows = [(float(r["env_steps"]), float(r["q"]), float(r["q_max"]), float(r["q_bound"])) for r in rows
              if r.get("q_max") and r.get("q_bound")]
    panels = 1 + has_success + bool(q_rows)
    fig, axes = plt.subplots(panels, 1, figsize=(7, 1.5 + 2.0 * panels), sharex=True, squeeze=False)
    axes = list(axes[:, 0])
    ax1 = axes[0]
    ax1.plot(steps, returns, color="0.8", lw=0.8, label="episode")
    ax1.plot(steps[len(kernel) - 1:], np.convolve(returns, kernel, "valid"), label=f"mean of {len(kernel)}")
    ax1.set_ylabel("return")
    ax1.legend(loc="lower right")
    if has_success:
        axes[1].plot(steps[len(kernel) - 1:], np.convolve(success, kernel, "valid"))
        axes[1].set_ylabel("success rate (training)")
        axes[1].set_ylim(-0.05, 1.05)
    if q_rows:  # an overestimating critic shows as q_max above the bound
        q_steps, q_mean, q_max, q_bound = np.array(q_rows).T
        axes[-1].plot(q_steps, q_mean, lw=0.8, label="mean Q estimate")
        axes[-1].plot(q_steps, q_max, lw=0.8, label="largest Q estimate")
        axes[-1].plot(q_steps, q_bound, lw=0.8, color="k", ls="--", label="bound from the returns seen")
        axes[-1].set_yscale("symlog", linthresh=10.0)
        axes[-1].set_ylabel("Q")
        axes[-1].legend(loc="lower right")
    axes[-1].set_xlabel("env steps")
    fig.suptitle(title)
    save_figure(fig, png_path)


def pyplot():
    """matplotlib.pyplot on the Agg backend (files only, no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, png_path: Path) -> None:
    """Lay out (tight, unless the figure has a layout engine of its own), write to a temporary
    sibling, rename over png_path, close the figure."""
    import matplotlib.pyplot as plt

    if fig.get_layout_engine() is None:
        fig.tight_layout()
    png_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = png_path.with_name(png_path.name + ".tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, png_path)


def publish(run_dir, task: str, which: str = "best", episodes: int = 100,
            seed: int = DEFAULT_SEED, root="training") -> dict:
    run_dir, root = Path(run_dir), Path(root)
    policy = run_dir / which
    if not (policy / "policy.json").exists():
        raise FileNotFoundError(f"{policy}: no exported policy (policy.json) in this run")
    checkpoint = root / "checkpoints" / task
    copy_atomically(policy, checkpoint)
    result = evaluate_checkpoint(checkpoint, episodes=episodes, seed=seed)
    result.update(run=str(run_dir), which=which, checkpoint=str(checkpoint))
    write_json(root / "eval" / f"{task}.json", result)
    update_evaluation(checkpoint, {k: result[k] for k in
                                   ("episodes", "seed", "success_rate", "mean_return", "mean_length")})
    copy_atomically(run_dir / "progress.csv", root / "curves" / f"{task}.csv")
    if (run_dir / "evaluations.json").is_file():  # the periodic evaluations behind best/ and last/
        copy_atomically(run_dir / "evaluations.json", root / "curves" / f"{task}_evaluations.json")
    plot_curve(root / "curves" / f"{task}.csv", root / "curves" / f"{task}.png", task)
    return result


def reevaluate(task: str, episodes: int = 100, seed: int = DEFAULT_SEED, root="training") -> dict:
    root = Path(root)
    checkpoint = root / "checkpoints" / task
    if not (checkpoint / "policy.json").exists():
        raise FileNotFoundError(f"{checkpoint}: no shipped policy (policy.json) to re-evaluate")
    previous = root / "eval" / f"{task}.json"
    provenance = {}
    if previous.exists():
        old = json.loads(previous.read_text())
        provenance = {k: old[k] for k in ("run", "which") if k in old}
    result = evaluate_checkpoint(checkpoint, episodes=episodes, seed=seed)
    result.update(provenance, checkpoint=str(checkpoint), reevaluated=True)
    write_json(previous, result)
    update_evaluation(checkpoint, {k: result[k] for k in
                                   ("episodes", "seed", "success_rate", "mean_return", "mean_length")})
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", nargs="?", help="the run to ship (not with --reevaluate)")
    parser.add_argument("task")
    parser.add_argument("--reevaluate", action="store_true",
                        help="evaluate the shipped TASK checkpoint again; no run is copied")
    parser.add_argument("--which", choices=("best", "last"), default="best")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    parser.add_argument("--root", default="training")
    args = parser.parse_args(argv)
    if args.reevaluate:
        if args.run_dir is not None:
            parser.error("--reevaluate takes TASK only, not RUN_DIR")
        result = reevaluate(args.task, args.episodes, args.seed, args.root)
    elif args.run_dir is None:
        parser.error("RUN_DIR is required (or --reevaluate TASK)")
    else:
        result = publish(args.run_dir, args.task, args.which, args.episodes, args.seed, args.root)
    rate = result["success_rate"]  # None for an env without info["is_success"]
    success = "n/a" if rate is None else f"{rate:.2f}"
    print(f"{args.task}: success {success} over {result['episodes']} episodes "
          f"(seeds {args.seed}..{args.seed + args.episodes - 1}), mean return {result['mean_return']:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
